// The native DINOv2 forward (backbone/dinov2.hpp) against OpenCV DNN and onnxruntime-node on the
// same weights: seeded ViT-S/14 and ViT-B/14 checkpoints in the official layout and the ONNX files
// scripts/export_dinov2_onnx.py makes of them (target dinemo_bench_dinov2_models), at 224² and
// 252×672, 1 and 2 threads, side by side in one run.
// Counters: GFLOP/s of the forward (multiply-adds counted as 2) and, once per configuration,
// the largest difference between the two runtimes' outputs.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/backbone/gemm.hpp"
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
/// Args index 3: 0 = ViT-S/14 (D 384, 6 heads), 1 = ViT-B/14 (D 768, 12 heads); both 12 blocks.
const char* Arch(int a) { return a == 0 ? "vits14" : "vitb14"; }
std::string Stem(int a, int h, int w) { return std::string(Arch(a)) + "_" + std::to_string(h) + "x" + std::to_string(w); }
fs::path Checkpoint(int a) { return Models() / (std::string(Arch(a)) + ".pth"); }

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

/// Runs the backbone's products on `kernel` while it lives (backbone/gemm.hpp).
class ScopedKernel {
 public:
  explicit ScopedKernel(dinemo::backbone::GemmKernel k) : saved_(dinemo::backbone::BackboneGemmKernel()) {
    dinemo::backbone::SetBackboneGemmKernel(k);
  }
  ScopedKernel(const ScopedKernel&) = delete;
  ScopedKernel& operator=(const ScopedKernel&) = delete;
  ~ScopedKernel() { dinemo::backbone::SetBackboneGemmKernel(saved_); }

 private:
  dinemo::backbone::GemmKernel saved_;
};

/// The model of arch `a`, its weights packed for `kernel` (the default: the machine's best).
dinemo::backbone::Dinov2Model& Model(int a, dinemo::backbone::GemmKernel kernel = dinemo::backbone::BackboneGemmKernel()) {
  static std::unique_ptr<dinemo::backbone::Dinov2Model> m[2][2];
  auto& slot = m[a][static_cast<int>(kernel)];
  if (!slot) {
    const ScopedKernel choice(kernel);
    slot = std::make_unique<dinemo::backbone::Dinov2Model>(dinemo::backbone::ReadCheckpoint(Checkpoint(a).string()), 0,
                                                           Checkpoint(a).filename().string());
  }
  return *slot;
}

bool HaveModels(benchmark::State& state) {
  if (fs::exists(Checkpoint(static_cast<int>(state.range(3))))) return true;
  state.SkipWithError(("missing " + Checkpoint(static_cast<int>(state.range(3))).string() +
                       ": build the target dinemo_bench_dinov2_models first").c_str());
  return false;
}

