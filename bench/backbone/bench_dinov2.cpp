// The native DINOv2 forward (backbone/dinov2.hpp) against OpenCV DNN and onnxruntime-node on the
// same weights: a seeded ViT-S/14 checkpoint in the official layout and the ONNX files
// scripts/export_dinov2_onnx.py makes of it (target dinemo_bench_dinov2_models), at 224² and
// 252×672, 1 and 2 threads, side by side in one run.
// Counters: GFLOP/s of the forward (multiply-adds counted as 2) and, once per configuration,
// the largest difference between the two runtimes' outputs.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/core/gemm.hpp"
#if DINEMO_BENCH_WITH_CERES
#include "per_image.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
#endif
#if DINEMO_BENCH_WITH_ONNX
#include "dinemo/onnx/onnx_extractor.hpp"
#include "onnx/ort_node.hpp"
#endif

namespace {

namespace fs = std::filesystem;

fs::path Models() { return DINEMO_BENCH_DINOV2_MODELS; }
std::string Stem(int h, int w) { return "vits14_" + std::to_string(h) + "x" + std::to_string(w); }

std::vector<float> RandomBlob(int h, int w) {
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.0f, 1.0f);
  std::vector<float> b(static_cast<std::size_t>(3) * h * w);
  for (auto& v : b) v = n(rng);
  return b;
}

/// Floating-point operations of one forward: patch GEMM, and per block qkv, attention, proj, MLP.
double Flops(const dinemo::backbone::VitConfig& c, int h, int w) {
  const double hw = (h / 14.0) * (w / 14.0), n = 1 + c.registers + hw, d = c.embed_dim;
  const double block = 2 * n * d * 3 * d + 4 * n * n * d + 2 * n * d * d + 4 * n * d * c.mlp_hidden;
  return 2 * hw * 588 * d + c.depth * block;
}

dinemo::backbone::Dinov2Model& Model() {
  static dinemo::backbone::Dinov2Model m(dinemo::backbone::ReadCheckpoint((Models() / "vits14.pth").string()), 0,
                                         "vits14.pth");
  return m;
}

bool HaveModels(benchmark::State& state) {
  if (fs::exists(Models() / "vits14.pth")) return true;
  state.SkipWithError(("missing " + (Models() / "vits14.pth").string() +
                       ": build the target dinemo_bench_dinov2_models first").c_str());
  return false;
}

std::vector<float> Native(int h, int w, int threads) {
  const auto& c = Model().config();
  std::vector<float> out(static_cast<std::size_t>(h / 14) * (w / 14) * c.embed_dim);
  const int last = c.depth - 1;
  Model().Forward(RandomBlob(h, w), h, w, {&last, 1}, threads, out);
  return out;
}

/// Peak resident memory of the process so far, MiB.
double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

