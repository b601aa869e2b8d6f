// The ViT forward's row kernels with AVX-512F: softmax, bias + exact GELU, LayerNorm
// (gemm_avx512.hpp), DINEMO_AVX512_FN functions called only where Avx512Available().
#include <immintrin.h>

#include <cmath>
#include <cstddef>
#include <initializer_list>

#include "gemm_avx512.hpp"

namespace dinemo::backbone::detail {
namespace {

/// eˣ for x ≤ 0 to about 1 ulp: x = n·ln 2 + r with |r| ≤ ln 2 / 2, eʳ by its Taylor polynomial
/// of degree 7 (remainder below 6e-9), times 2ⁿ. Inputs below −87 give e⁻⁸⁷ (≈ 1.6e−38).
DINEMO_AVX512_FN __m512 ExpNonPositive(__m512 x) {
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

/// erfc(z) for z ≥ 0 to a relative error below 1.2e-7: the Chebyshev fit of Press et al.,
/// Numerical Recipes (2nd ed., section 6.2, erfcc), with t = 1 / (1 + z/2).
DINEMO_AVX512_FN __m512 ErfcNonNegative(__m512 z) {
  const __m512 t = _mm512_div_ps(_mm512_set1_ps(1.0f), _mm512_fmadd_ps(z, _mm512_set1_ps(0.5f), _mm512_set1_ps(1.0f)));
  __m512 p = _mm512_set1_ps(0.17087277f);
  for (const float c : {-0.82215223f, 1.48851587f, -1.13520398f, 0.27886807f, -0.18628806f, 0.09678418f,
                        0.37409196f, 1.00002368f, -1.26551223f})
    p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(c));
  // exp(−z² + p) ≤ e^(−1.26 + …) < 1 for z ≥ 0: the non-positive exp applies.
  return _mm512_mul_ps(t, ExpNonPositive(_mm512_sub_ps(p, _mm512_mul_ps(z, z))));
}

/// GELU(x) = x/2 · (1 + erf(x/√2)) = x/2 · erfc(−x/√2), from erfc of |x|/√2.
DINEMO_AVX512_FN __m512 Gelu(__m512 x) {
  const __m512 z = _mm512_mul_ps(_mm512_abs_ps(x), _mm512_set1_ps(0.70710678118654752f));
  const __m512 c = ErfcNonNegative(z);  // erfc(|x|/√2)
  // x ≥ 0: erfc(−z) = 2 − erfc(z); x < 0: erfc(z).
  const __mmask16 neg = _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_LT_OQ);
  const __m512 e = _mm512_mask_blend_ps(neg, _mm512_sub_ps(_mm512_set1_ps(2.0f), c), c);
  return _mm512_mul_ps(_mm512_mul_ps(x, _mm512_set1_ps(0.5f)), e);
}

__mmask16 Tail(int lanes) { return static_cast<__mmask16>((1u << static_cast<unsigned>(lanes)) - 1u); }

}  // namespace

DINEMO_AVX512_FN void SoftmaxRowsAvx512(float* s, int rows, int n, std::ptrdiff_t ld, float scale) {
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

DINEMO_AVX512_FN void BiasGeluAvx512(float* row, const float* bias, int n) {
  int j = 0;
  for (; j + 16 <= n; j += 16)
    _mm512_storeu_ps(row + j, Gelu(_mm512_add_ps(_mm512_loadu_ps(row + j), _mm512_loadu_ps(bias + j))));
  if (j < n) {
    const __mmask16 tail = Tail(n - j);
    _mm512_mask_storeu_ps(row + j, tail,
                          Gelu(_mm512_add_ps(_mm512_maskz_loadu_ps(tail, row + j), _mm512_maskz_loadu_ps(tail, bias + j))));
  }
}

DINEMO_AVX512_FN void LayerNormRowsAvx512(const float* x, int begin, int end, int dim, const float* w, const float* b, float* y,
                         std::size_t ldy, double eps) {
  const int full = dim / 16 * 16;
  const __mmask16 tail = Tail(dim - full);
  for (int i = begin; i < end; ++i) {
    const float* xi = x + static_cast<std::size_t>(i) * static_cast<std::size_t>(dim);
    // Two passes, the sums over 16 lanes (dim/16 terms each) and then across the lanes in double.
    __m512 vs = _mm512_setzero_ps();
    for (int k = 0; k < full; k += 16) vs = _mm512_add_ps(vs, _mm512_loadu_ps(xi + k));
    if (full < dim) vs = _mm512_add_ps(vs, _mm512_maskz_loadu_ps(tail, xi + full));
    alignas(64) float lanes[16];
    _mm512_store_ps(lanes, vs);
    double sum = 0.0;
    for (const float l : lanes) sum += l;
    const float mean = static_cast<float>(sum / dim);
    const __m512 vmean = _mm512_set1_ps(mean);
    __m512 vq = _mm512_setzero_ps();
    for (int k = 0; k < full; k += 16) {
      const __m512 d = _mm512_sub_ps(_mm512_loadu_ps(xi + k), vmean);
      vq = _mm512_fmadd_ps(d, d, vq);
    }
    if (full < dim) {
      const __m512 d = _mm512_maskz_sub_ps(tail, _mm512_maskz_loadu_ps(tail, xi + full), vmean);
      vq = _mm512_fmadd_ps(d, d, vq);
    }
    _mm512_store_ps(lanes, vq);
    double var = 0.0;
    for (const float l : lanes) var += l;
    const __m512 rstd = _mm512_set1_ps(static_cast<float>(1.0 / std::sqrt(var / dim + eps)));
    float* yi = y + static_cast<std::size_t>(i) * ldy;
    for (int k = 0; k < full; k += 16) {
      const __m512 n = _mm512_mul_ps(_mm512_sub_ps(_mm512_loadu_ps(xi + k), vmean), rstd);
      _mm512_storeu_ps(yi + k, _mm512_fmadd_ps(n, _mm512_loadu_ps(w + k), _mm512_loadu_ps(b + k)));
    }
    if (full < dim) {
      const __m512 n = _mm512_mul_ps(_mm512_sub_ps(_mm512_maskz_loadu_ps(tail, xi + full), vmean), rstd);
      _mm512_mask_storeu_ps(yi + full, tail,
                            _mm512_fmadd_ps(n, _mm512_maskz_loadu_ps(tail, w + full), _mm512_maskz_loadu_ps(tail, b + full)));
    }
  }
}

}  // namespace dinemo::backbone::detail
