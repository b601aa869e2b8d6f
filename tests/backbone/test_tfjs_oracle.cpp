// nsfwjs' pretrained MobileNetV2 (scripts/fetch_models) run natively against TensorFlow.js itself
// (pure-JS @tensorflow/tfjs, tests/oracles/tfjs_run.js), and the TfjsCnnExtractor built on it.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <random>

#include "dinemo/backbone.hpp"
#include "onnx/npy_min.hpp"
#include "test_support.hpp"

using Catch::Matchers::Contains;

namespace {

std::string Setting(const char* name, const char* fallback) {
  const char* env = std::getenv(name);
  return env ? env : fallback;
}

/// The fetched model.json, or "" with a loud skip.
std::string ModelPath() {
  const std::string p = Setting("DINEMO_BACKBONE_MODEL", DINEMO_BACKBONE_MODEL_DEFAULT);
  if (std::filesystem::exists(p)) return p;
  std::cerr << "\n*** SKIPPED: " << p
            << " is absent (scripts/fetch_models needs node, npm and the npm registry); the MobileNetV2 tests "
               "did not run ***\n";
  WARN("SKIPPED: " << p << " is absent");
  return "";
}

/// A seeded image with smooth structure and noise (natural-ish statistics, not constant).
std::vector<std::uint8_t> SeededImage(int h, int w, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-40, 40);
  std::vector<std::uint8_t> img(static_cast<std::size_t>(h) * w * 3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      for (int k = 0; k < 3; ++k) {
        const double v = 128 + 80 * std::sin(0.07 * r * (k + 1) + 0.05 * c) * std::cos(0.03 * c * (3 - k));
        img[(static_cast<std::size_t>(r) * w + c) * 3 + k] =
            static_cast<std::uint8_t>(std::clamp(static_cast<int>(v) + noise(rng), 0, 255));
      }
  return img;
}

}  // namespace

TEST_CASE("backbone: MobileNetV2 activations match TensorFlow.js", "[backbone][oracle]") {
  const std::string model_path = ModelPath();
  if (model_path.empty()) return;
  const std::string node = Setting("DINEMO_NODE", DINEMO_NODE_DEFAULT);
  const std::string modules = Setting("DINEMO_TFJS_NODE_PATH", DINEMO_TFJS_NODE_PATH_DEFAULT);
  if (node.empty() || node.ends_with("NOTFOUND") ||
      !std::filesystem::exists(std::filesystem::path(modules) / "@tensorflow" / "tfjs")) {
    std::cerr << "\n*** SKIPPED: node or @tensorflow/tfjs is not installed (DINEMO_TFJS_NODE_PATH='" << modules
              << "'); the TensorFlow.js comparison did not run ***\n";
    WARN("SKIPPED: @tensorflow/tfjs is not installed");
    return;
  }
  const std::vector<std::string> layers{"Conv1_relu", "block_5_add", "block_12_add", "block_15_add",
                                        "block_16_project_BN"};
  const auto model = dinemo::backbone::ReadTfjsLayersModel(model_path);
  dinemo::backbone::CnnGraph graph(model, layers);
  // 224×224 (the model's own size) and a non-square size that is not a multiple of 32.
  for (const auto& [h, w] : {std::pair{224, 224}, std::pair{144, 208}}) {
    CAPTURE(h, w);
    const auto img = SeededImage(h, w, 11);
    std::vector<float> x(img.size());
    for (std::size_t i = 0; i < img.size(); ++i) x[i] = img[i] / 255.0f;
    const auto dir = dinemo::test::ScratchDir("backbone_tfjs_" + std::to_string(h) + "x" + std::to_string(w));
    dinemo::test::WriteNpyF32(dir / "input.npy", {h, w, 3}, x);
    const auto script = dinemo::test::SourceDir() / "tests" / "oracles" / "tfjs_run.js";
    std::string list;
    for (const auto& l : layers) list += (list.empty() ? "" : ",") + l;
    const std::string cmd = "NODE_PATH='" + modules + "' '" + node + "' '" + script.string() + "' --model '" +
                            model_path + "' --input '" + (dir / "input.npy").string() + "' --layers " + list +
                            " --out-dir '" + dir.string() + "'";
    INFO(cmd);
    REQUIRE(std::system(cmd.c_str()) == 0);
    graph.Forward(x.data(), h, w, 2);
    for (std::size_t i = 0; i < layers.size(); ++i) {
      CAPTURE(layers[i]);
      const auto ref = dinemo::test::ReadNpy<float>(dir / (layers[i] + ".npy"));
      const auto y = graph.Output(i);
      REQUIRE(ref.shape == std::vector<int>{y.height, y.width, y.channels});
      double err = 0.0, scale = 0.0;
      for (std::size_t k = 0; k < ref.data.size(); ++k) {
        err = std::max(err, std::abs(static_cast<double>(ref.data[k]) - y.data[k]));
        scale = std::max(scale, std::abs(static_cast<double>(ref.data[k])));
      }
      std::cout << "tfjs vs native " << h << "x" << w << " " << layers[i] << " (" << y.height << "x" << y.width
                << "x" << y.channels << "): max |err| " << err << ", max |value| " << scale << "\n";
      // Both float32; the native forward folds BN into the weights and sums in another order
      // (GEMM blocking), tfjs applies BN separately: rounding of the order of 1e-7 relative per
      // layer, accumulated over up to 50 layers, is far below 1e-5 of the activations' range.
      CHECK(err <= 1e-5 * std::max(1.0, scale));
    }
  }
}

