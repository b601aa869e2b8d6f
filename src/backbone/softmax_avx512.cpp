// Row softmax with AVX-512F (gemm_avx512.hpp). Compiled with -mavx512f alone, like
// gemm_avx512.cpp, and called only where Avx512Available().
#include <immintrin.h>

#include <cstddef>

#include "gemm_avx512.hpp"

namespace dinemo::backbone::detail {
namespace {

/// eˣ for x ≤ 0 to about 1 ulp: x = n·ln 2 + r with |r| ≤ ln 2 / 2, eʳ by its Taylor polynomial
/// of degree 7 (remainder below 6e-9), times 2ⁿ. Inputs below −87 give e⁻⁸⁷ (≈ 1.6e−38).
__m512 ExpNonPositive(__m512 x) {
  x = _mm512_max_ps(x, _mm512_set1_ps(-87.0f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);  // ln 2, high part (exact in float)
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), r);     // ln 2 − high part
  __m512 p = _mm512_set1_ps(1.0f / 5040.0f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 720.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 120.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 24.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 6.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(0.5f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(p, n);
}

__mmask16 Tail(int lanes) { return static_cast<__mmask16>((1u << static_cast<unsigned>(lanes)) - 1u); }

}  // namespace

void SoftmaxRowsAvx512(float* s, int rows, int n, std::ptrdiff_t ld, float scale) {
  if (n <= 0) return;
  const int full = n / 16 * 16;
  const __mmask16 tail = Tail(n - full);
  const __m512 vscale = _mm512_set1_ps(scale);
  for (int i = 0; i < rows; ++i) {
    float* row = s + i * ld;
    __m512 vmax = _mm512_set1_ps(-__builtin_huge_valf());
    for (int j = 0; j < full; j += 16) vmax = _mm512_max_ps(vmax, _mm512_loadu_ps(row + j));
    if (full < n) vmax = _mm512_mask_max_ps(vmax, tail, vmax, _mm512_maskz_loadu_ps(tail, row + full));
    const __m512 shift = _mm512_set1_ps(_mm512_reduce_max_ps(vmax));
    __m512 vsum = _mm512_setzero_ps();
    for (int j = 0; j < full; j += 16) {
      const __m512 e = ExpNonPositive(_mm512_mul_ps(_mm512_sub_ps(_mm512_loadu_ps(row + j), shift), vscale));
      _mm512_storeu_ps(row + j, e);
      vsum = _mm512_add_ps(vsum, e);
    }
    if (full < n) {
      const __m512 e =
          ExpNonPositive(_mm512_mul_ps(_mm512_sub_ps(_mm512_maskz_loadu_ps(tail, row + full), shift), vscale));
      _mm512_mask_storeu_ps(row + full, tail, e);
      vsum = _mm512_mask_add_ps(vsum, tail, vsum, e);
    }
    const __m512 inv = _mm512_set1_ps(1.0f / _mm512_reduce_add_ps(vsum));
    for (int j = 0; j < full; j += 16) _mm512_storeu_ps(row + j, _mm512_mul_ps(_mm512_loadu_ps(row + j), inv));
    if (full < n)
      _mm512_mask_storeu_ps(row + full, tail, _mm512_mul_ps(_mm512_maskz_loadu_ps(tail, row + full), inv));
  }
}

}  // namespace dinemo::backbone::detail
