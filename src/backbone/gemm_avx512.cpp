// C = A·Bᵀ with AVX-512F kernels (gemm_avx512.hpp). The kernels are the DINEMO_AVX512_FN
// functions; nothing here is called unless the CPU and the OS support AVX-512 (Avx512Available).
#include "gemm_avx512.hpp"

#include <immintrin.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstring>
#include <new>
#include <utility>
#include <vector>

namespace dinemo::backbone::detail {
namespace {

// Register tile: kMr rows × kNr columns of C held in 2·kMr zmm accumulators (24 of 32).
constexpr int kMr = 12;
constexpr int kNr = 32;
// Cache blocks: a packed B panel (kKc × kNr floats, 32 KiB) stays in L1 while every A panel of
// the row block streams from L2 (at most kMc × kKc floats, 384 KiB).
constexpr int kKc = 256;
constexpr int kMc = 384;

/// Cache-line-aligned storage for the packed panels (aligned zmm loads).
template <typename T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() = default;
  template <typename U>
  explicit AlignedAllocator(const AlignedAllocator<U>& /*other*/) {}
  T* allocate(std::size_t count) {
    return static_cast<T*>(::operator new(count * sizeof(T), std::align_val_t{64}));
  }
  void deallocate(T* ptr, std::size_t /*count*/) { ::operator delete(ptr, std::align_val_t{64}); }
  friend bool operator==(const AlignedAllocator& /*a*/, const AlignedAllocator& /*b*/) { return true; }
};

/// The per-thread packing buffers; they grow to the largest block seen and are then reused.
struct PackBuffers {
  std::vector<float, AlignedAllocator<float>> a;  // ⌈mc/kMr⌉ panels of kc × kMr
  std::vector<float, AlignedAllocator<float>> b;  // one panel of kc × kNr
};

PackBuffers& Buffers() {
  thread_local PackBuffers buffers;
  return buffers;
}

/// Ap[panel][p][r] = A[i0 + panel·kMr + r][p0 + p], rows past `mc` zero.
void PackA(const float* A, std::ptrdiff_t lda, int mc, int kc, float* Ap) {
  for (int i = 0; i < mc; i += kMr) {
    const int rows = std::min(kMr, mc - i);
    float* dst = Ap + static_cast<std::ptrdiff_t>(i) * kc;
    for (int r = 0; r < rows; ++r) {
      const float* src = A + static_cast<std::ptrdiff_t>(i + r) * lda;
      for (int p = 0; p < kc; ++p) dst[p * kMr + r] = src[p];
    }
    for (int r = rows; r < kMr; ++r)
      for (int p = 0; p < kc; ++p) dst[p * kMr + r] = 0.0f;
  }
}

/// Bp[p][c] = B[j0 + c][p0 + p] for c < nc, zero for nc ≤ c < kNr.
void PackB(const float* B, std::ptrdiff_t ldb, int nc, int kc, float* Bp) {
  if (nc < kNr) std::memset(Bp, 0, sizeof(float) * static_cast<std::size_t>(kc) * kNr);
  for (int c = 0; c < nc; ++c) {
    const float* src = B + static_cast<std::ptrdiff_t>(c) * ldb;
    for (int p = 0; p < kc; ++p) Bp[p * kNr + c] = src[p];
  }
}

/// The kMr × kNr tile: C (rows × two 16-lane halves, masked by m0 and m1) = or += Ap·Bp. Bp is
/// 64-byte aligned.
template <int Rows>
DINEMO_AVX512_FN void MicroKernel(int kc, const float* Ap, const float* Bp, float* C, std::ptrdiff_t ldc, __mmask16 m0,
                 __mmask16 m1, bool accumulate) {
  __m512 c0[Rows];
  __m512 c1[Rows];
#pragma GCC unroll 12
  for (int r = 0; r < Rows; ++r) {
    c0[r] = _mm512_setzero_ps();
    c1[r] = _mm512_setzero_ps();
  }
  for (int p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_load_ps(Bp);
    const __m512 b1 = _mm512_load_ps(Bp + 16);
#pragma GCC unroll 12
    for (int r = 0; r < Rows; ++r) {
      const __m512 a = _mm512_set1_ps(Ap[r]);
      c0[r] = _mm512_fmadd_ps(a, b0, c0[r]);
      c1[r] = _mm512_fmadd_ps(a, b1, c1[r]);
    }
    Ap += kMr;
    Bp += kNr;
  }
#pragma GCC unroll 12
  for (int r = 0; r < Rows; ++r) {
    float* row = C + static_cast<std::ptrdiff_t>(r) * ldc;
    if (accumulate) {
      c0[r] = _mm512_add_ps(c0[r], _mm512_maskz_loadu_ps(m0, row));
      c1[r] = _mm512_add_ps(c1[r], _mm512_maskz_loadu_ps(m1, row + 16));
    }
    _mm512_mask_storeu_ps(row, m0, c0[r]);
    _mm512_mask_storeu_ps(row + 16, m1, c1[r]);
  }
}

using MicroFn = void (*)(int, const float*, const float*, float*, std::ptrdiff_t, __mmask16, __mmask16, bool);

template <int... R>
constexpr auto MakeMicroTable(std::integer_sequence<int, R...>) {
  return std::array<MicroFn, sizeof...(R)>{&MicroKernel<R + 1>...};
}
// kMicro[r − 1] handles a tile of r rows.
constexpr auto kMicro = MakeMicroTable(std::make_integer_sequence<int, kMr>{});

__mmask16 LaneMask(int lanes) {
  return lanes >= 16 ? static_cast<__mmask16>(0xFFFF)
                     : static_cast<__mmask16>((1u << static_cast<unsigned>(std::max(lanes, 0))) - 1u);
}

/// Where the kc × kNr panel of columns [j0, j0 + kNr) and depth [p0, p0 + kc) comes from: packed
/// here from B, or taken from panels packed once (PackBPanelsAvx512).
struct PackOnTheFly {
  const float* B;
  std::ptrdiff_t ldb;
  float* buffer;
  const float* Panel(std::ptrdiff_t j0, int nc, std::ptrdiff_t p0, int kc) const {
    PackB(B + j0 * ldb + p0, ldb, nc, kc, buffer);
    return buffer;
  }
};
struct Prepacked {
  const float* panels;
  std::ptrdiff_t n_padded;
  const float* Panel(std::ptrdiff_t j0, int /*nc*/, std::ptrdiff_t p0, int kc) const {
    return panels + p0 * n_padded + j0 * kc;
  }
};

/// C[:, j_begin, j_end) = A·Bᵀ for those columns; j_begin is a multiple of kNr.
template <typename Source>
void Gemm(std::ptrdiff_t m, std::ptrdiff_t j_begin, std::ptrdiff_t j_end, std::ptrdiff_t k, const float* A,
          std::ptrdiff_t lda, const Source& source, float* C, std::ptrdiff_t ldc) {
  if (m <= 0 || j_end <= j_begin) return;
  if (k <= 0) {
    for (std::ptrdiff_t i = 0; i < m; ++i) std::fill(C + i * ldc + j_begin, C + i * ldc + j_end, 0.0f);
    return;
  }
  PackBuffers& buf = Buffers();
  const int mc_max = static_cast<int>(std::min<std::ptrdiff_t>(m, kMc));
  const int kc_max = static_cast<int>(std::min<std::ptrdiff_t>(k, kKc));
  const std::size_t a_size = static_cast<std::size_t>((mc_max + kMr - 1) / kMr) * kMr * kc_max;
  if (buf.a.size() < a_size) buf.a.resize(a_size);
  for (std::ptrdiff_t i0 = 0; i0 < m; i0 += kMc) {
    const int mc = static_cast<int>(std::min<std::ptrdiff_t>(kMc, m - i0));
    for (std::ptrdiff_t p0 = 0; p0 < k; p0 += kKc) {
      const int kc = static_cast<int>(std::min<std::ptrdiff_t>(kKc, k - p0));
      const bool accumulate = p0 > 0;
      PackA(A + i0 * lda + p0, lda, mc, kc, buf.a.data());
      for (std::ptrdiff_t j0 = j_begin; j0 < j_end; j0 += kNr) {
        const int nc = static_cast<int>(std::min<std::ptrdiff_t>(kNr, j_end - j0));
        const float* panel = source.Panel(j0, nc, p0, kc);
        const __mmask16 m0 = LaneMask(nc);
        const __mmask16 m1 = LaneMask(nc - 16);
        for (int i = 0; i < mc; i += kMr) {
          const int rows = std::min(kMr, mc - i);
          kMicro[static_cast<std::size_t>(rows - 1)](kc, buf.a.data() + static_cast<std::ptrdiff_t>(i) * kc, panel,
                                                     C + (i0 + i) * ldc + j0, ldc, m0, m1, accumulate);
        }
      }
    }
  }
}

}  // namespace