TEST_CASE("backbone: TfjsCnnExtractor grid, stride, identity and normalisation", "[backbone]") {
  const std::string model_path = ModelPath();
  if (model_path.empty()) return;
  dinemo::backbone::TfjsCnnOptions o;
  o.model_path = model_path;
  dinemo::backbone::TfjsCnnExtractor e(o);  // block_12_add at input scale 2
  CHECK(e.Stride() == 8);
  CHECK(e.Dim() == 96);
  // tfjs:mobilenet_v2@<16 hex digits>:layers=block_12_add:scale=2:input=x/255
  const std::string id = e.Identity();
  const std::string head = "tfjs:mobilenet_v2@", tail = ":layers=block_12_add:scale=2:input=x/255";
  REQUIRE(id.size() == head.size() + 16 + tail.size());
  CHECK(id.starts_with(head));
  CHECK(id.ends_with(tail));
  CHECK(id.substr(head.size(), 16).find_first_not_of("0123456789abcdef") == std::string::npos);

  // 133×70: 16 × 8 cells of 8 pixels; the last 5 rows and 6 columns are not covered.
  const int H = 133, W = 70;
  const auto img = SeededImage(H, W, 3);
  const auto f = e.Extract({img, H, W});
  CHECK(f.height() == 16);
  CHECK(f.width() == 8);
  CHECK(f.dim() == 96);
  CHECK(f.stride() == 8);
  for (int r = 0; r < f.height(); ++r)
    for (int c = 0; c < f.width(); ++c) CHECK(std::abs(f.At(r, c).norm() - 1.0f) < 1e-5f);
  // Those pixels are dropped, not resampled: the crop gives the same features.
  std::vector<std::uint8_t> crop;
  for (int r = 0; r < 128; ++r)
    crop.insert(crop.end(), img.begin() + static_cast<std::ptrdiff_t>(r) * W * 3,
                img.begin() + static_cast<std::ptrdiff_t>(r) * W * 3 + 64 * 3);
  const auto fc = e.Extract({crop, 128, 64});
  REQUIRE(fc.values().size() == f.values().size());
  double diff = 0.0;
  for (std::size_t i = 0; i < f.values().size(); ++i)
    diff = std::max(diff, std::abs(static_cast<double>(f.values()[i]) - fc.values()[i]));
  CHECK(diff == 0.0);
  // One layer at its own grid: the output is the network's activation, normalised per pixel.
  const auto a = e.graph().Output(0);
  REQUIRE(a.height == 16);
  REQUIRE(a.width == 8);
  const Eigen::Map<const Eigen::VectorXf> raw(a.data + (5 * 8 + 3) * 96, 96);
  CHECK((fc.At(5, 3) - raw.normalized()).norm() < 1e-5f);

  CHECK_THROWS_WITH(e.Extract({img, 7, 4}), Contains("holds"));
  std::vector<std::uint8_t> tiny(7 * 7 * 3, 0);
  CHECK_THROWS_WITH(e.Extract({tiny, 7, 7}), Contains("smaller than the stride"));
}

