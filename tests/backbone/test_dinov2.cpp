// The native DINOv2 forward against the PyTorch module of scripts/export_dinov2_onnx.py on seeded
// random checkpoints (tests/oracles/torch_dinov2.py), and the state-dict checks.
#include <catch2/catch.hpp>

#include <cmath>

#include "dinemo/backbone/checkpoint.hpp"
#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/backbone/gemm.hpp"
#include "dinemo/core/error.hpp"
#include "onnx/onnx_test_support.hpp"
#include "torch_oracle.hpp"

namespace fs = std::filesystem;
using dinemo::backbone::Dinov2Extractor;
using dinemo::backbone::Dinov2Options;

namespace {

struct Size {
  int h, w;
};
constexpr Size kSizes[] = {{224, 224}, {252, 672}, {98, 182}};

fs::path MakeOracle(const std::string& name, int registers, int pos_patches, const std::string& extra = "") {
  const fs::path dir = dinemo::test::ScratchDir(name);
  std::string args = dinemo::test::Quoted(dir) + " --embed-dim 64 --depth 2 --heads 2 --seed 7 --registers " +
                     std::to_string(registers) + " --pos-patches " + std::to_string(pos_patches) + extra;
  for (const auto& s : kSizes) args += " --size " + std::to_string(s.h) + "x" + std::to_string(s.w);
  dinemo::test::RunOracle("torch_dinov2.py", args);
  return dir;
}

std::string Stem(const Size& s) { return std::to_string(s.h) + "x" + std::to_string(s.w); }

double MaxAbs(std::span<const float> a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

/// Restores the process-wide GEMM kernel choice on scope exit.
struct KernelChoice {
  dinemo::backbone::GemmKernel saved = dinemo::backbone::BackboneGemmKernel();
  explicit KernelChoice(dinemo::backbone::GemmKernel k) { dinemo::backbone::SetBackboneGemmKernel(k); }
  KernelChoice(const KernelChoice&) = delete;
  KernelChoice& operator=(const KernelChoice&) = delete;
  ~KernelChoice() { dinemo::backbone::SetBackboneGemmKernel(saved); }
};

/// The kernels this machine can run: the generic one (OpenBLAS or Eigen, with Eigen's and
/// double-precision row operations) always, the AVX-512 one where the CPU has it.
std::vector<dinemo::backbone::GemmKernel> Kernels() {
  std::vector<dinemo::backbone::GemmKernel> k{dinemo::backbone::GemmKernel::kGeneric};
  try {
    const KernelChoice probe(dinemo::backbone::GemmKernel::kAvx512);
    k.push_back(dinemo::backbone::GemmKernel::kAvx512);
  } catch (const dinemo::Error&) {
    std::cerr << "note: no AVX-512F on this CPU; the DINOv2 forward is compared on the generic kernel only\n";
  }
  return k;
}

void CompareWithTorch(const fs::path& dir, const std::string& what);

void CompareWithTorchOnEveryKernel(const fs::path& dir, const std::string& what) {
  for (const auto kernel : Kernels()) {
    const KernelChoice choice(kernel);
    CompareWithTorch(dir, what + (kernel == dinemo::backbone::GemmKernel::kAvx512 ? " (AVX-512)" : " (generic)"));
  }
}

void CompareWithTorch(const fs::path& dir, const std::string& what) {
  Dinov2Options o;
  o.checkpoint_path = (dir / "model.pth").string();
  o.heads = 2;
  o.normalize = false;
  Dinov2Extractor last(o);
  CHECK(last.config().embed_dim == 64);
  CHECK(last.config().depth == 2);
  CHECK(last.Dim() == 64);
  o.blocks = {0, -1};
  o.threads = 2;
  Dinov2Extractor both(o);
  CHECK(both.Dim() == 128);
  for (const auto& s : kSizes) {
    INFO(what << " at " << Stem(s));
    const auto pixels = dinemo::test::ReadBytes(dir / ("image_" + Stem(s) + ".u8"));
    const dinemo::ImageViewU8 image{pixels, s.h, s.w};
    const auto b0 = dinemo::test::ReadF32(dir / ("torch_" + Stem(s) + "_block0.f32"));
    const auto b1 = dinemo::test::ReadF32(dir / ("torch_" + Stem(s) + "_block1.f32"));
    const auto f = last.Extract(image);
    CHECK(f.height() == s.h / 14);
    CHECK(f.width() == s.w / 14);
    CHECK(f.stride() == 14);
    const double err = MaxAbs(f.values(), b1);
    std::cerr << what << " " << Stem(s) << ": max |native - torch| = " << err << "\n";
    CHECK(err <= 1e-4);
    // Blocks 0 and 1 concatenated per pixel, on two threads.
    const auto g = both.Extract(image);
    std::vector<float> want;
    for (std::size_t p = 0; p < f.NumPixels(); ++p) {
      want.insert(want.end(), b0.begin() + static_cast<std::ptrdiff_t>(p * 64), b0.begin() + static_cast<std::ptrdiff_t>(p * 64 + 64));
      want.insert(want.end(), b1.begin() + static_cast<std::ptrdiff_t>(p * 64), b1.begin() + static_cast<std::ptrdiff_t>(p * 64 + 64));
    }
    CHECK(MaxAbs(g.values(), want) <= 1e-4);
  }
}

std::string Refusal(const dinemo::backbone::TensorDict& sd, int heads = 2) {
  try {
    Dinov2Options o;
    o.heads = heads;
    Dinov2Extractor e(sd, "sd.pth", o);
  } catch (const dinemo::Error& e) {
    return e.what();
  }
  return "(accepted)";
}

}  // namespace

TEST_CASE("DINOv2 native forward matches PyTorch: plain model", "[backbone][dinov2][oracle]") {
  if (!dinemo::test::HaveTorch("the DINOv2 comparison")) return;
  CompareWithTorchOnEveryKernel(MakeOracle("dinov2_plain", 0, 37), "plain");
}

TEST_CASE("DINOv2 native forward matches PyTorch: 4 registers", "[backbone][dinov2][oracle]") {
  if (!dinemo::test::HaveTorch("the DINOv2 comparison")) return;
  // M = 16: 224² uses the table as it is (the official early return), the other sizes resize it
  // up and down with antialiasing.
  CompareWithTorchOnEveryKernel(MakeOracle("dinov2_registers", 4, 16), "registers");
}

TEST_CASE("DINOv2 native forward matches PyTorch: the SwiGLU FFN of ViT-g", "[backbone][dinov2][oracle]") {
  if (!dinemo::test::HaveTorch("the DINOv2 comparison")) return;
  // The official width for D = 64: (int(4·64·2/3) + 7) // 8 · 8 = 176 (w12: 352 × 64).
  const fs::path dir = MakeOracle("dinov2_swiglu", 0, 37, " --ffn swiglu");
  CompareWithTorchOnEveryKernel(dir, "swiglu");
  Dinov2Options o;
  o.checkpoint_path = (dir / "model.pth").string();
  o.heads = 2;
  const Dinov2Extractor e(o);
  CHECK(e.config().swiglu);
  CHECK(e.config().mlp_hidden == 176);
}

TEST_CASE("DINOv2 state dicts: safetensors equals pth and bad tensors are named", "[backbone][dinov2][oracle]") {
  if (!dinemo::test::HaveTorch("the DINOv2 state-dict test")) return;
  const fs::path dir = dinemo::test::ScratchDir("dinov2_checks");
  dinemo::test::RunOracle("torch_dinov2.py", dinemo::test::Quoted(dir) + " --registers 4 --no-outputs");
  const auto sd = dinemo::backbone::ReadCheckpoint((dir / "model.pth").string());
  Dinov2Options o;
  o.heads = 2;
  o.checkpoint_path = (dir / "model.pth").string();
  Dinov2Extractor pth(o);
  o.checkpoint_path = (dir / "model.safetensors").string();
  Dinov2Extractor st(o);
  CHECK(pth.Identity() == st.Identity());
  CHECK(pth.Identity().rfind("dinov2:model@", 0) == 0);
  CHECK(pth.config().registers == 4);
  std::vector<std::uint8_t> pixels(230 * 240 * 3);
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<std::uint8_t>((i * 7919u) >> 5);
  const auto a = pth.Extract({pixels, 230, 240});
  CHECK(a.values().size() == st.Extract({pixels, 230, 240}).values().size());
  CHECK(std::equal(a.values().begin(), a.values().end(), st.Extract({pixels, 230, 240}).values().begin()));
  // The last 230 mod 14 rows and 240 mod 14 columns are dropped, nothing is resized.
  std::vector<std::uint8_t> crop;
  for (int r = 0; r < 224; ++r)
    crop.insert(crop.end(), pixels.begin() + r * 240 * 3, pixels.begin() + (r * 240 + 238) * 3);
  const auto b = pth.Extract({crop, 224, 238});
  CHECK(a.height() == 16);
  CHECK(a.width() == 17);
  CHECK(std::equal(a.values().begin(), a.values().end(), b.values().begin(), b.values().end()));
  for (std::size_t p = 0; p < a.NumPixels(); ++p) CHECK(std::abs(a.Matrix().row(static_cast<Eigen::Index>(p)).norm() - 1.0f) < 1e-5f);

  // Under a prefix, the same model.
  dinemo::backbone::TensorDict prefixed;
  for (const auto& [k, v] : sd) prefixed["teacher.backbone." + k] = v;
  CHECK(Refusal(prefixed) == "(accepted)");
  auto missing = sd;
  missing.erase("blocks.1.ls2.gamma");
  CHECK_THAT(Refusal(missing), Catch::Contains("sd.pth: tensor 'blocks.1.ls2.gamma' is missing"));
  auto shape = sd;
  shape["blocks.0.mlp.fc2.weight"].shape = {256, 64};
  CHECK_THAT(Refusal(shape), Catch::Contains("tensor 'blocks.0.mlp.fc2.weight' has shape (256, 64), expected (64, 256)"));
  auto extra = sd;
  extra["blocks.0.mlp.w12.weight"] = sd.at("blocks.0.mlp.fc1.weight");
  CHECK_THAT(Refusal(extra), Catch::Contains("tensor 'blocks.0.mlp.w12.weight' is not part of the DINOv2 ViT"));
  auto nan = sd;
  nan["norm.bias"].values[3] = std::nanf("");
  CHECK_THAT(Refusal(nan), Catch::Contains("tensor 'norm.bias' holds a non-finite value"));
  auto none = sd;
  none.erase("cls_token");
  CHECK_THAT(Refusal(none), Catch::Contains("no tensor 'cls_token'"));
  CHECK_THAT(Refusal(sd, 3), Catch::Contains("not divisible into 3 heads"));
  Dinov2Options bad;
  bad.heads = 2;
  bad.blocks = {2};
  CHECK_THROWS_WITH(Dinov2Extractor(sd, "sd.pth", bad), Catch::Contains("blocks holds 2, outside [-2, 2)"));
  CHECK_THROWS_WITH(pth.Extract({pixels, 10, 10}), Catch::Contains("smaller than one 14×14 patch"));
  std::vector<std::uint8_t> huge(static_cast<std::size_t>(14 * 130) * (14 * 130) * 3);
  CHECK_THROWS_WITH(pth.Extract({huge, 14 * 130, 14 * 130}), Catch::Contains("gives 16905 tokens, more than 16384"));
}

TEST_CASE("DINOv2 chunked blocks (blocks.<chunk>.<i>.*) load as the plain layout; mixed or disordered chunks are named",
          "[backbone][dinov2][oracle]") {
  if (!dinemo::test::HaveTorch("the chunked-blocks test")) return;
  const fs::path dir = dinemo::test::ScratchDir("dinov2_chunks");
  dinemo::test::RunOracle("torch_dinov2.py", dinemo::test::Quoted(dir) + " --depth 4 --chunks 2 --no-outputs");
  const auto chunked = dinemo::backbone::ReadCheckpoint((dir / "model_chunked.pth").string());
  REQUIRE(chunked.count("blocks.1.3.norm1.weight") == 1);  // block 3 in chunk 1
  REQUIRE(chunked.count("blocks.3.norm1.weight") == 0);
  Dinov2Options o;
  o.heads = 2;
  o.checkpoint_path = (dir / "model.pth").string();
  Dinov2Extractor plain(o);
  Dinov2Extractor from_chunks(chunked, "model.pth", o);  // the same name: the identities hold the weights' digest
  CHECK(from_chunks.config().depth == 4);
  CHECK(from_chunks.Identity() == plain.Identity());
  std::vector<std::uint8_t> pixels(56 * 70 * 3);
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<std::uint8_t>((i * 7919u) >> 5);
  const auto a = plain.Extract({pixels, 56, 70});
  const auto b = from_chunks.Extract({pixels, 56, 70});
  CHECK(std::equal(a.values().begin(), a.values().end(), b.values().begin(), b.values().end()));

  const auto refusal = [&](dinemo::backbone::TensorDict sd) {
    try {
      Dinov2Extractor e(std::move(sd), "m.pth", o);
    } catch (const dinemo::Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  auto mixed = chunked;
  mixed["blocks.3.norm1.weight"] = chunked.at("blocks.1.3.norm1.weight");
  CHECK_THAT(refusal(mixed), Catch::Contains("keep one layout"));
  auto two_chunks = chunked;
  two_chunks["blocks.0.3.norm2.weight"] = chunked.at("blocks.1.3.norm2.weight");
  CHECK_THAT(refusal(two_chunks), Catch::Contains("block 3 is in chunk 0 and in chunk 1"));
  dinemo::backbone::TensorDict disordered;
  for (const auto& [name, t] : chunked) {
    std::string n = name;
    if (n.rfind("blocks.0.0.", 0) == 0) n = "blocks.1.0." + n.substr(11);  // block 0 into chunk 1
    else if (n.rfind("blocks.1.3.", 0) == 0) n = "blocks.0.3." + n.substr(11);  // block 3 into chunk 0
    disordered.emplace(n, t);
  }
  CHECK_THAT(refusal(disordered), Catch::Contains("chunks hold consecutive blocks"));
}

TEST_CASE("DINOv2 forward reports each block, and a callback that throws abandons only that pass",
          "[backbone][dinov2][oracle]") {
  if (!dinemo::test::HaveTorch("the DINOv2 progress test")) return;
  const fs::path dir = dinemo::test::ScratchDir("dinov2_progress");
  dinemo::test::RunOracle("torch_dinov2.py", dinemo::test::Quoted(dir) + " --depth 3 --no-outputs");
  dinemo::backbone::Dinov2Model model(dinemo::backbone::ReadCheckpoint((dir / "model.pth").string()), 2, "model.pth");
  REQUIRE(model.config().depth == 3);
  const int h = 98, w = 182;
  std::vector<float> in(3 * h * w);
  for (std::size_t i = 0; i < in.size(); ++i) in[i] = std::sin(0.37f * static_cast<float>(i));
  const std::size_t n = static_cast<std::size_t>(h / 14) * (w / 14) * 64 * 2;  // D · 2 blocks
  std::vector<float> quiet(n), reported(n), again(n);
  const int first_two[] = {1, 0};  // the pass runs blocks 0 and 1 only
  model.Forward(in, h, w, first_two, 1, quiet);
  std::vector<std::pair<int, int>> calls;
  model.Forward(in, h, w, first_two, 1, reported, [&](int done, int total) { calls.emplace_back(done, total); });
  CHECK(calls == std::vector<std::pair<int, int>>{{0, 2}, {1, 2}, {2, 2}});
  CHECK(reported == quiet);
  struct Stop {};
  CHECK_THROWS_AS(model.Forward(in, h, w, first_two, 2, again, [](int done, int) { if (done == 1) throw Stop{}; }),
                  Stop);
  model.Forward(in, h, w, first_two, 1, again);
  CHECK(again == quiet);

  // Through the extractor: every block of the model, once per Extract.
  Dinov2Options o;
  o.heads = 2;
  o.checkpoint_path = (dir / "model.pth").string();
  int last_done = -1, count = 0;
  o.on_block = [&](int done, int total) {
    CHECK(total == 3);
    CHECK(done == last_done + 1);
    last_done = done;
    ++count;
  };
  Dinov2Extractor e(o);
  std::vector<std::uint8_t> pixels(56 * 70 * 3, 128);
  (void)e.Extract({pixels, 56, 70});
  CHECK(count == 4);
  CHECK(last_done == 3);
}

// Hidden from discovery ([.ort]): the ctest dinov2_onnxruntime runs it after the npm fixture that
// installs onnxruntime-node.
TEST_CASE("DINOv2 native forward matches onnxruntime on the ONNX exports of the same checkpoint", "[.ort][dinov2]") {
  if (!dinemo::test::HaveTorch("the onnxruntime comparison")) return;
  if (std::system((dinemo::test::Python() + " -c 'import onnx' >/dev/null 2>&1").c_str()) != 0) {
    std::cerr << "\n*** SKIPPED: " << dinemo::test::Python() << " cannot import onnx (python3-onnx); the "
              << "onnxruntime comparison did not run ***\n";
    return;
  }
  struct Case {
    const char* name;
    int registers, pos_patches;
    Size size;
  };
  for (const Case& c : {Case{"plain", 0, 37, {98, 182}}, Case{"registers", 4, 16, {252, 672}}}) {
    INFO(c.name);
    const fs::path dir = dinemo::test::ScratchDir(std::string("dinov2_ort_") + c.name);
    dinemo::test::RunOracle("torch_dinov2.py", dinemo::test::Quoted(dir) + " --embed-dim 64 --depth 2 --heads 2 --seed 11" +
                                                   " --registers " + std::to_string(c.registers) + " --pos-patches " +
                                                   std::to_string(c.pos_patches) + " --no-outputs");
    const std::string stem = "tiny_" + Stem(c.size);
    const std::string export_cmd = dinemo::test::Python() + " " +
                                   dinemo::test::Quoted(dinemo::test::SourceDir() / "scripts" / "export_dinov2_onnx.py") +
                                   " --checkpoint " + dinemo::test::Quoted(dir / "model.pth") + " --heads 2 --name tiny" +
                                   " --size " + Stem(c.size) + (c.registers ? "" : " --standard") +
                                   " --reference --out-dir " +
                                   dinemo::test::Quoted(dir) + " > /dev/null";
    INFO(export_cmd);
    REQUIRE(std::system(export_cmd.c_str()) == 0);
    const auto input = dinemo::test::ReadNpy<float>(dir / (stem + "_input.npy"));
    dinemo::backbone::Dinov2Model model(dinemo::backbone::ReadCheckpoint((dir / "model.pth").string()), 2, "model.pth");
    const int h0 = c.size.h / 14, w0 = c.size.w / 14, d = 64, last = 1;
    std::vector<float> native(static_cast<std::size_t>(h0) * w0 * d);
    model.Forward(input.data, c.size.h, c.size.w, {&last, 1}, 1, native);
    // The plain export of the official module (opset 17) where torch can make one (not for the
    // antialiased resize of register models), and the OpenCV-friendly rewrite.
    std::vector<std::string> files{stem + ".onnx"};
    if (!c.registers) files.push_back(stem + "_standard.onnx");
    for (const std::string& file : files) {
      INFO(file);
      const fs::path out = dir / (file + ".out.npy");
      if (!dinemo::test::RunOrt(dir / file, dir / (stem + "_input.npy"), out)) return;
      const auto ort = dinemo::test::ReadNpy<float>(out);  // (1, D, h0, w0)
      REQUIRE(ort.data.size() == native.size());
      double err = 0.0;
      for (int p = 0; p < h0 * w0; ++p)
        for (int k = 0; k < d; ++k)
          err = std::max(err, std::abs(static_cast<double>(ort.data[static_cast<std::size_t>(k) * h0 * w0 + p]) -
                                       native[static_cast<std::size_t>(p) * d + k]));
      std::cerr << c.name << " " << file << ": max |native - onnxruntime| = " << err << "\n";
      CHECK(err <= 1e-4);
    }
  }
}
