#pragma once
// A reentrant single-precision GEMM on AVX-512F kernels, for the backbones' forwards. Debian's
// OpenBLAS 0.3.21 does not recognise every AVX-512 CPU (AMD family 26 gets its AVX2 kernels) and
// its serial build takes one caller at a time; this kernel knows no CPU model, only the
// instruction set, and any number of threads may call it at once.

#include <cstddef>

/// The AVX-512 code of gemm_avx512.cpp and vit_kernels_avx512.cpp: only the functions so marked
/// are compiled for AVX-512F, not the units. The standard library's templates those units use
/// (std::min, std::fill, ...) are instantiated for the baseline ISA, so no copy with AVX-512
/// instructions can stand in for the ones other units emit (the linker keeps one of each).
#define DINEMO_AVX512_FN __attribute__((target("avx512f,fma")))

namespace dinemo::backbone::detail {

/// True where the CPU has AVX-512F and the OS saves its registers: only then may
/// GemmABtAvx512 be called. Evaluated once.
[[nodiscard]] bool Avx512Available();

/// C = A·Bᵀ, row-major float: A is m×k (rows lda apart), B is n×k (rows ldb apart), C is m×n
/// (rows ldc apart); C must not overlap A or B. Single-threaded; per-thread packing buffers that
/// grow to the largest block and are then reused. Requires Avx512Available().
void GemmABtAvx512(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, const float* A, std::ptrdiff_t lda,
                   const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc);

/// Sizes the calling thread's packing buffers for the largest block (416 KiB), so that its later
/// products allocate nothing.
void ReserveGemmBuffersAvx512();

/// Floats of B (n×k) packed into the kernel's panels: ⌈n/32⌉·32·k.
[[nodiscard]] std::size_t PackedPanelsSize(std::ptrdiff_t n, std::ptrdiff_t k);

/// Packs B (n×k, rows ldb apart) into PackedPanelsSize(n, k) floats at `panels` (64-byte aligned).
void PackBPanelsAvx512(std::ptrdiff_t n, std::ptrdiff_t k, const float* B, std::ptrdiff_t ldb, float* panels);

/// The same panels from B's transpose Bt (k×n, rows ldbt apart): row copies, no transpose.
void PackBtPanelsAvx512(std::ptrdiff_t n, std::ptrdiff_t k, const float* Bt, std::ptrdiff_t ldbt, float* panels);

/// Columns [j_begin, j_end) of C = A·Bᵀ from B's packed panels (B is n×k); j_begin is a multiple
/// of 32. Requires Avx512Available().
void GemmABtPackedAvx512(std::ptrdiff_t m, std::ptrdiff_t j_begin, std::ptrdiff_t j_end, std::ptrdiff_t n,
                         std::ptrdiff_t k, const float* A, std::ptrdiff_t lda, const float* panels, float* C,
                         std::ptrdiff_t ldc);

/// Each of `rows` rows of n values (rows ld apart) becomes softmax(scale · row), the maximum
/// subtracted first (vit_kernels_avx512.cpp). Requires Avx512Available(), as the two below.
void SoftmaxRowsAvx512(float* s, int rows, int n, std::ptrdiff_t ld, float scale);

/// row[j] = GELU(row[j] + bias[j]) for j < n, the exact (erf) GELU to about 1e-7.
void BiasGeluAvx512(float* row, const float* bias, int n);

/// y[i] = LayerNorm(x[i]) · w + b for rows [begin, end) of x (dim values each, contiguous rows),
/// into rows ldy apart: mean and variance in two passes, lane sums combined in double.
void LayerNormRowsAvx512(const float* x, int begin, int end, int dim, const float* w, const float* b, float* y,
                         std::size_t ldy, double eps);

}  // namespace dinemo::backbone::detail