TEST_CASE("backbone: several layers concatenate on the finest grid", "[backbone]") {
  const std::string model_path = ModelPath();
  if (model_path.empty()) return;
  dinemo::backbone::TfjsCnnOptions o;
  o.model_path = model_path;
  o.layers = {"block_5_add", "block_12_add", "block_15_add"};
  o.input_scale = 1;
  for (int threads : {1, 2}) {
    o.threads = threads;
    dinemo::backbone::TfjsCnnExtractor e(o);
    CHECK(e.Stride() == 8);
    CHECK(e.Dim() == 32 + 96 + 160);
    const auto img = SeededImage(128, 336, 5);
    const auto f = e.Extract({img, 128, 336});
    CHECK(f.height() == 16);
    CHECK(f.width() == 42);
    // Each part is unit length before the concatenation: 1/√3 after it.
    const auto v = f.At(7, 20);
    CHECK(std::abs(v.head(32).norm() - 1 / std::sqrt(3.0f)) < 1e-5f);
    CHECK(std::abs(v.segment(32, 96).norm() - 1 / std::sqrt(3.0f)) < 1e-5f);
    CHECK(std::abs(v.tail(160).norm() - 1 / std::sqrt(3.0f)) < 1e-5f);
  }
  o.input_scale = 3;  // does not divide 8
  CHECK_THROWS_WITH(dinemo::backbone::TfjsCnnExtractor(o), Contains("does not divide"));
  o.input_scale = 1;
  o.layers = {"block_5_add", "block_5_add"};
  CHECK_THROWS_WITH(dinemo::backbone::TfjsCnnExtractor(o), Contains("twice"));
  o.layers = {"dense_3"};  // the classifier head: its pooling is not a backbone op
  CHECK_THROWS_WITH(dinemo::backbone::TfjsCnnExtractor(o), Contains("class 'AveragePooling2D'"));
}

TEST_CASE("backbone: the network input is the kept part, upsampled and scaled", "[backbone]") {
  const std::string model_path = ModelPath();
  if (model_path.empty()) return;
  dinemo::backbone::TfjsCnnOptions o;
  o.model_path = model_path;  // block_12_add, scale 2: stride 8 in the image
  dinemo::backbone::TfjsCnnExtractor e(o);
  const int H = 19, W = 27;  // kept: 16 × 24
  std::vector<std::uint8_t> img(static_cast<std::size_t>(H) * W * 3);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c)
      for (int k = 0; k < 3; ++k)
        img[(static_cast<std::size_t>(r) * W + c) * 3 + k] = static_cast<std::uint8_t>(5 * r + 3 * c + k);
  int h = 0, w = 0;
  const auto x = e.NetworkInput({img, H, W}, &h, &w);
  REQUIRE(h == 32);
  REQUIRE(w == 48);
  const auto at = [&](int y, int xx, int k) { return x[(static_cast<std::size_t>(y) * w + xx) * 3 + k]; };
  const auto px = [&](double r, double c, int k) { return (5 * r + 3 * c + k) / 255.0; };
  // Destination pixel d reads source (d + 0.5) / 2 − 0.5, clamped: 0 → 0, 1 → 0.25, 2 → 0.75.
  CHECK(at(0, 0, 0) == Approx(px(0, 0, 0)).margin(1e-6));
  CHECK(at(1, 2, 1) == Approx(px(0.25, 0.75, 1)).margin(1e-6));
  CHECK(at(31, 47, 2) == Approx(px(15, 23, 2)).margin(1e-6));  // the last kept pixel, clamped
  o.input_range = dinemo::backbone::InputRange::kMinusOneOne;
  o.input_scale = 1;
  dinemo::backbone::TfjsCnnExtractor e1(o);
  CHECK(e1.Identity().ends_with(":scale=1:input=x/127.5-1"));
  CHECK(e1.Stride() == 16);
  const auto x1 = e1.NetworkInput({img, H, W}, &h, &w);
  REQUIRE(h == 16);
  REQUIRE(w == 16);
  CHECK(x1[(5 * 16 + 7) * 3 + 2] == Approx((5 * 5 + 3 * 7 + 2) / 127.5 - 1).margin(1e-6));
}
