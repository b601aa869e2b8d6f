// OnnxExtractor on a seeded tiny DINOv2 (2 blocks, dim 64, 2 heads) exported by
// scripts/export_dinov2_onnx.py: OpenCV vs PyTorch, vs onnxruntime, rewrite vs standard export,
// preprocessing fast path vs its naive twin, and the errors the issue lists.

#include <random>
#include <string>
#include <vector>

#include "dinemo/onnx/onnx_extractor.hpp"
#include "onnx_test_support.hpp"
#include "preprocess_naive.hpp"

using dinemo::FeatureMap;
using dinemo::ImageViewU8;
using namespace dinemo::onnx;
using namespace dinemo::test;

namespace {

struct Case {
  std::string stem;
  int height, width;
};
const Case kCases[] = {{"tiny_56x56", 56, 56}, {"tiny_70x84", 70, 84}};

OnnxExtractorOptions TinyOptions(const Case& c, bool normalize = false) {
  OnnxExtractorOptions o;
  o.net.model_path = (ModelsDir() / (c.stem + ".onnx")).string();
  o.net.threads = 1;
  o.preprocess.input_height = c.height;
  o.preprocess.input_width = c.width;
  o.preprocess.resize = ResizePolicy::kNone;
  o.preprocess.stride = 14;
  o.normalize = normalize;
  o.expected_dim = 64;
  return o;
}

// (1, D, h, w) channel-first values → the channel-last layout of FeatureMap, by index arithmetic.
std::vector<float> ToChannelLast(const NpyArray<float>& t) {
  const int d = t.shape[1], h = t.shape[2], w = t.shape[3];
  std::vector<float> out(t.data.size());
  for (int k = 0; k < d; ++k)
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) out[(static_cast<std::size_t>(r) * w + c) * d + k] = t.data[(static_cast<std::size_t>(k) * h + r) * w + c];
  return out;
}

std::vector<float> Values(const FeatureMap<float>& fm) { return {fm.values().begin(), fm.values().end()}; }

}  // namespace

TEST_CASE("OpenCV DNN runs the DINOv2 rewrite like PyTorch (max abs err <= 1e-4)", "[onnx]") {
  for (const auto& c : kCases) {
    if (!HaveModel(c.stem + ".onnx")) return;
    SECTION(c.stem) {
      const auto image = ReadNpy<std::uint8_t>(ModelsDir() / (c.stem + "_image.npy"));
      const auto input = ReadNpy<float>(ModelsDir() / (c.stem + "_input.npy"));
      const auto torch = ReadNpy<float>(ModelsDir() / (c.stem + "_torch.npy"));
      REQUIRE(image.shape == std::vector<int>{c.height, c.width, 3});
      REQUIRE(torch.shape == std::vector<int>{1, 64, c.height / 14, c.width / 14});
      OnnxExtractor ex(TinyOptions(c));
      CHECK(ex.Dim() == 64);
      CHECK(ex.Stride() == 14);
      const ImageViewU8 view{image.data, c.height, c.width};
      // Our preprocessing gives python's normalised blob.
      CHECK(MaxAbsDiff(ex.Preprocess(view), input.data) <= 1e-5);
      const FeatureMap<float> fm = ex.Extract(view);
      REQUIRE(fm.height() == c.height / 14);
      REQUIRE(fm.width() == c.width / 14);
      REQUIRE(fm.dim() == 64);
      CHECK(fm.stride() == 14);
      const double err = MaxAbsDiff(Values(fm), ToChannelLast(torch));
      INFO("max |OpenCV - torch| = " << err);
      CHECK(err <= 1e-4);
      CHECK(err > 0.0);  // two different runtimes: bitwise equality would mean we compared a copy

      // Normalised output: unit pixels, same directions.
      OnnxExtractor exn(TinyOptions(c, /*normalize=*/true));
      const FeatureMap<float> fn = exn.Extract(view);
      for (int r = 0; r < fn.height(); ++r)
        for (int q = 0; q < fn.width(); ++q) {
          CHECK(fn.At(r, q).norm() == Approx(1.0f).epsilon(1e-5));
          CHECK((fn.At(r, q) - fm.At(r, q).normalized()).cwiseAbs().maxCoeff() <= 1e-5f);
        }
    }
  }
}

