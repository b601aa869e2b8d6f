// NpyFeatures: maps written by numpy, read through dinemo::io's reader or an injected loader.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "dinemo/features.hpp"
#include "test_support.hpp"
#if DINEMO_TEST_WITH_IO
#include "dinemo/io/npy.hpp"
#endif

namespace {
// The value numpy writes at channel k, row r, column c (see the script below).
double Value(int k, int r, int c) { return std::sin(0.37 * (k * 100 + r * 10 + c)) + 0.05 * k; }
}  // namespace

static_assert(dinemo::FeatureExtractor<dinemo::NpyFeatures>);

#if DINEMO_TEST_WITH_IO
TEST_CASE("NpyFeatures reads numpy's (D, H, W) and (H, W, D) files through dinemo::io", "[features][npy]") {
  const auto dir = dinemo::test::ScratchDir("npy_features");
  const std::string script =
      "import numpy as np, sys\n"
      "k, r, c = np.meshgrid(np.arange(5), np.arange(4), np.arange(6), indexing='ij')\n"
      "a = (np.sin(0.37 * (k * 100 + r * 10 + c)) + 0.05 * k).astype(np.float32)\n"
      "np.save(sys.argv[1] + '/img_chw.npy', a)\n"
      "np.save(sys.argv[1] + '/img_hwc.npy', np.ascontiguousarray(a.transpose(1, 2, 0)))\n";
  {
    std::ofstream(dir / "write.py") << script;
  }
  const std::string cmd =
      dinemo::test::Python() + " \"" + (dir / "write.py").string() + "\" \"" + dir.string() + "\"";
  REQUIRE(std::system(cmd.c_str()) == 0);

  // A 4×6 map at stride 14 belongs to a 56×84 image.
  std::vector<std::uint8_t> px(56 * 84 * 3, 0);
  const dinemo::ImageViewU8 image{px, 56, 84};
  for (const bool chw : {true, false}) {
    dinemo::NpyFeaturesOptions o;
    o.channels_first = chw;
    dinemo::NpyFeatures feats(dir, o, &dinemo::io::ReadFeatureMapNpy);
    CHECK(feats.Dim() == 0);
    feats.Select(chw ? "img_chw" : "img_hwc");
    const auto fm = feats.Extract(image);
    CHECK(feats.Dim() == 5);
    CHECK(fm.stride() == 14);
    REQUIRE(fm.height() == 4);
    REQUIRE(fm.width() == 6);
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 6; ++c) {
        double n2 = 0;
        for (int k = 0; k < 5; ++k) n2 += Value(k, r, c) * Value(k, r, c);
        for (int k = 0; k < 5; ++k)
          CHECK(fm.data()[(r * 6 + c) * 5 + k] == Approx(Value(k, r, c) / std::sqrt(n2)).epsilon(1e-5));
      }
    }
    // The selection is consumed: a second Extract without Select is an error.
    CHECK_THROWS_AS(feats.Extract(image), dinemo::Error);
  }
  // Wrong layout flag: (D, H, W) = (5, 4, 6) read as (H, W, D) has D = 6, not the expected 5.
  dinemo::NpyFeaturesOptions o;
  o.dim = 5;
  dinemo::NpyFeatures wrong(dir, o, &dinemo::io::ReadFeatureMapNpy);
  wrong.Select("img_chw");
  CHECK_THROWS_AS(wrong.Extract(image), dinemo::Error);
}
#endif

TEST_CASE("NpyFeatures checks files against the image and the configuration", "[features][npy]") {
  const auto dir = dinemo::test::ScratchDir("npy_features_loader");
  std::ofstream(dir / "a.npy") << "x";  // existence only: the injected loader ignores the bytes
  int calls = 0;
  const auto loader = [&](const std::filesystem::path&, bool) {
    ++calls;
    dinemo::FeatureMap<float> fm(3, 5, 4);
    for (std::size_t i = 0; i < fm.values().size(); ++i) fm.data()[i] = 1.0f + float(i % 3);
    return fm;
  };
  dinemo::NpyFeaturesOptions o;
  o.stride = 8;
  o.normalize = false;
  dinemo::NpyFeatures feats(dir, o, loader);
  std::vector<std::uint8_t> px(24 * 40 * 3);
  feats.Select("a");
  const auto fm = feats.Extract(dinemo::ImageViewU8{px, 24, 40});  // 3×5 at stride 8: fits
  CHECK(fm.data()[1] == 2.0f);                                     // not normalised
  CHECK(fm.stride() == 8);
  feats.Select("a");
  CHECK_THROWS_AS(feats.Extract(dinemo::ImageViewU8{px, 48, 40}), dinemo::Error);  // 6 rows expected
  feats.Select("missing");
  CHECK_THROWS_AS(feats.Extract(dinemo::ImageViewU8{px, 24, 40}), dinemo::Error);
  CHECK(calls == 2);
  o.stride = 0;
  CHECK_THROWS_AS(dinemo::NpyFeatures(dir, o, loader), dinemo::Error);
}
