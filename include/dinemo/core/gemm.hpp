#pragma once
/// \file
/// The large float products of the pose pipeline (the grid ranking's vertex × pixel gains, the
/// clutter scores) as one row-major C = A·Bᵀ.
///
/// Where dinemo was configured with DINEMO_USE_OPENBLAS (on by default; it defines
/// DINEMO_WITH_CBLAS), this is cblas_sgemm of a single-threaded OpenBLAS, which picks its kernels
/// for the CPU at run time: AVX2 + FMA or AVX-512 even in a portable (SSE2) build, where Eigen's
/// product is limited to SSE2 (car ranking GEMM, 1024 × 100 × 128: 1.28 ms with Eigen, 0.44 ms with
/// OpenBLAS on an AMD Zen 2 VM; docs/benchmarks.md). Without it, Eigen's product. Both are
/// tested against a double-precision loop. A multi-threaded OpenBLAS would run its own threads
/// inside dinemo's, so the build links the serial one (`OpenBlasIsSequential` tells).

#include <Eigen/Core>

#include "dinemo/core/error.hpp"

#if defined(DINEMO_WITH_CBLAS)
#include <cblas.h>  // OpenBLAS's: it declares openblas_get_parallel too
#endif

#include <algorithm>
#include <climits>

namespace dinemo {

/// True where GemmABt runs on OpenBLAS (DINEMO_WITH_CBLAS).
inline constexpr bool kGemmUsesOpenBlas =
#if defined(DINEMO_WITH_CBLAS)
    true;
#else
    false;
#endif

/// True where the OpenBLAS linked runs on the calling thread only (false without OpenBLAS).
[[nodiscard]] inline bool OpenBlasIsSequential() {
#if defined(DINEMO_WITH_CBLAS)
  return openblas_get_parallel() == 0;
#else
  return false;
#endif
}

/// C = A·Bᵀ, all row-major float: A is m×k with rows lda apart, B is n×k with rows ldb apart, C is
/// m×n with rows ldc apart (each ≥ the row length; C must not overlap A or B).
inline void GemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda, const float* B,
                    Eigen::Index ldb, float* C, Eigen::Index ldc) {
  DINEMO_CHECK(m >= 0 && n >= 0 && k >= 0 && lda >= k && ldb >= k && ldc >= n, "GemmABt: bad shape m=", m,
               " n=", n, " k=", k, " lda=", lda, " ldb=", ldb, " ldc=", ldc);
  if (m == 0 || n == 0) return;
  if (k == 0) {  // an empty sum
    for (Eigen::Index i = 0; i < m; ++i) std::fill_n(C + i * ldc, n, 0.0f);
    return;
  }
#if defined(DINEMO_WITH_CBLAS)
  DINEMO_CHECK(m <= INT_MAX && n <= INT_MAX && lda <= INT_MAX && ldb <= INT_MAX && ldc <= INT_MAX,
               "GemmABt: a dimension exceeds CBLAS's int");
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, static_cast<int>(m), static_cast<int>(n), static_cast<int>(k),
              1.0f, A, static_cast<int>(lda), B, static_cast<int>(ldb), 0.0f, C, static_cast<int>(ldc));
#else
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using Stride = Eigen::OuterStride<>;
  const Eigen::Map<const RowMatrix, 0, Stride> a(A, m, k, Stride(lda));
  const Eigen::Map<const RowMatrix, 0, Stride> b(B, n, k, Stride(ldb));
  Eigen::Map<RowMatrix, 0, Stride>(C, m, n, Stride(ldc)).noalias() = a * b.transpose();
#endif
}

}  // namespace dinemo
