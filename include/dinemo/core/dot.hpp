#pragma once
/// \file
/// The float dot product of feature rows (D values each) that the likelihoods evaluate per pixel
/// and per vertex, on the widest vector unit of the CPU it runs on.
///
/// A portable (x86-64 baseline) build limits Eigen to SSE2. On x86-64 with GCC or Clang the kernel
/// is chosen at the first use from CPUID: AVX-512F, else AVX2 with FMA, else Eigen's dot; the
/// environment variable DINEMO_DOT_KERNEL names one instead (ChooseDotKernel), and SetDotKernel
/// changes it. Only the functions marked with a `target` attribute use the wider instruction
/// sets; they contain intrinsics alone, no templates, so no copy of a shared inline function is
/// compiled for an instruction set another unit's caller lacks. Elsewhere (other CPUs, other
/// compilers) Dot is Eigen's dot.
///
/// Each kernel sums in its own order (lanes of 16, 8 or 4 floats, combined at the end), so the
/// result differs between kernels by float rounding, about n · 2⁻²⁴ of Σ|aᵢ bᵢ|; a kernel gives the
/// same result for the same inputs every time. Tests compare each against a double loop.

#include <Eigen/Core>
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <string>
#include <string_view>

#include "dinemo/core/error.hpp"

#if (defined(__x86_64__) || defined(_M_X64)) && (defined(__GNUC__) || defined(__clang__))
#define DINEMO_DOT_X86 1
#include <immintrin.h>
#endif

namespace dinemo {

/// The kernels of Dot.
enum class DotKernel { kEigen, kAvx2, kAvx512 };

[[nodiscard]] constexpr std::string_view ToString(DotKernel k) {
  return k == DotKernel::kAvx512 ? "avx512" : k == DotKernel::kAvx2 ? "avx2" : "eigen";
}

namespace detail {

/// Σ a_i b_i with Eigen (SSE2 in a portable build).
[[nodiscard]] inline float DotEigen(const float* a, const float* b, std::ptrdiff_t n) {
  return Eigen::Map<const Eigen::VectorXf>(a, n).dot(Eigen::Map<const Eigen::VectorXf>(b, n));
}

#if defined(DINEMO_DOT_X86)
/// The sum of the 8 lanes of s, halves first.
__attribute__((target("avx2,fma"))) inline float HorizontalSum(__m256 s) {
  __m128 h = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
  h = _mm_add_ps(h, _mm_movehl_ps(h, h));
  h = _mm_add_ss(h, _mm_movehdup_ps(h));
  return _mm_cvtss_f32(h);
}

/// Four 8-lane FMA accumulators (32 floats per step), then 8 at a time, then a scalar tail.
/// Requires AVX2 and FMA.
__attribute__((target("avx2,fma"))) inline float DotAvx2(const float* a, const float* b, std::ptrdiff_t n) {
  __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps(), s2 = _mm256_setzero_ps(), s3 = _mm256_setzero_ps();
  std::ptrdiff_t i = 0;
  for (; i + 32 <= n; i += 32) {
    s0 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i), s0);
    s1 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 8), _mm256_loadu_ps(b + i + 8), s1);
    s2 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 16), _mm256_loadu_ps(b + i + 16), s2);
    s3 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 24), _mm256_loadu_ps(b + i + 24), s3);
  }
  for (; i + 8 <= n; i += 8) s0 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i), s0);
  float r = HorizontalSum(_mm256_add_ps(_mm256_add_ps(s0, s1), _mm256_add_ps(s2, s3)));
  for (; i < n; ++i) r += a[i] * b[i];
  return r;
}

/// Two 16-lane FMA accumulators (32 floats per step), then a masked step for the rest.
/// Requires AVX-512F.
__attribute__((target("avx512f,fma"))) inline float DotAvx512(const float* a, const float* b, std::ptrdiff_t n) {
  __m512 s0 = _mm512_setzero_ps(), s1 = _mm512_setzero_ps();
  std::ptrdiff_t i = 0;
  for (; i + 32 <= n; i += 32) {
    s0 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i), _mm512_loadu_ps(b + i), s0);
    s1 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i + 16), _mm512_loadu_ps(b + i + 16), s1);
  }
  for (; i + 16 <= n; i += 16) s0 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i), _mm512_loadu_ps(b + i), s0);
  if (i < n) {
    const __mmask16 m = static_cast<__mmask16>((1u << (n - i)) - 1u);
    s1 = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m, a + i), _mm512_maskz_loadu_ps(m, b + i), s1);
  }
  // The halves by masked extracts with a zero source: GCC 12's unmasked ones (and so
  // _mm512_reduce_add_ps) pass an undefined source that trips -Wuninitialized.
  const __m512d s = _mm512_castps_pd(_mm512_add_ps(s0, s1));
  const __m256d zero = _mm256_setzero_pd();
  const __m256 lo = _mm256_castpd_ps(_mm512_mask_extractf64x4_pd(zero, 0xFF, s, 0));
  const __m256 hi = _mm256_castpd_ps(_mm512_mask_extractf64x4_pd(zero, 0xFF, s, 1));
  return HorizontalSum(_mm256_add_ps(lo, hi));
}
#endif

}  // namespace detail

