// Classical extractor: optimised vs naive twin, analytic values on synthetic images, the concept.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "dinemo/features.hpp"
#include "test_support.hpp"
#include "classical_naive.hpp"

namespace {

using dinemo::ClassicalExtractor;
using dinemo::FeatureMap;

static_assert(dinemo::FeatureExtractor<ClassicalExtractor>);
static_assert(ClassicalExtractor::Dim() == 128 && ClassicalExtractor::Stride() == 8);

struct Image {
  int h, w;
  std::vector<std::uint8_t> px;
  dinemo::ImageViewU8 View() const { return {px, h, w}; }
};

// Smooth colour gradients + discs + noise: every bin type gets mass, edges in all directions.
Image TestImage(int h, int w, unsigned seed) {
  Image im{h, w, std::vector<std::uint8_t>(static_cast<std::size_t>(h) * w * 3)};
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-12, 12);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const double d1 = std::hypot(r - 0.4 * h, c - 0.3 * w), d2 = std::hypot(r - 0.7 * h, c - 0.75 * w);
      int rgb[3] = {static_cast<int>(255.0 * c / w), static_cast<int>(255.0 * r / h), 90};
      if (d1 < 0.25 * h) rgb[0] = 250, rgb[1] = 30, rgb[2] = 20;
      if (d2 < 0.2 * h) rgb[0] = 20, rgb[1] = 60, rgb[2] = 230;
      for (int k = 0; k < 3; ++k)
        im.px[(static_cast<std::size_t>(r) * w + c) * 3 + k] =
            static_cast<std::uint8_t>(std::clamp(rgb[k] + noise(rng), 0, 255));
    }
  }
  return im;
}

// Pixel (r, c) of a map (FeatureMap::At on a const map does not compile with Eigen's const Maps yet).
Eigen::Map<const Eigen::VectorXf> Px(const FeatureMap<float>& fm, int r, int c) {
  return {fm.data() + (static_cast<std::size_t>(r) * fm.width() + c) * fm.dim(), fm.dim()};
}

double MaxAbsDiff(const FeatureMap<float>& a, const FeatureMap<float>& b) {
  REQUIRE(a.values().size() == b.values().size());
  double m = 0;
  for (std::size_t i = 0; i < a.values().size(); ++i)
    m = std::max(m, std::abs(double(a.values()[i]) - double(b.values()[i])));
  return m;
}

}  // namespace

TEST_CASE("classical extractor: optimised matches the naive twin", "[features][classical]") {
  ClassicalExtractor ex;
  for (auto [h, w] : {std::pair{61, 83}, std::pair{32, 96}, std::pair{8, 8}, std::pair{80, 17}}) {
    const Image im = TestImage(h, w, static_cast<unsigned>(h * 1000 + w));
    const auto fast = ex.Extract(im.View());
    const auto naive = dinemo::ExtractClassicalFeaturesNaive(im.View());
    CHECK(fast.height() == h / 8);
    CHECK(fast.width() == w / 8);
    CHECK(fast.dim() == 128);
    CHECK(fast.stride() == 8);
    CHECK(MaxAbsDiff(fast, naive) < 2e-5);
    for (int r = 0; r < fast.height(); ++r)
      for (int c = 0; c < fast.width(); ++c) CHECK(Px(fast, r, c).norm() == Approx(1.0).margin(1e-5));
    // Reuse of the internal buffers gives the same answer.
    CHECK(MaxAbsDiff(ex.Extract(im.View()), fast) == 0.0);
  }
}

TEST_CASE("classical extractor: float images equal uint8 images / 255", "[features][classical]") {
  const Image im = TestImage(40, 56, 7);
  std::vector<float> f(im.px.size());
  for (std::size_t i = 0; i < f.size(); ++i) f[i] = im.px[i] / 255.0f;
  ClassicalExtractor ex;
  const auto a = ex.Extract(im.View());
  const auto b = ex.Extract(dinemo::ImageViewF{f, 40, 56});
  CHECK(MaxAbsDiff(a, b) < 1e-6);
  CHECK(MaxAbsDiff(b, dinemo::ExtractClassicalFeaturesNaive(dinemo::ImageViewF{f, 40, 56})) < 2e-5);
}