void ReserveGemmBuffersAvx512() {
  PackBuffers& buf = Buffers();
  const std::size_t a_max = static_cast<std::size_t>((kMc + kMr - 1) / kMr) * kMr * kKc;
  if (buf.a.size() < a_max) buf.a.resize(a_max);
  if (buf.b.size() < static_cast<std::size_t>(kKc) * kNr) buf.b.resize(static_cast<std::size_t>(kKc) * kNr);
}

void GemmABtAvx512(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const float* A, std::ptrdiff_t lda,
                   const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc) {
  PackBuffers& buf = Buffers();
  if (buf.b.size() < static_cast<std::size_t>(kKc) * kNr) buf.b.resize(static_cast<std::size_t>(kKc) * kNr);
  Gemm(m, 0, n, k, A, lda, PackOnTheFly{B, ldb, buf.b.data()}, C, ldc);
}

std::size_t PackedPanelsSize(std::ptrdiff_t n, std::ptrdiff_t k) {
  return static_cast<std::size_t>((n + kNr - 1) / kNr * kNr) * static_cast<std::size_t>(k);
}

void PackBPanelsAvx512(std::ptrdiff_t n, std::ptrdiff_t k, const float* B, std::ptrdiff_t ldb, float* panels) {
  const std::ptrdiff_t n_padded = (n + kNr - 1) / kNr * kNr;
  for (std::ptrdiff_t p0 = 0; p0 < k; p0 += kKc) {
    const int kc = static_cast<int>(std::min<std::ptrdiff_t>(kKc, k - p0));
    for (std::ptrdiff_t j0 = 0; j0 < n; j0 += kNr)
      PackB(B + j0 * ldb + p0, ldb, static_cast<int>(std::min<std::ptrdiff_t>(kNr, n - j0)), kc,
            panels + p0 * n_padded + j0 * kc);
  }
}

