// Dot's kernels against a double loop, on lengths around their vector widths and unaligned rows;
// the kernel choice by name.
#include <catch2/catch.hpp>

#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "dinemo/core.hpp"

using dinemo::DotKernel;

TEST_CASE("Each Dot kernel equals a double loop within float rounding", "[core][dot]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  const std::ptrdiff_t lengths[] = {0, 1, 3, 7, 8, 9, 15, 16, 17, 31, 32, 33, 47, 48, 63, 64, 65, 128, 288, 1001};
  for (const DotKernel k : {DotKernel::kEigen, DotKernel::kAvx2, DotKernel::kAvx512}) {
    if (!dinemo::DotKernelAvailable(k)) {
      std::cerr << "\n*** SKIPPED: this CPU cannot run the " << dinemo::ToString(k) << " dot kernel ***\n";
      WARN("SKIPPED: this CPU cannot run the " << dinemo::ToString(k) << " dot kernel");
      continue;
    }
    INFO("kernel " << dinemo::ToString(k));
    for (const std::ptrdiff_t n : lengths) {
      for (const std::ptrdiff_t offset : {0, 1, 3}) {  // rows not aligned to the vector width
        INFO("n " << n << " offset " << offset);
        std::vector<float> a(static_cast<std::size_t>(n + offset)), b(static_cast<std::size_t>(n + offset));
        for (float& x : a) x = U(rng);
        for (float& x : b) x = U(rng);
        double ref = 0.0, abs_sum = 0.0;
        for (std::ptrdiff_t i = 0; i < n; ++i) {
          const double p = static_cast<double>(a[static_cast<std::size_t>(offset + i)]) * b[static_cast<std::size_t>(offset + i)];
          ref += p;
          abs_sum += std::abs(p);
        }
        const float got = dinemo::DotWith(k, a.data() + offset, b.data() + offset, n);
        // Each partial sum rounds once per addition: |error| ≤ (n + 4) u Σ|a_i b_i|, u = 2⁻²⁴.
        CHECK(std::abs(static_cast<double>(got) - ref) <= (static_cast<double>(n) + 4.0) * 0x1p-24 * abs_sum);
        // The same inputs give the same result.
        CHECK(dinemo::DotWith(k, a.data() + offset, b.data() + offset, n) == got);
      }
    }
  }
}

TEST_CASE("Dot runs the kernel DINEMO_DOT_KERNEL names, or the widest available", "[core][dot]") {
  CHECK(dinemo::ChooseDotKernel("eigen") == DotKernel::kEigen);
  const DotKernel widest = dinemo::ChooseDotKernel(nullptr);
  CHECK(dinemo::ChooseDotKernel("") == widest);
  CHECK(dinemo::DotKernelAvailable(widest));
  if (dinemo::DotKernelAvailable(DotKernel::kAvx512)) CHECK(widest == DotKernel::kAvx512);
  else if (dinemo::DotKernelAvailable(DotKernel::kAvx2)) CHECK(widest == DotKernel::kAvx2);
  else CHECK(widest == DotKernel::kEigen);
  for (const DotKernel k : {DotKernel::kAvx2, DotKernel::kAvx512}) {
    const std::string name(dinemo::ToString(k));
    if (dinemo::DotKernelAvailable(k)) {
      CHECK(dinemo::ChooseDotKernel(name.c_str()) == k);
    } else {
      CHECK_THROWS_WITH(dinemo::ChooseDotKernel(name.c_str()),
                        Catch::Contains("DINEMO_DOT_KERNEL=" + name) && Catch::Contains("cannot run"));
    }
  }
  CHECK_THROWS_WITH(dinemo::ChooseDotKernel("sse9"),
                    Catch::Contains("DINEMO_DOT_KERNEL=sse9") && Catch::Contains("eigen, avx2 or avx512"));
  // Dot is DotWith of the process's kernel, which SetDotKernel changes.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  std::vector<float> a(133), b(133);
  for (float& x : a) x = U(rng);
  for (float& x : b) x = U(rng);
  const DotKernel before = dinemo::ActiveDotKernel();
  for (const DotKernel k : {DotKernel::kEigen, DotKernel::kAvx2, DotKernel::kAvx512}) {
    if (!dinemo::DotKernelAvailable(k)) {
      CHECK_THROWS_WITH(dinemo::SetDotKernel(k), Catch::Contains("cannot run"));
      continue;
    }
    dinemo::SetDotKernel(k);
    CHECK(dinemo::ActiveDotKernel() == k);
    CHECK(dinemo::Dot(a.data(), b.data(), 133) == dinemo::DotWith(k, a.data(), b.data(), 133));
  }
  dinemo::SetDotKernel(before);
  CHECK(dinemo::ActiveDotKernel() == before);
}