TEST_CASE("classical extractor: analytic values", "[features][classical]") {
  ClassicalExtractor ex;
  SECTION("flat grey: only the colour blocks, each corner weight 1/8") {
    Image im{24, 24, std::vector<std::uint8_t>(24 * 24 * 3, 51)};  // 0.2 grey
    const auto fm = ex.Extract(im.View());
    // Corner (i, j, k) weight = prod of (0.2 or 0.8); four L2-normalised colour blocks, so
    // entry = w / |w| / 2 after the final normalisation.
    double wv[8], n2 = 0;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        for (int k = 0; k < 2; ++k) {
          wv[4 * i + 2 * j + k] = (i ? 0.2 : 0.8) * (j ? 0.2 : 0.8) * (k ? 0.2 : 0.8);
          n2 += wv[4 * i + 2 * j + k] * wv[4 * i + 2 * j + k];
        }
    for (int s = 0; s < 4; ++s) {
      for (int b = 0; b < 16; ++b) CHECK(Px(fm, 1, 1)(32 * s + b) == 0.0f);
      for (int b = 0; b < 8; ++b)
        CHECK(Px(fm, 1, 1)(32 * s + 16 + b) == Approx(wv[b] / std::sqrt(n2) / 2).epsilon(1e-5));
      for (int b = 0; b < 8; ++b) CHECK(Px(fm, 1, 1)(32 * s + 24 + b) == 0.0f);
    }
  }
  SECTION("signed orientation: a dark-to-bright step votes bin 8, its mirror bin 0") {
    Image im{16, 32, std::vector<std::uint8_t>(16 * 32 * 3)}, mirror = im;
    for (int r = 0; r < 16; ++r)
      for (int c = 0; c < 32; ++c)
        for (int k = 0; k < 3; ++k) {
          im.px[(r * 32 + c) * 3 + k] = c < 12 ? 20 : 220;
          mirror.px[(r * 32 + c) * 3 + k] = c < 20 ? 220 : 20;
        }
    const auto a = ex.Extract(im.View()), b = ex.Extract(mirror.View());
    // Cell (0, 1) holds the step at x = 12; gradient +x (angle 0) -> t = 8 exactly.
    for (int bin = 0; bin < 16; ++bin) {
      CHECK((Px(a, 0, 1)(bin) > 0.0f) == (bin == 8));
      CHECK((Px(b, 0, 2)(bin) > 0.0f) == (bin == 0));
    }
    // Same colour statistics, opposite orientation: the two descriptors differ.
    CHECK((Px(a, 0, 1) - Px(b, 0, 2)).norm() > 0.3f);
  }
  SECTION("pure red: colour corner (1,0,0) and hue bin 0, eight unit blocks -> 1/sqrt(8)") {
    Image im{16, 16, std::vector<std::uint8_t>(16 * 16 * 3, 0)};
    for (int p = 0; p < 256; ++p) im.px[p * 3] = 255;
    const auto fm = ex.Extract(im.View());
    for (int b = 0; b < 8; ++b) {
      CHECK(Px(fm, 0, 0)(16 + b) == Approx(b == 4 ? std::sqrt(0.125) : 0.0).margin(1e-6));
      CHECK(Px(fm, 0, 0)(24 + b) == Approx(b == 0 ? std::sqrt(0.125) : 0.0).margin(1e-6));
    }
  }
}

TEST_CASE("classical extractor: bad input throws dinemo::Error", "[features][classical]") {
  ClassicalExtractor ex;
  std::vector<std::uint8_t> px(7 * 20 * 3);
  CHECK_THROWS_AS(ex.Extract(dinemo::ImageViewU8{px, 7, 20}), dinemo::Error);
  CHECK_THROWS_AS(ex.Extract(dinemo::ImageViewU8{px, 8, 20}), dinemo::Error);  // size mismatch
  dinemo::ClassicalFeatureOptions bad;
  bad.epsilon = 0;
  CHECK_THROWS_AS(ClassicalExtractor(bad), dinemo::Error);
}
