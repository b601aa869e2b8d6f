#pragma once
// GemmABt for callers that may run at the same time on several threads (the row blocks and heads
// of the backbones' forwards on the library's pool).

#include <Eigen/Core>

namespace dinemo::backbone::detail {

/// C = A·Bᵀ as core/gemm.hpp's GemmABt (row-major, leading dimensions lda, ldb, ldc). Debian's
/// serial OpenBLAS is built without USE_LOCKING, so concurrent calls may corrupt its buffers:
/// one caller at a time runs on OpenBLAS, and a caller that finds it busy runs Eigen's product.
void ConcurrentGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                       const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc);

}  // namespace dinemo::backbone::detail