/// True where this CPU can run kernel `k` (kEigen everywhere).
[[nodiscard]] inline bool DotKernelAvailable(DotKernel k) {
#if defined(DINEMO_DOT_X86)
  // The compiler's CPU model checks CPUID and that the OS saves the wider registers (XCR0).
  if (k == DotKernel::kAvx512) return __builtin_cpu_supports("avx512f") != 0;
  if (k == DotKernel::kAvx2) return __builtin_cpu_supports("avx2") != 0 && __builtin_cpu_supports("fma") != 0;
  return true;
#else
  return k == DotKernel::kEigen;
#endif
}

/// The environment variable that names Dot's kernel (`eigen`, `avx2`, `avx512`); unset or empty:
/// the widest available. In a portable build `eigen` sums as SSE2 does on every x86-64 CPU.
inline constexpr const char* kDotKernelVariable = "DINEMO_DOT_KERNEL";

/// The kernel named by `name` (kDotKernelVariable's value; null or empty: the widest available).
/// Throws dinemo::Error for another name or a kernel this CPU cannot run.
[[nodiscard]] inline DotKernel ChooseDotKernel(const char* name) {
  if (name == nullptr || *name == '\0')
    return DotKernelAvailable(DotKernel::kAvx512) ? DotKernel::kAvx512
           : DotKernelAvailable(DotKernel::kAvx2) ? DotKernel::kAvx2
                                                  : DotKernel::kEigen;
  const std::string_view v(name);
  for (const DotKernel k : {DotKernel::kEigen, DotKernel::kAvx2, DotKernel::kAvx512}) {
    if (v != ToString(k)) continue;
    DINEMO_CHECK(DotKernelAvailable(k), kDotKernelVariable, "=", v, ": this CPU cannot run that kernel");
    return k;
  }
  throw Error(std::string(kDotKernelVariable) + "=" + std::string(v) + ": not a kernel (eigen, avx2 or avx512)");
}

namespace detail {
/// The process's kernel: ChooseDotKernel of kDotKernelVariable at the first use, or what
/// SetDotKernel stored since.
[[nodiscard]] inline std::atomic<int>& DotKernelSlot() {
  static std::atomic<int> slot{static_cast<int>(ChooseDotKernel(std::getenv(kDotKernelVariable)))};
  return slot;
}
}  // namespace detail

/// The kernel Dot uses (process-wide).
[[nodiscard]] inline DotKernel ActiveDotKernel() {
  return static_cast<DotKernel>(detail::DotKernelSlot().load(std::memory_order_relaxed));
}

/// Makes `k` the kernel of the Dot calls that follow, process-wide (benchmarks and tests compare
/// the kernels in one process). dinemo::Error for a kernel this CPU cannot run.
inline void SetDotKernel(DotKernel k) {
  DINEMO_CHECK(DotKernelAvailable(k), "SetDotKernel: this CPU cannot run the ", ToString(k), " kernel");
  detail::DotKernelSlot().store(static_cast<int>(k), std::memory_order_relaxed);
}

/// Σ_{i<n} a_i b_i with kernel `k`, which must be available (DotKernelAvailable).
[[nodiscard]] inline float DotWith(DotKernel k, const float* a, const float* b, std::ptrdiff_t n) {
#if defined(DINEMO_DOT_X86)
  if (k == DotKernel::kAvx512) return detail::DotAvx512(a, b, n);
  if (k == DotKernel::kAvx2) return detail::DotAvx2(a, b, n);
#endif
  (void)k;
  return detail::DotEigen(a, b, n);
}

/// Σ_{i<n} a_i b_i of two float rows with the active kernel (file comment). No allocation.
[[nodiscard]] inline float Dot(const float* a, const float* b, std::ptrdiff_t n) {
  return DotWith(ActiveDotKernel(), a, b, n);
}

}  // namespace dinemo
