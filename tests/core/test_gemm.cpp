// GemmABt (OpenBLAS where configured, Eigen otherwise) against a double-precision loop, with row
// strides wider than the rows and empty shapes; the OpenBLAS linked must be the serial one.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "dinemo/core.hpp"

using dinemo::GemmABt;

TEST_CASE("GemmABt equals a double loop, with strides and empty shapes", "[core][gemm]") {
  INFO("GEMM backend: " << (dinemo::kGemmUsesOpenBlas ? "OpenBLAS" : "Eigen"));
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> U(-1.0f, 1.0f);
  struct Shape {
    Eigen::Index m, n, k, pad_a, pad_b, pad_c;
  };
  const Shape shapes[] = {{1, 1, 1, 0, 0, 0},    {7, 5, 3, 0, 0, 0},     {1024, 97, 128, 0, 0, 0},
                          {333, 8, 128, 0, 0, 0}, {64, 33, 17, 128, 5, 3}, {5, 1, 9, 9, 0, 2},
                          {3, 4, 0, 0, 0, 1},     {0, 4, 3, 0, 0, 0},     {4, 0, 3, 0, 0, 0}};
  constexpr float kSentinel = 12345.0f;
  for (const Shape& s : shapes) {
    INFO("m " << s.m << " n " << s.n << " k " << s.k);
    const Eigen::Index lda = s.k + s.pad_a, ldb = s.k + s.pad_b, ldc = s.n + s.pad_c;
    std::vector<float> A(static_cast<std::size_t>(std::max<Eigen::Index>(s.m * lda, 1)));
    std::vector<float> B(static_cast<std::size_t>(std::max<Eigen::Index>(s.n * ldb, 1)));
    for (float& a : A) a = U(rng);
    for (float& b : B) b = U(rng);
    std::vector<float> C(static_cast<std::size_t>(std::max<Eigen::Index>(s.m * ldc, 1)), kSentinel);
    GemmABt(s.m, s.n, s.k, A.data(), lda, B.data(), ldb, C.data(), ldc);
    for (Eigen::Index i = 0; i < s.m; ++i) {
      for (Eigen::Index j = 0; j < s.n; ++j) {
        double ref = 0.0;
        for (Eigen::Index l = 0; l < s.k; ++l)
          ref += static_cast<double>(A[static_cast<std::size_t>(i * lda + l)]) * B[static_cast<std::size_t>(j * ldb + l)];
        CHECK(C[static_cast<std::size_t>(i * ldc + j)] == Approx(ref).margin(1e-6 * (1.0 + static_cast<double>(s.k))));
      }
      // The padding between C's rows is not written.
      for (Eigen::Index j = s.n; j < ldc; ++j) CHECK(C[static_cast<std::size_t>(i * ldc + j)] == kSentinel);
    }
    if (s.m == 0 || s.n == 0) CHECK(C[0] == kSentinel);
  }
}

TEST_CASE("GemmABt refuses inconsistent shapes", "[core][gemm]") {
  std::vector<float> a(16, 1.0f), c(16);
  CHECK_THROWS_AS(GemmABt(2, 2, 4, a.data(), 3, a.data(), 4, c.data(), 2), dinemo::Error);
  CHECK_THROWS_AS(GemmABt(2, 2, 4, a.data(), 4, a.data(), 4, c.data(), 1), dinemo::Error);
  CHECK_THROWS_AS(GemmABt(-1, 2, 4, a.data(), 4, a.data(), 4, c.data(), 2), dinemo::Error);
}

TEST_CASE("the OpenBLAS behind GemmABt runs on the calling thread", "[core][gemm]") {
  if (!dinemo::kGemmUsesOpenBlas) {
    WARN("dinemo was configured with DINEMO_USE_OPENBLAS=OFF: GemmABt is Eigen's product");
    return;
  }
  // A pthread or OpenMP OpenBLAS would start its own threads inside dinemo's (and make the
  // one-thread benchmarks two-thread ones).
  CHECK(dinemo::OpenBlasIsSequential());
}
