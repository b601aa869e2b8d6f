#pragma once
/// \file
/// The single-precision GEMM of the native backbones' forwards, C = A·Bᵀ, safe under concurrent
/// callers and splittable over the library's pool.
///
/// On an x86-64 CPU with AVX-512F (and an OS that saves its registers) every call runs dinemo's
/// own AVX-512 kernel (register tile 12 × 32, B packed per 32-column panel, A per row block). It
/// knows no CPU model, only the instruction set: Debian's OpenBLAS 0.3.21 gives CPUs it does not
/// recognise (AMD family 26) its AVX2 kernels, and its serial build takes one caller at a time.
/// Elsewhere the call goes to core/gemm.hpp's GemmABt (OpenBLAS, one caller at a time, the
/// others on Eigen's product).

#include <Eigen/Core>

namespace dinemo::backbone {

/// Which kernel BackboneGemmABt runs.
enum class GemmKernel {
  kAvx512,   ///< dinemo's AVX-512F kernel
  kGeneric,  ///< core/gemm.hpp (OpenBLAS where configured, else Eigen), Eigen for concurrent callers
};

/// The kernel BackboneGemmABt runs on this machine (decided once per process).
[[nodiscard]] GemmKernel BackboneGemmKernel();

/// C = A·Bᵀ, row-major float: A is m×k with rows lda apart, B is n×k with rows ldb apart, C is m×n
/// with rows ldc apart (each ≥ its row length; C must not overlap A or B). `threads` workers of
/// the pool share it (1 = the calling thread, 0 = one per core); any number of threads may call
/// at once. No allocation once each calling thread has seen its largest block. dinemo::Error on a
/// bad shape.
void BackboneGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads = 1);

}  // namespace dinemo::backbone
