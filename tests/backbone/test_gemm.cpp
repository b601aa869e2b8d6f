// BackboneGemmABt (backbone/gemm.hpp) against its naive twin: a double-precision triple loop.
#include <catch2/catch.hpp>

#include <cmath>
#include <iostream>
#include <random>
#include <thread>
#include <vector>

#include "dinemo/backbone/gemm.hpp"
#include "dinemo/core/error.hpp"

namespace {

using dinemo::backbone::BackboneGemmABt;

struct Problem {
  int m, n, k, lda, ldb, ldc;
  std::vector<float> A, B;
};

Problem MakeProblem(int m, int n, int k, int pad, std::uint32_t seed) {
  Problem p{m, n, k, k + pad, k + 2 * pad, n + pad, {}, {}};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  p.A.resize(static_cast<std::size_t>(m) * p.lda);
  p.B.resize(static_cast<std::size_t>(n) * p.ldb);
  for (auto& x : p.A) x = u(rng);
  for (auto& x : p.B) x = u(rng);
  return p;
}

/// C (ldc) from the naive twin, and the largest |C − reference| relative to √k (the float
/// rounding of a k-term dot product of values in [−1, 1] grows as √k·ε).
double RelError(const Problem& p, const std::vector<float>& C) {
  double worst = 0.0;
  for (int i = 0; i < p.m; ++i)
    for (int j = 0; j < p.n; ++j) {
      double ref = 0.0;
      for (int q = 0; q < p.k; ++q)
        ref += static_cast<double>(p.A[static_cast<std::size_t>(i) * p.lda + q]) * p.B[static_cast<std::size_t>(j) * p.ldb + q];
      worst = std::max(worst, std::abs(ref - C[static_cast<std::size_t>(i) * p.ldc + j]));
    }
  return worst / std::sqrt(std::max(p.k, 1));
}

bool PaddingUntouched(const Problem& p, const std::vector<float>& C, float fill) {
  for (int i = 0; i < p.m; ++i)
    for (int j = p.n; j < p.ldc; ++j)
      if (C[static_cast<std::size_t>(i) * p.ldc + j] != fill) return false;
  return true;
}

}  // namespace

TEST_CASE("BackboneGemmABt equals the double-precision loop on edge and ViT shapes", "[backbone][gemm]") {
  if (dinemo::backbone::BackboneGemmKernel() != dinemo::backbone::GemmKernel::kAvx512)
    std::cerr << "\n*** note: this CPU has no AVX-512F; the generic kernel is what is tested here ***\n";
  // Edge tiles in every direction (rows mod 12, columns mod 32, k mod the 256 block), several
  // row and depth blocks, and the ViT-S products (tokens 257 and 865).
  const int shapes[][3] = {{1, 1, 1},       {11, 31, 7},      {12, 32, 256},   {13, 33, 257},  {25, 65, 513},
                           {385, 40, 300},  {800, 17, 9},     {257, 1152, 384}, {257, 384, 1536},
                           {865, 865, 64},  {865, 64, 865},   {3, 100, 1000}};
  std::uint32_t seed = 1;
  for (const auto& s : shapes)
    for (const int threads : {1, 2, 3}) {
      const Problem p = MakeProblem(s[0], s[1], s[2], 3, seed++);
      std::vector<float> C(static_cast<std::size_t>(p.m) * p.ldc, 7.0f);
      BackboneGemmABt(p.m, p.n, p.k, p.A.data(), p.lda, p.B.data(), p.ldb, C.data(), p.ldc, threads);
      INFO("m=" << p.m << " n=" << p.n << " k=" << p.k << " threads=" << threads);
      CHECK(RelError(p, C) < 4e-6);
      CHECK(PaddingUntouched(p, C, 7.0f));
    }
}

TEST_CASE("BackboneGemmABt: an empty sum writes zeros, an empty product nothing", "[backbone][gemm]") {
  std::vector<float> C(6, 7.0f);
  const float a = 1.0f;
  BackboneGemmABt(2, 3, 0, &a, 0, &a, 0, C.data(), 3);
  for (const float c : C) CHECK(c == 0.0f);
  std::vector<float> D(4, 7.0f);
  BackboneGemmABt(0, 4, 5, nullptr, 5, nullptr, 5, D.data(), 4);
  BackboneGemmABt(4, 0, 5, nullptr, 5, nullptr, 5, D.data(), 0);
  for (const float d : D) CHECK(d == 7.0f);
}

TEST_CASE("BackboneGemmABt refuses bad shapes", "[backbone][gemm]") {
  std::vector<float> x(16, 0.0f);
  CHECK_THROWS_WITH(BackboneGemmABt(2, 2, 4, x.data(), 3, x.data(), 4, x.data(), 2), Catch::Contains("lda=3"));
  CHECK_THROWS_WITH(BackboneGemmABt(2, 2, 2, x.data(), 2, x.data(), 2, x.data(), 1), Catch::Contains("ldc=1"));
  CHECK_THROWS_WITH(BackboneGemmABt(2, 2, 2, x.data(), 2, x.data(), 2, x.data(), 2, -1), Catch::Contains("threads"));
}

TEST_CASE("BackboneGemmABt from several threads at once gives each caller its own exact product",
          "[backbone][gemm]") {
  constexpr int kCallers = 4;
  std::vector<Problem> problems;
  std::vector<std::vector<float>> results(kCallers);
  for (int t = 0; t < kCallers; ++t) problems.push_back(MakeProblem(97 + 13 * t, 150 + 7 * t, 300 + 50 * t, t, 100 + t));
  std::vector<std::thread> callers;
  for (int t = 0; t < kCallers; ++t)
    callers.emplace_back([&, t] {
      const Problem& p = problems[static_cast<std::size_t>(t)];
      auto& C = results[static_cast<std::size_t>(t)];
      C.assign(static_cast<std::size_t>(p.m) * p.ldc, 7.0f);
      for (int rep = 0; rep < 5; ++rep)
        BackboneGemmABt(p.m, p.n, p.k, p.A.data(), p.lda, p.B.data(), p.ldb, C.data(), p.ldc, 1);
    });
  for (auto& c : callers) c.join();
  for (int t = 0; t < kCallers; ++t) {
    INFO("caller " << t);
    CHECK(RelError(problems[static_cast<std::size_t>(t)], results[static_cast<std::size_t>(t)]) < 4e-6);
  }
}