TEST_CASE("OpenCV DNN agrees with onnxruntime, and the standard export is the same function", "[onnx][ort]") {
  for (const auto& c : kCases) {
    if (!HaveModel(c.stem + "_standard.onnx")) return;
    SECTION(c.stem) {
      const auto dir = ScratchDir("ort_" + c.stem);
      const auto image = ReadNpy<std::uint8_t>(ModelsDir() / (c.stem + "_image.npy"));
      const auto torch = ReadNpy<float>(ModelsDir() / (c.stem + "_torch.npy"));
      OnnxExtractor ex(TinyOptions(c));
      const ImageViewU8 view{image.data, c.height, c.width};
      const std::vector<float> blob = ex.Preprocess(view);
      const Tensor cv = ex.Forward(blob, c.height, c.width);
      WriteNpyF32(dir / "input.npy", {1, 3, c.height, c.width}, blob);
      if (!RunOrt(ModelsDir() / (c.stem + ".onnx"), dir / "input.npy", dir / "ort_rewrite.npy")) return;
      REQUIRE(RunOrt(ModelsDir() / (c.stem + "_standard.onnx"), dir / "input.npy", dir / "ort_standard.npy"));
      const auto ort = ReadNpy<float>(dir / "ort_rewrite.npy");
      const auto std_ort = ReadNpy<float>(dir / "ort_standard.npy");
      REQUIRE(ort.shape == cv.shape);
      REQUIRE(std_ort.shape == cv.shape);
      const double e_cv = MaxAbsDiff(cv.data, ort.data);
      const double e_std = MaxAbsDiff(std_ort.data, ort.data);
      const double e_std_torch = MaxAbsDiff(std_ort.data, torch.data);
      INFO("OpenCV vs ORT " << e_cv << ", ORT standard vs ORT rewrite " << e_std
                            << ", ORT standard vs torch " << e_std_torch);
      CHECK(e_cv <= 1e-4);
      CHECK(e_std <= 1e-4);
      CHECK(e_std_torch <= 1e-4);
    }
  }
}

TEST_CASE("layer fusion on and off, default and named output, give the same features", "[onnx]") {
  const Case& c = kCases[1];
  if (!HaveModel(c.stem + ".onnx")) return;
  const auto image = ReadNpy<std::uint8_t>(ModelsDir() / (c.stem + "_image.npy"));
  const ImageViewU8 view{image.data, c.height, c.width};
  auto o = TinyOptions(c);
  OnnxExtractor fused(o);
  o.net.enable_fusion = false;
  o.net.output_name = "features";  // selecting the graph output by name gives the same tensor
  OnnxExtractor plain(o);
  CHECK(MaxAbsDiff(Values(fused.Extract(view)), Values(plain.Extract(view))) <= 1e-5);
}

TEST_CASE("preprocessing: OpenCV fast path matches the naive twin", "[onnx]") {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> u(0, 255);
  const auto o = TinyOptions(kCases[0]);
  struct Size {
    int h, w;
  };
  for (const Size s : {Size{56, 56}, Size{31, 45}, Size{120, 97}, Size{112, 112}, Size{57, 200}}) {
    std::vector<std::uint8_t> px(static_cast<std::size_t>(s.h) * s.w * 3);
    for (auto& v : px) v = static_cast<std::uint8_t>(u(rng));
    const ImageViewU8 view{px, s.h, s.w};
    for (const auto order : {ChannelOrder::kRGB, ChannelOrder::kBGR}) {
      for (const auto policy : {ResizePolicy::kStretch, ResizePolicy::kFitStride}) {
        PreprocessOptions p = o.preprocess;
        p.channels = order;
        p.resize = policy;
        p.mean = {0.1f, 0.5f, 0.9f};
        p.std = {0.5f, 0.25f, 2.0f};
        const auto naive = PreprocessNaive(view, p);
        const auto [ih, iw] = p.InputSize(s.h, s.w);
        REQUIRE(naive.size() == static_cast<std::size_t>(3) * ih * iw);
        INFO(s.h << "x" << s.w << " order " << static_cast<int>(order) << " policy "
                 << static_cast<int>(policy));
        // OpenCV resizes with float coefficients: ~1e-5 on [0, 1] pixels, times 1/std (4 here).
        CHECK(MaxAbsDiff(Preprocess(view, p), naive) <= 4e-5);
      }
    }
  }
  // Channel order: BGR is RGB with planes 0 and 2 swapped.
  std::vector<std::uint8_t> px(14 * 14 * 3);
  for (auto& v : px) v = static_cast<std::uint8_t>(u(rng));
  PreprocessOptions p;
  p.resize = ResizePolicy::kNone;
  p.input_height = p.input_width = 14;
  const auto rgb = PreprocessNaive({px, 14, 14}, p);
  p.channels = ChannelOrder::kBGR;
  const auto bgr = PreprocessNaive({px, 14, 14}, p);
  for (int i = 0; i < 196; ++i) {
    CHECK(bgr[i] == rgb[2 * 196 + i]);
    CHECK(bgr[196 + i] == rgb[196 + i]);
  }
  // Red channel of pixel 0 by hand.
  CHECK(rgb[0] == Approx((px[0] / 255.0f - 0.485f) / 0.229f).epsilon(1e-6));
}

