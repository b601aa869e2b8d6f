// GemmABt safe under concurrent callers, and on several workers (parallel.hpp).
#include "parallel.hpp"

#include <climits>
#include <mutex>

#include "gemm_avx512.hpp"
#include "dinemo/backbone/gemm.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/gemm.hpp"

namespace dinemo::backbone::detail {

bool Avx512Available() {
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  // The compiler's CPU model data checks both CPUID and XCR0 (the OS saves the zmm and mask
  // registers).
  static const bool available = __builtin_cpu_supports("avx512f") != 0;
  return available;
#else
  return false;  // not an x86-64 build: the kernel is not compiled
#endif
}

void ConcurrentGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                       const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc) {
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (Avx512Available()) {
    GemmABtAvx512(m, n, k, A, lda, B, ldb, C, ldc);
    return;
  }
#endif
  if (kGemmUsesOpenBlas) {
    static std::mutex blas;
    const std::unique_lock<std::mutex> lock(blas, std::try_to_lock);
    if (lock.owns_lock()) {
      GemmABt(m, n, k, A, lda, B, ldb, C, ldc);
      return;
    }
  }
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using Stride = Eigen::OuterStride<>;
  const Eigen::Map<const RowMatrix, 0, Stride> a(A, m, k, Stride(lda));
  const Eigen::Map<const RowMatrix, 0, Stride> b(B, n, k, Stride(ldb));
  Eigen::Map<RowMatrix, 0, Stride>(C, m, n, Stride(ldc)).noalias() = a * b.transpose();
}

void ParallelGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads) {
  // Column blocks of whole 32-column panels, one per worker: each worker packs only its own part
  // of B, which row blocks would pack once each.
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  constexpr Eigen::Index kPanel = 32;
  const Eigen::Index panels = (n + kPanel - 1) / kPanel;
  if (threads > 1 && Avx512Available() && panels >= threads) {
    dinemo::detail::ThreadPool::Instance().Run(threads, threads, [&](int t) {
      const Eigen::Index j0 = std::min(n, panels * t / threads * kPanel);
      const Eigen::Index j1 = std::min(n, panels * (t + 1) / threads * kPanel);
      if (j1 > j0) GemmABtAvx512(m, j1 - j0, k, A, lda, B + j0 * ldb, ldb, C + j0, ldc);
    });
    return;
  }
#endif
  ForRows(static_cast<int>(m), threads, [&](int r0, int r1) {
    ConcurrentGemmABt(r1 - r0, n, k, A + static_cast<Eigen::Index>(r0) * lda, lda, B, ldb,
                      C + static_cast<Eigen::Index>(r0) * ldc, ldc);
  });
}

}  // namespace dinemo::backbone::detail

namespace dinemo::backbone {

GemmKernel BackboneGemmKernel() { return detail::Avx512Available() ? GemmKernel::kAvx512 : GemmKernel::kGeneric; }

void BackboneGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads) {
  DINEMO_CHECK(m >= 0 && n >= 0 && k >= 0 && lda >= k && ldb >= k && ldc >= n, "BackboneGemmABt: bad shape m=", m,
               " n=", n, " k=", k, " lda=", lda, " ldb=", ldb, " ldc=", ldc);
  DINEMO_CHECK(threads >= 0, "BackboneGemmABt: threads must be ≥ 0, got ", threads);
  DINEMO_CHECK(m <= INT_MAX, "BackboneGemmABt: m=", m, " exceeds int");
  detail::ParallelGemmABt(m, n, k, A, lda, B, ldb, C, ldc, dinemo::detail::ThreadPool::Resolve(threads));
}

}  // namespace dinemo::backbone