std::vector<float> Native(int a, int h, int w, int threads) {
  const auto& c = Model(a).config();
  std::vector<float> out(static_cast<std::size_t>(h / 14) * (w / 14) * c.embed_dim);
  const int last = c.depth - 1;
  Model(a).Forward(RandomBlob(h, w), h, w, {&last, 1}, threads, out);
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
/// One product of the forward, C = A·Bᵀ (m × n × k from the arguments), on core/gemm.hpp's
/// GemmABt (kernel 0: OpenBLAS or Eigen) or backbone/gemm.hpp's BackboneGemmABt (kernel 1, on
/// `threads` workers), side by side.
void BM_GemmRate(benchmark::State& state) {
  const int m = static_cast<int>(state.range(0)), n = static_cast<int>(state.range(1)), k = static_cast<int>(state.range(2));
  const int kernel = static_cast<int>(state.range(3)), threads = static_cast<int>(state.range(4));
  std::vector<float> a(static_cast<std::size_t>(m) * k, 0.5f), b(static_cast<std::size_t>(n) * k, 0.25f),
      c(static_cast<std::size_t>(m) * n);
  for (auto _ : state) {
    if (kernel == 0) {
      dinemo::GemmABt(m, n, k, a.data(), k, b.data(), k, c.data(), n);
    } else {
      dinemo::backbone::BackboneGemmABt(m, n, k, a.data(), k, b.data(), k, c.data(), n, threads);
    }
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * m * n * k * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void GemmArgs(benchmark::internal::Benchmark* b) {
  b->ArgNames({"m", "n", "k", "kernel", "threads"});
  // ViT-S at 224²: fc1 (the largest), qkv, and one head's scores; fc1 at 252 × 672 (865 tokens).
  for (const auto& s : {std::array<int, 3>{257, 1536, 384}, std::array<int, 3>{257, 1152, 384},
                        std::array<int, 3>{257, 257, 64}, std::array<int, 3>{865, 1536, 384}}) {
    b->Args({s[0], s[1], s[2], 0, 1});
    b->Args({s[0], s[1], s[2], 1, 1});
    b->Args({s[0], s[1], s[2], 1, 2});
  }
}

/// The native forward on `kernel` (weights packed for it).
void NativeVit(benchmark::State& state, dinemo::backbone::GemmKernel kernel) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  const int arch = static_cast<int>(state.range(3));
  auto& model = Model(arch, kernel);
  const ScopedKernel choice(kernel);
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

void BM_NativeVit(benchmark::State& state) { NativeVit(state, dinemo::backbone::BackboneGemmKernel()); }

/// The same forward on the generic kernel (core/gemm.hpp's OpenBLAS, Eigen's row operations),
/// side by side with BM_NativeVit.
void BM_NativeVitGenericKernel(benchmark::State& state) { NativeVit(state, dinemo::backbone::GemmKernel::kGeneric); }

#if DINEMO_BENCH_WITH_CERES
// Image → features → pose: a seeded H×W crop (its size a multiple of 14, so it is not resized)
// through Dinov2Extractor, then PoseEstimator with its default options on NeMo's car cuboid with
// seeded unit features (D = 384), NeMo's crop camera (focal 3000 px, centred). Counters split the
// wall time into backbone_ms and pose_ms. Args: {height, width, threads, 0}.
void BM_FullImageNativeVitS14(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  dinemo::backbone::Dinov2Options o;
  o.checkpoint_path = Checkpoint(0).string();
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
void BM_OpenCvDnnVit(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int threads = static_cast<int>(state.range(2));
  dinemo::onnx::OnnxExtractorOptions o;
  const int arch = static_cast<int>(state.range(3));
  o.net.model_path = (Models() / (Stem(arch, h, w) + ".onnx")).string();
  o.net.threads = threads;
  o.preprocess.input_height = h;
  o.preprocess.input_width = w;
  dinemo::onnx::OnnxExtractor ex(o);
  const auto blob = RandomBlob(h, w);
  // The same function: the largest difference from the native forward on this input.
  const auto ref = ex.Forward(blob, h, w).data;  // (1, D, h0, w0)
  const auto native = Native(arch, h, w, threads);  // (h0·w0, D)
  const int d = Model(arch).config().embed_dim, hw = (h / 14) * (w / 14);
  double diff = 0.0;
  for (int p = 0; p < hw; ++p)
    for (int k = 0; k < d; ++k)
      diff = std::max(diff, std::abs(static_cast<double>(ref[static_cast<std::size_t>(k) * hw + p]) -
                                     native[static_cast<std::size_t>(p) * d + k]));
  for (auto _ : state) benchmark::DoNotOptimize(ex.Forward(blob, h, w));
  state.counters["threads"] = threads;
  state.counters["max_abs_diff_vs_native"] = diff;
  state.counters["GFLOP/s"] = benchmark::Counter(Flops(Model(arch).config(), h, w) * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}

// onnxruntime-node on the same file and input, timed inside node (bench/onnx/ort_node.hpp).
void BM_OnnxRuntimeNodeVit(benchmark::State& state) {
  if (!HaveModels(state)) return;
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const int arch = static_cast<int>(state.range(3));
  dinemo::bench::TimeOnnxRuntimeNode(state, Models() / (Stem(arch, h, w) + ".onnx"), RandomBlob(h, w), h, w,
                                     static_cast<int>(state.range(2)));
  state.counters["GFLOP/s"] = benchmark::Counter(Flops(Model(arch).config(), h, w) * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}
#endif

/// {height, width, threads, arch}: ViT-S/14 and ViT-B/14 (`vit_b` false: ViT-S/14 only).
void ArgsOf(benchmark::internal::Benchmark* b, bool vit_b) {
  for (const int a : {0, 1}) {
    if (a == 1 && !vit_b) continue;
    for (const int t : {1, 2}) {
      b->Args({224, 224, t, a});
      b->Args({252, 672, t, a});
    }
  }
  b->Unit(benchmark::kMillisecond);
}
void Args(benchmark::internal::Benchmark* b) { ArgsOf(b, true); }
void ArgsVitS(benchmark::internal::Benchmark* b) { ArgsOf(b, false); }

}  // namespace

BENCHMARK(BM_GemmRate)->Apply(GemmArgs)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_NativeVit)->Apply(Args)->UseRealTime();
BENCHMARK(BM_NativeVitGenericKernel)->Apply(ArgsVitS)->UseRealTime();
#if DINEMO_BENCH_WITH_CERES
BENCHMARK(BM_FullImageNativeVitS14)->Apply(ArgsVitS)->MinTime(2.0)->UseRealTime();
#endif
#if DINEMO_BENCH_WITH_ONNX
BENCHMARK(BM_OpenCvDnnVit)->Apply(Args)->UseRealTime();
BENCHMARK(BM_OnnxRuntimeNodeVit)->Apply(Args)->Iterations(10)->UseManualTime();
#endif
BENCHMARK_MAIN();
