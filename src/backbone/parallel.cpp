// GemmABt safe under concurrent callers (parallel.hpp).
#include "parallel.hpp"

#include <mutex>

#include "dinemo/core/gemm.hpp"

namespace dinemo::backbone::detail {

void ConcurrentGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                       const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc) {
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

}  // namespace dinemo::backbone::detail
