#pragma once
// What the backbones' forwards run in parallel on the library's pool: row blocks, a GemmABt that
// several of them may call at the same time, and a GemmABt split over workers.

#include <Eigen/Core>
#include <algorithm>

#include "dinemo/core/thread_pool.hpp"

namespace dinemo::backbone::detail {

/// Runs fn(r0, r1) over row blocks of [0, rows) on `threads` workers of the pool, about four
/// blocks per worker handed out as workers free up (uneven blocks balance, and the worker on
/// OpenBLAS takes more of them than those on Eigen).
template <typename Fn>
void ForRows(int rows, int threads, Fn&& fn) {
  if (threads <= 1 || rows < 2) {
    fn(0, rows);
    return;
  }
  const int blocks = std::min(rows, 4 * threads);
  dinemo::detail::ThreadPool::Instance().Run(blocks, threads, [&](int b) {
    const int r0 = static_cast<int>(static_cast<long long>(rows) * b / blocks);
    const int r1 = static_cast<int>(static_cast<long long>(rows) * (b + 1) / blocks);
    if (r1 > r0) fn(r0, r1);
  });
}

/// C = A·Bᵀ as core/gemm.hpp's GemmABt (row-major, leading dimensions lda, ldb, ldc), safe under
/// concurrent callers. On an AVX-512 CPU every caller runs gemm_avx512.hpp's kernel. Elsewhere:
/// Debian's serial OpenBLAS is built without USE_LOCKING, so concurrent calls may corrupt its
/// buffers; one caller at a time runs on OpenBLAS, and a caller that finds it busy runs Eigen's
/// product.
void ConcurrentGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                       const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc);

/// Each of `rows` rows of n floats (rows ld apart) becomes softmax(scale · row), its maximum
/// subtracted first; the AVX-512 kernel where the GEMM runs on it, else Eigen's arrays.
void SoftmaxRows(float* s, int rows, int n, Eigen::Index ld, float scale);

/// The same product on `threads` workers of the pool (1 = the calling thread).
void ParallelGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads);

}  // namespace dinemo::backbone::detail