void PackBtPanelsAvx512(std::ptrdiff_t n, std::ptrdiff_t k, const float* Bt, std::ptrdiff_t ldbt, float* panels) {
  const std::ptrdiff_t n_padded = (n + kNr - 1) / kNr * kNr;
  for (std::ptrdiff_t p0 = 0; p0 < k; p0 += kKc) {
    const int kc = static_cast<int>(std::min<std::ptrdiff_t>(kKc, k - p0));
    for (std::ptrdiff_t j0 = 0; j0 < n; j0 += kNr) {
      // Row p of the panel is Bt's row p0 + p, columns [j0, j0 + kNr): a copy, no transpose.
      const int nc = static_cast<int>(std::min<std::ptrdiff_t>(kNr, n - j0));
      float* dst = panels + p0 * n_padded + j0 * kc;
      for (int p = 0; p < kc; ++p) {
        const float* src = Bt + (p0 + p) * ldbt + j0;
        std::memcpy(dst + p * kNr, src, sizeof(float) * static_cast<std::size_t>(nc));
        std::fill(dst + p * kNr + nc, dst + (p + 1) * kNr, 0.0f);
      }
    }
  }
}

void GemmABtPackedAvx512(std::ptrdiff_t m, std::ptrdiff_t j_begin, std::ptrdiff_t j_end, std::ptrdiff_t n,
                         std::ptrdiff_t k, const float* A, std::ptrdiff_t lda, const float* panels, float* C,
                         std::ptrdiff_t ldc) {
  Gemm(m, j_begin, j_end, k, A, lda, Prepacked{panels, (n + kNr - 1) / kNr * kNr}, C, ldc);
}

}  // namespace dinemo::backbone::detail