TEST_CASE("OnnxExtractor errors name the model and what was expected", "[onnx][errors]") {
  if (!HaveModel("tiny_56x56.onnx")) return;
  auto o = TinyOptions(kCases[0]);
  auto throws_with = [](OnnxExtractorOptions opt, const std::string& a, const std::string& b) {
    try {
      OnnxExtractor ex(std::move(opt));
      FAIL("no error for " << a);
    } catch (const dinemo::Error& e) {
      const std::string msg = e.what();
      INFO(msg);
      CHECK(msg.find(a) != std::string::npos);
      CHECK(msg.find(b) != std::string::npos);
    }
  };
  SECTION("missing file") {
    o.net.model_path = (ModelsDir() / "nope.onnx").string();
    throws_with(o, "nope.onnx", "does not exist");
  }
  SECTION("not an ONNX file") {
    o.net.model_path = (ModelsDir() / "not_onnx.onnx").string();
    throws_with(o, "not_onnx.onnx", "not an ONNX file");
  }
  SECTION("a graph OpenCV 4.6 cannot import (the standard opset-17 export)") {
    o.net.model_path = (ModelsDir() / "tiny_56x56_standard.onnx").string();
    throws_with(o, "tiny_56x56_standard.onnx", "OpenCV");
  }
  SECTION("output of unexpected rank") {
    o.net.model_path = (ModelsDir() / "rank3_56x56.onnx").string();
    o.expected_dim = 0;
    throws_with(o, "rank3_56x56.onnx", "expected rank 4");
  }
  SECTION("output of unexpected size (wrong stride)") {
    o.preprocess.stride = 7;
    throws_with(o, "tiny_56x56.onnx", "expected (1, D, 8, 8)");
  }
  SECTION("unexpected feature dimension") {
    o.expected_dim = 384;
    throws_with(o, "tiny_56x56.onnx", "expected_dim is 384");
  }
  SECTION("a model exported for another resolution") {
    o.preprocess.input_height = 70;
    o.preprocess.input_width = 84;
    throws_with(o, "tiny_56x56.onnx", "OpenCV");
  }
  SECTION("unknown output name") {
    o.net.output_name = "logits";
    throws_with(o, "tiny_56x56.onnx", "no output named 'logits'");
  }
  SECTION("bad options") {
    o.net.model_path.clear();
    throws_with(o, "model_path", "empty");
  }
  SECTION("images of the wrong type or size") {
    OnnxExtractor ex(o);
    std::vector<std::uint8_t> px(56 * 56 * 3, 0);
    auto msg_of = [&](const ImageViewU8& v) {
      try {
        (void)ex.Extract(v);
      } catch (const dinemo::Error& e) {
        return std::string(e.what());
      }
      return std::string();
    };
    // A single-channel (grey) buffer passed as RGB.
    const std::string grey = msg_of({std::span<const std::uint8_t>(px).first(56 * 56), 56, 56});
    CHECK(grey.find("H×W×3 8-bit RGB") != std::string::npos);
    CHECK(grey.find("tiny_56x56.onnx") != std::string::npos);
    CHECK(msg_of({px, 0, 56}).find("non-empty") != std::string::npos);
    std::vector<std::uint8_t> big(60 * 56 * 3, 0);
    CHECK(msg_of({big, 60, 56}).find("kNone needs a 56x56 image") != std::string::npos);
  }
}