// The machine's GEMM rate on the ViT's largest product (fc1 at 224²: 257 × 1536 × 384), one
// thread, through the same GemmABt.
void BM_GemmRate(benchmark::State& state) {
  const int m = 257, n = 1536, k = 384;
  std::vector<float> a(static_cast<std::size_t>(m) * k, 0.5f), b(static_cast<std::size_t>(n) * k, 0.25f),
      c(static_cast<std::size_t>(m) * n);
  for (auto _ : state) {
    dinemo::GemmABt(m, n, k, a.data(), k, b.data(), k, c.data(), n);
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * m * n * k * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Args: {height, width, threads}.
void BM_NativeVitS14(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  auto& model = Model();
  const auto blob = RandomBlob(h, w);
  std::vector<float> out(static_cast<std::size_t>(h / 14) * (w / 14) * model.config().embed_dim);
  const int last = model.config().depth - 1;
  model.Forward(blob, h, w, {&last, 1}, threads, out);  // warm-up: buffers and the positional table
  for (auto _ : state) {
    model.Forward(blob, h, w, {&last, 1}, threads, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["threads"] = threads;
  state.counters["GFLOP/s"] = benchmark::Counter(Flops(model.config(), h, w) * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
  state.counters["peak_rss_MiB"] = PeakRssMiB();
}

#if DINEMO_BENCH_WITH_CERES
// Image → features → pose: a seeded H×W crop (its size a multiple of 14, so it is not resized)
// through Dinov2Extractor, then PoseEstimator with its default options on NeMo's car cuboid with
// seeded unit features (D = 384), NeMo's crop camera (focal 3000 px, centred). Counters split the
// wall time into backbone_ms and pose_ms. Args: {height, width, threads}.
void BM_FullImageNativeVitS14(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  dinemo::backbone::Dinov2Options o;
  o.checkpoint_path = (Models() / "vits14.pth").string();
  o.threads = threads;
  dinemo::backbone::Dinov2Extractor ex(o);
  std::mt19937 rng(3);
  std::vector<std::uint8_t> px(static_cast<std::size_t>(h) * w * 3);
  for (auto& v : px) v = static_cast<std::uint8_t>(rng());
  const dinemo::NeuralMesh<float> nm = dinemo::bench::DemoCarMesh(ex.Dim(), rng);
  const dinemo::PinholeCamera<double> cam{3000, 3000, w / 2.0, h / 2.0, w, h};
  dinemo::PoseEstimator<float>::Options po;
  po.num_threads = threads;
  dinemo::PoseEstimator<float> est(po);
  benchmark::DoNotOptimize(est.Estimate(nm, ex.Extract({px, h, w}), cam.FeatureMap(14)));  // warm-up
  dinemo::bench::TimeBackboneAndPose(
      state, [&] { return ex.Extract({px, h, w}); },
      [&](const dinemo::FeatureMap<float>& f) { return est.Estimate(nm, f, cam.FeatureMap(14)); });
  state.counters["threads"] = threads;
}
#endif

#if DINEMO_BENCH_WITH_ONNX
void BM_OpenCvDnnVitS14(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  dinemo::onnx::OnnxExtractorOptions o;
  o.net.model_path = (Models() / (Stem(h, w) + ".onnx")).string();
  o.net.threads = threads;
  o.preprocess.input_height = h;
  o.preprocess.input_width = w;
  dinemo::onnx::OnnxExtractor ex(o);
  const auto blob = RandomBlob(h, w);
  // The same function: the largest difference from the native forward on this input.
  const auto ref = ex.Forward(blob, h, w).data;  // (1, D, h0, w0)
  const auto native = Native(h, w, threads);  // (h0·w0, D)
  const int d = Model().config().embed_dim, hw = (h / 14) * (w / 14);
  double diff = 0.0;
  for (int p = 0; p < hw; ++p)
    for (int k = 0; k < d; ++k)
      diff = std::max(diff, std::abs(static_cast<double>(ref[static_cast<std::size_t>(k) * hw + p]) -
                                     native[static_cast<std::size_t>(p) * d + k]));
  for (auto _ : state) benchmark::DoNotOptimize(ex.Forward(blob, h, w));
  state.counters["threads"] = threads;
  state.counters["max_abs_diff_vs_native"] = diff;
  state.counters["GFLOP/s"] = benchmark::Counter(Flops(Model().config(), h, w) * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}

// onnxruntime-node on the same file and input, timed inside node (bench/onnx/ort_node.hpp).
void BM_OnnxRuntimeNodeVitS14(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  dinemo::bench::TimeOnnxRuntimeNode(state, Models() / (Stem(h, w) + ".onnx"), RandomBlob(h, w), h, w,
                                     static_cast<int>(state.range(2)));
  state.counters["GFLOP/s"] = benchmark::Counter(Flops(Model().config(), h, w) * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}
#endif

void Args(benchmark::internal::Benchmark* b) {
  for (const int t : {1, 2}) {
    b->Args({224, 224, t});
    b->Args({252, 672, t});
  }
  b->Unit(benchmark::kMillisecond);
}

}  // namespace

BENCHMARK(BM_GemmRate)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_NativeVitS14)->Apply(Args)->UseRealTime();
#if DINEMO_BENCH_WITH_CERES
BENCHMARK(BM_FullImageNativeVitS14)->Apply(Args)->MinTime(2.0)->UseRealTime();
#endif
#if DINEMO_BENCH_WITH_ONNX
BENCHMARK(BM_OpenCvDnnVitS14)->Apply(Args)->UseRealTime();
BENCHMARK(BM_OnnxRuntimeNodeVitS14)->Apply(Args)->Iterations(10)->UseManualTime();
#endif
BENCHMARK_MAIN();
