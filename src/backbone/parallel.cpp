// GemmABt safe under concurrent callers, and on several workers (parallel.hpp).
#include "parallel.hpp"

#include <algorithm>
#include <atomic>
#include <climits>
#include <cstdint>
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
  if (BackboneGemmKernel() == GemmKernel::kAvx512) {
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

void SoftmaxRows(float* s, int rows, int n, Eigen::Index ld, float scale) {
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (BackboneGemmKernel() == GemmKernel::kAvx512) {
    SoftmaxRowsAvx512(s, rows, n, ld, scale);
    return;
  }
#endif
  for (int i = 0; i < rows; ++i) {
    Eigen::Map<Eigen::ArrayXf> r(s + static_cast<Eigen::Index>(i) * ld, n);
    r = ((r - r.maxCoeff()) * scale).exp();
    r *= 1.0f / r.sum();
  }
}

namespace {

/// Runs fn(j0, j1) over column blocks of [0, n) made of whole 32-column panels (the AVX-512
/// kernel's), one block per worker, at most one worker per panel: each worker packs only its own
/// part of B, which row blocks would pack once each.
template <typename Fn>
void ForColumnPanels(Eigen::Index n, int threads, Fn&& fn) {
  constexpr Eigen::Index kPanel = 32;
  const Eigen::Index panels = (n + kPanel - 1) / kPanel;
  const int workers = static_cast<int>(std::min<Eigen::Index>(threads, std::max<Eigen::Index>(panels, 1)));
  const auto run = [&](int t) {
    const Eigen::Index j0 = std::min(n, panels * t / workers * kPanel);
    const Eigen::Index j1 = std::min(n, panels * (t + 1) / workers * kPanel);
    if (j1 > j0) fn(j0, j1);
  };
  if (workers <= 1) {
    run(0);
  } else {
    dinemo::detail::ThreadPool::Instance().Run(workers, workers, run);
  }
}

}  // namespace

void ParallelGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads) {
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (threads > 1 && BackboneGemmKernel() == GemmKernel::kAvx512 && (n + 31) / 32 >= threads) {
    ForColumnPanels(n, threads, [&](Eigen::Index j0, Eigen::Index j1) {
      GemmABtAvx512(m, j1 - j0, k, A, lda, B + j0 * ldb, ldb, C + j0, ldc);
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

namespace {
std::atomic<int>& ChosenKernel() {  // −1: not chosen (the best the CPU has)
  static std::atomic<int> chosen{-1};
  return chosen;
}
}  // namespace

GemmKernel BackboneGemmKernel() {
  const int chosen = ChosenKernel().load(std::memory_order_relaxed);
  if (chosen >= 0) return static_cast<GemmKernel>(chosen);
  return detail::Avx512Available() ? GemmKernel::kAvx512 : GemmKernel::kGeneric;
}

void SetBackboneGemmKernel(GemmKernel kernel) {
  DINEMO_CHECK(kernel != GemmKernel::kAvx512 || detail::Avx512Available(),
               "SetBackboneGemmKernel: this CPU (or this build) has no AVX-512F kernel");
  ChosenKernel().store(static_cast<int>(kernel), std::memory_order_relaxed);
}

void BackboneGemmABt(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* A, Eigen::Index lda,
                     const float* B, Eigen::Index ldb, float* C, Eigen::Index ldc, int threads) {
  DINEMO_CHECK(m >= 0 && n >= 0 && k >= 0 && lda >= k && ldb >= k && ldc >= n, "BackboneGemmABt: bad shape m=", m,
               " n=", n, " k=", k, " lda=", lda, " ldb=", ldb, " ldc=", ldc);
  DINEMO_CHECK(threads >= 0, "BackboneGemmABt: threads must be ≥ 0, got ", threads);
  DINEMO_CHECK(m <= INT_MAX, "BackboneGemmABt: m=", m, " exceeds int");
  detail::ParallelGemmABt(m, n, k, A, lda, B, ldb, C, ldc, dinemo::detail::ThreadPool::Resolve(threads));
}

void ReserveBackboneGemmBuffers(int threads) {
  DINEMO_CHECK(threads >= 0, "ReserveBackboneGemmBuffers: threads must be ≥ 0, got ", threads);
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (BackboneGemmKernel() != GemmKernel::kAvx512) return;
  // The pool's workers live as long as the process, so each is sized once: `reserved` is the
  // most threads sized so far. The calling thread may be a new one at every call.
  static std::atomic<int> reserved{1};
  threads = dinemo::detail::ThreadPool::Resolve(threads);
  if (threads <= reserved.load(std::memory_order_acquire)) {
    detail::ReserveGemmBuffersAvx512();
    return;
  }
  const int done =
      dinemo::detail::ThreadPool::Instance().RunOnEach(threads, [](int) { detail::ReserveGemmBuffersAvx512(); });
  int seen = reserved.load(std::memory_order_relaxed);
  while (done > seen && !reserved.compare_exchange_weak(seen, done, std::memory_order_release)) {
  }
#else
  (void)threads;
#endif
}

std::size_t PackedGemmB::PackedFloats(Eigen::Index n, Eigen::Index k, [[maybe_unused]] bool panels) {
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (panels) return detail::PackedPanelsSize(n, k);
#endif
  return static_cast<std::size_t>(n) * static_cast<std::size_t>(k);
}

float* PackedGemmB::Reserve(std::size_t floats) {
  constexpr std::size_t kAlignFloats = 16;  // 64 bytes
  if (storage_.size() < floats + kAlignFloats) storage_.resize(floats + kAlignFloats);
  const auto address = reinterpret_cast<std::uintptr_t>(storage_.data());
  offset_ = (kAlignFloats - (address / sizeof(float)) % kAlignFloats) % kAlignFloats;
  return storage_.data() + offset_;
}

void PackedGemmB::Assign(const float* B, Eigen::Index n, Eigen::Index k, Eigen::Index ldb) {
  Pack(B, n, k, ldb, /*transposed=*/false);
}

void PackedGemmB::AssignTransposed(const float* Bt, Eigen::Index n, Eigen::Index k, Eigen::Index ldbt) {
  Pack(Bt, n, k, ldbt, /*transposed=*/true);
}

void PackedGemmB::ReserveFor(Eigen::Index n, Eigen::Index k) {
  DINEMO_CHECK(n >= 0 && k >= 0, "PackedGemmB::ReserveFor: bad shape n=", n, " k=", k);
  Reserve(PackedFloats(n, k, BackboneGemmKernel() == GemmKernel::kAvx512));
  n_ = k_ = 0;
}

void PackedGemmB::Pack(const float* src, Eigen::Index n, Eigen::Index k, Eigen::Index ld, bool transposed) {
  DINEMO_CHECK(n >= 0 && k >= 0 && ld >= (transposed ? n : k) && (src != nullptr || n * k == 0),
               "PackedGemmB: bad shape n=", n, " k=", k, transposed ? " ldbt=" : " ldb=", ld);
  n_ = n;
  k_ = k;
  panels_ = BackboneGemmKernel() == GemmKernel::kAvx512;
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (panels_) {
    float* panels = Reserve(PackedFloats(n, k, true));
    if (transposed) {
      detail::PackBtPanelsAvx512(n, k, src, ld, panels);
    } else {
      detail::PackBPanelsAvx512(n, k, src, ld, panels);
    }
    return;
  }
#endif
  float* dst = Reserve(PackedFloats(n, k, false));  // B dense, n × k
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index p = 0; p < k; ++p) dst[j * k + p] = transposed ? src[p * ld + j] : src[j * ld + p];
}

void BackboneGemmABt(Eigen::Index m, const float* A, Eigen::Index lda, const PackedGemmB& B, float* C,
                     Eigen::Index ldc, int threads) {
  const Eigen::Index n = B.rows(), k = B.depth();
  DINEMO_CHECK(m >= 0 && lda >= k && ldc >= n, "BackboneGemmABt: bad shape m=", m, " n=", n, " k=", k,
               " lda=", lda, " ldc=", ldc);
  DINEMO_CHECK(threads >= 0, "BackboneGemmABt: threads must be ≥ 0, got ", threads);
  DINEMO_CHECK(m <= INT_MAX, "BackboneGemmABt: m=", m, " exceeds int");
  threads = dinemo::detail::ThreadPool::Resolve(threads);
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (B.avx512_panels()) {
    detail::ForColumnPanels(n, threads, [&](Eigen::Index j0, Eigen::Index j1) {
      detail::GemmABtPackedAvx512(m, j0, j1, n, k, A, lda, B.data(), C, ldc);
    });
    return;
  }
#endif
  detail::ParallelGemmABt(m, n, k, A, lda, B.data(), k, C, ldc, threads);
}

}  // namespace dinemo::backbone
