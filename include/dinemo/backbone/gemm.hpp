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

#include <cstddef>
#include <vector>

namespace dinemo::backbone {

/// Which kernel BackboneGemmABt runs.
enum class GemmKernel {
  kAvx512,   ///< dinemo's AVX-512F kernel
  kGeneric,  ///< core/gemm.hpp (OpenBLAS where configured, else Eigen), Eigen for concurrent callers
};

/// The kernel BackboneGemmABt runs: kAvx512 wherever the CPU has it, unless SetBackboneGemmKernel
/// chose otherwise.
[[nodiscard]] GemmKernel BackboneGemmKernel();

/// Chooses the kernel for the products and packings that follow, process-wide (tests and
/// benchmarks compare the two on one machine). dinemo::Error for kAvx512 on a CPU without it.
/// A PackedGemmB keeps the layout it was packed in, whatever is chosen later.
void SetBackboneGemmKernel(GemmKernel kernel);

/// C = A·Bᵀ, row-major float: A is m×k with rows lda apart, B is n×k with rows ldb apart, C is m×n
/// with rows ldc apart (each ≥ its row length; C must not overlap A or B). `threads` workers of
/// the pool share it (1 = the calling thread, 0 = one per core); any number of threads may call
/// at once. No allocation once each calling thread has seen its largest block, or after
/// ReserveBackboneGemmBuffers. dinemo::Error on a bad shape.
void BackboneGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads = 1);

/// Sizes the AVX-512 kernel's per-thread packing buffers for its largest block on the calling
/// thread and on the pool's workers that `threads` (1 = the calling thread, 0 = one per core)
/// would use, so that products on those threads allocate nothing whichever of them a call hands
/// its tasks to. The pool's workers are sized once per process; a later call costs a few
/// compares. Nothing to do for the other kernel.
void ReserveBackboneGemmBuffers(int threads);

/// B (n×k) laid out once for BackboneGemmABt: a layer's weights, which every call would otherwise
/// pack again. It holds the AVX-512 kernel's panels where that kernel runs, else a dense copy.
/// Movable, not copyable (the panels' alignment is an offset into the buffer).
class PackedGemmB {
 public:
  PackedGemmB() = default;
  /// Packs B, row-major n×k with rows ldb apart (ldb ≥ k). dinemo::Error on a bad shape.
  PackedGemmB(const float* B, Eigen::Index n, Eigen::Index k, Eigen::Index ldb) { Assign(B, n, k, ldb); }
  /// Packs B anew into the same buffer (no allocation unless it must grow).
  void Assign(const float* B, Eigen::Index n, Eigen::Index k, Eigen::Index ldb);
  /// Packs B given as its transpose Bt, row-major k×n with rows ldbt apart (ldbt ≥ n).
  void AssignTransposed(const float* Bt, Eigen::Index n, Eigen::Index k, Eigen::Index ldbt);
  /// Room for a later Assign or AssignTransposed of an n×k B without allocating. What was packed
  /// is dropped (rows() and depth() become 0).
  void ReserveFor(Eigen::Index n, Eigen::Index k);
  PackedGemmB(PackedGemmB&&) noexcept = default;
  PackedGemmB& operator=(PackedGemmB&&) noexcept = default;
  PackedGemmB(const PackedGemmB&) = delete;
  PackedGemmB& operator=(const PackedGemmB&) = delete;
  ~PackedGemmB() = default;

  [[nodiscard]] Eigen::Index rows() const { return n_; }   ///< n
  [[nodiscard]] Eigen::Index depth() const { return k_; }  ///< k
  /// The packed floats (layout private to the kernel).
  [[nodiscard]] const float* data() const { return storage_.data() + offset_; }
  /// True where data() holds the AVX-512 kernel's panels, false where it is B, dense (n×k).
  [[nodiscard]] bool avx512_panels() const { return panels_; }
  /// Bytes held.
  [[nodiscard]] std::size_t bytes() const { return storage_.size() * sizeof(float); }

 private:
  /// Floats an n×k B takes: the AVX-512 kernel's panels, or B dense.
  static std::size_t PackedFloats(Eigen::Index n, Eigen::Index k, bool panels);
  /// Sizes storage_ for `floats` values from a 64-byte boundary (kept when large enough).
  float* Reserve(std::size_t floats);
  /// Assign (src is B, n×k) or AssignTransposed (src is Bᵀ, k×n), rows `ld` apart.
  void Pack(const float* src, Eigen::Index n, Eigen::Index k, Eigen::Index ld, bool transposed);

  Eigen::Index n_ = 0, k_ = 0;
  bool panels_ = false;
  std::size_t offset_ = 0;
  std::vector<float> storage_;
};

/// C = A·Bᵀ with B packed: A is m×B.depth() (rows lda apart), C is m×B.rows() (rows ldc apart).
/// Otherwise as the overload above.
void BackboneGemmABt(Eigen::Index m, const float* A, Eigen::Index lda, const PackedGemmB& B, float* C,
                     Eigen::Index ldc, int threads = 1);

}  // namespace dinemo::backbone
