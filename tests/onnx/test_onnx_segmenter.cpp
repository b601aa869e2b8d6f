// Foreground masks: OnnxSegmenter on a seeded conv net (vs PyTorch), PNG-style masks, grids.

#include <cmath>
#include <string>
#include <vector>

#include "dinemo/onnx/onnx_segmenter.hpp"
#include "onnx_test_support.hpp"
#include "preprocess_naive.hpp"

using dinemo::ImageViewU8;
using namespace dinemo::onnx;
using namespace dinemo::test;

namespace {
OnnxSegmenterOptions SegOptions() {
  OnnxSegmenterOptions o;
  o.net.model_path = (ModelsDir() / "seg_64x80.onnx").string();
  o.net.threads = 1;
  o.preprocess.input_height = 64;
  o.preprocess.input_width = 80;
  o.preprocess.resize = ResizePolicy::kNone;
  o.preprocess.mean = {0.5f, 0.5f, 0.5f};
  o.preprocess.std = {0.25f, 0.25f, 0.25f};
  o.preprocess.channels = ChannelOrder::kBGR;  // as make_models.py feeds torch
  return o;
}
}  // namespace

TEST_CASE("OnnxSegmenter: probability like PyTorch, mask = probability > threshold", "[onnx][mask]") {
  if (!HaveModel("seg_64x80.onnx")) return;
  const auto image = ReadNpy<std::uint8_t>(ModelsDir() / "seg_64x80_image.npy");
  const auto torch = ReadNpy<float>(ModelsDir() / "seg_64x80_torch.npy");
  REQUIRE(torch.shape == std::vector<int>{1, 1, 32, 40});
  OnnxSegmenter seg(SegOptions());
  const ImageViewU8 view{image.data, 64, 80};
  const std::vector<float> p = seg.Probability(view);
  // Network output is half resolution; the reference is torch's map resized by the naive twin.
  const std::vector<float> ref = ResizeBilinearNaive(torch.data, 32, 40, 1, 64, 80);
  const double err = MaxAbsDiff(p, ref);
  INFO("max |OpenCV - torch| on the probability = " << err);
  CHECK(err <= 1e-4);
  const ForegroundMask m = seg.Segment(view);
  REQUIRE(m.height == 64);
  REQUIRE(m.width == 80);
  int fg = 0, checked = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    if (std::abs(ref[i] - 0.5f) < 1e-3f) continue;  // too close to call across runtimes
    ++checked;
    CHECK(m.data[i] == (ref[i] > 0.5f ? 1 : 0));
    fg += m.data[i];
  }
  // The seeded net is not trivial: both classes occur.
  CHECK(checked > 4000);
  CHECK(fg > 100);
  CHECK(fg < checked - 100);
}

TEST_CASE("OnnxSegmenter: score kinds and output checks", "[onnx][mask]") {
  if (!HaveModel("seg_64x80.onnx")) return;
  auto o = SegOptions();
  Tensor t{{1, 2, 1, 3}, {0.0f, 2.0f, -1.0f, /*ch1*/ 1.0f, -2.0f, 3.0f}};
  o.kind = ScoreKind::kLogit;
  o.channel = 1;
  {
    OnnxSegmenter s(o);
    const auto p = s.OutputProbability(t);
    CHECK(p[0] == Approx(1.0 / (1.0 + std::exp(-1.0))));
    CHECK(p[2] == Approx(1.0 / (1.0 + std::exp(-3.0))));
  }
  o.kind = ScoreKind::kSoftmax;
  {
    OnnxSegmenter s(o);
    const auto p = s.OutputProbability(t);
    CHECK(p[0] == Approx(std::exp(1.0) / (std::exp(0.0) + std::exp(1.0))));
    CHECK(p[1] == Approx(std::exp(-2.0) / (std::exp(2.0) + std::exp(-2.0))));
  }
  o.channel = 2;
  {
    OnnxSegmenter s(o);
    CHECK_THROWS_WITH(s.OutputProbability(t), Catch::Contains("channel 2") && Catch::Contains("seg_64x80.onnx"));
    Tensor bad{{1, 2, 3, 4, 5}, std::vector<float>(120, 0.0f)};
    CHECK_THROWS_WITH(s.OutputProbability(bad), Catch::Contains("expected (1, K, h, w)"));
  }
  o.threshold = 1.5f;
  CHECK_THROWS_AS(OnnxSegmenter(o), dinemo::Error);
}

TEST_CASE("masks from PNG-style images, on feature grids, behind the Segmenter concept", "[mask]") {
  // 4x6 RGB: a coloured (not white) object in columns 2..4 of rows 1..2.
  std::vector<std::uint8_t> px(4 * 6 * 3, 0);
  for (int r = 1; r <= 2; ++r)
    for (int c = 2; c <= 4; ++c) px[(r * 6 + c) * 3 + 1] = 200;
  px[(0 * 6 + 0) * 3 + 2] = 127;  // below threshold
  const ForegroundMask m = MaskFromImage({px, 4, 6});
  CHECK(m.height == 4);
  CHECK(m.width == 6);
  int n = 0;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 6; ++c) {
      const bool want = r >= 1 && r <= 2 && c >= 2 && c <= 4;
      CHECK(m.At(r, c) == want);
      n += want;
    }
  CHECK(m.ForegroundFraction() == Approx(n / 24.0));
  // On a stride-2 grid (2x3 cells): cell (0,1) covers rows 0..1, cols 2..3 → 2 of 4 fg → fg at
  // 0.5; cell (0,2) covers cols 4..5 → 1 of 4 → bg.
  const ForegroundMask g = m.OnGrid(2);
  REQUIRE(g.height == 2);
  REQUIRE(g.width == 3);
  CHECK(g.data == std::vector<std::uint8_t>{0, 1, 0, 0, 1, 0});
  CHECK(m.OnGrid(2, 0.75).data == std::vector<std::uint8_t>{0, 0, 0, 0, 0, 0});
  const FixedMask fixed(m);
  CHECK(fixed.Segment({px, 4, 6}).data == m.data);
  CHECK_THROWS_WITH(fixed.Segment({px, 6, 4}), Catch::Contains("mask is 4x6"));
  CHECK_THROWS_AS(MaskFromImage({std::span<const std::uint8_t>(px).first(10), 4, 6}), dinemo::Error);
  const std::vector<float> prob{0.2f, 0.5f, 0.51f, 0.9f};
  CHECK(MaskFromProbability(prob, 2, 2).data == std::vector<std::uint8_t>{0, 0, 1, 1});
}
