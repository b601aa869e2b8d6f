// OpenCV DNN 4.6 vs onnxruntime-node 1.17 on the same seeded ViT-S/14 ONNX files (224², 448²),
// 1 and 2 threads, in one run; plus the preprocessing fast path against its naive twin.
//
// onnxruntime runs in a node process (tests/oracles/ort_run.js --bench): it times each
// session.run itself and the benchmark reports those times through manual timing, so both
// runtimes are measured around the forward call alone (no process start, no model load).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "dinemo/onnx/onnx_extractor.hpp"
#include "ort_node.hpp"
#if DINEMO_BENCH_WITH_CERES
#include "dinemo/ceres/pose_estimator.hpp"
#include "onnx/preprocess_naive.hpp"
#include "per_image.hpp"
#endif

namespace {

namespace fs = std::filesystem;
using namespace dinemo::onnx;

fs::path ModelPath(int size) {
  return fs::path(DINEMO_BENCH_ONNX_MODELS) /
         ("vits14_" + std::to_string(size) + "x" + std::to_string(size) + ".onnx");
}
bool HaveModel(benchmark::State& state, int size) {
  if (fs::exists(ModelPath(size))) return true;
  state.SkipWithError(("missing " + ModelPath(size).string() +
                       ": build the target dinemo_bench_onnx_models first")
                          .c_str());
  return false;
}

std::vector<float> RandomBlob(int size) {
  std::mt19937 rng(5);
  std::normal_distribution<float> n(0.0f, 1.0f);
  std::vector<float> b(static_cast<std::size_t>(3) * size * size);
  for (auto& v : b) v = n(rng);
  return b;
}

// OpenCV DNN: Forward on a fixed (1, 3, S, S) blob. Args: {size, threads}.
void BM_OpenCvDnnVitS14(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  if (!HaveModel(state, size)) return;
  OnnxExtractorOptions o;
  o.net.model_path = ModelPath(size).string();
  o.net.threads = threads;
  o.preprocess.input_height = o.preprocess.input_width = size;
  OnnxExtractor ex(o);
  const std::vector<float> blob = RandomBlob(size);
  for (int i = 0; i < 2; ++i) benchmark::DoNotOptimize(ex.Forward(blob, size, size));  // warm-up
  std::clock_t c0 = std::clock();
  for (auto _ : state) benchmark::DoNotOptimize(ex.Forward(blob, size, size));
  state.counters["threads"] = threads;
  // Process CPU time of all threads per forward (OpenCV's pool included), comparable with
  // onnxruntime's proc_cpu_ms on a loaded machine where wall time is not.
  state.counters["proc_cpu_ms"] = 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC /
                                  static_cast<double>(state.iterations());
}

// onnxruntime-node: per-run times measured inside node. Args: {size, threads}.
void BM_OnnxRuntimeNodeVitS14(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  if (!HaveModel(state, size)) return;
  dinemo::bench::TimeOnnxRuntimeNode(state, ModelPath(size), RandomBlob(size), size, size, threads);
}

void BM_PreprocessFast(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  std::vector<std::uint8_t> px(static_cast<std::size_t>(480) * 640 * 3);
  std::mt19937 rng(1);
  for (auto& v : px) v = static_cast<std::uint8_t>(rng());
  PreprocessOptions p;
  p.input_height = p.input_width = size;
  for (auto _ : state) benchmark::DoNotOptimize(Preprocess({px, 480, 640}, p));
}
void BM_PreprocessNaive(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  std::vector<std::uint8_t> px(static_cast<std::size_t>(480) * 640 * 3);
  std::mt19937 rng(1);
  for (auto& v : px) v = static_cast<std::uint8_t>(rng());
  PreprocessOptions p;
  p.input_height = p.input_width = size;
  for (auto _ : state) benchmark::DoNotOptimize(PreprocessNaive({px, 480, 640}, p));
}

#if DINEMO_BENCH_WITH_CERES
// dinemo's full per-image time: ViT-S/14 on OpenCV DNN (image → features) then PoseEstimator
// (144-pose init + Ceres refinement + covariance) on NeMo's car cuboid with seeded unit features
// (D = 384). Counters split the wall time into backbone_ms and pose_ms. Args: {size, threads}.
void BM_FullImageVitS14(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  if (!HaveModel(state, size)) return;
  OnnxExtractorOptions o;
  o.net.model_path = ModelPath(size).string();
  o.net.threads = threads;
  o.preprocess.input_height = o.preprocess.input_width = size;
  OnnxExtractor ex(o);
  std::vector<std::uint8_t> px(static_cast<std::size_t>(480) * 640 * 3);
  std::mt19937 rng(3);
  for (auto& v : px) v = static_cast<std::uint8_t>(rng());
  const dinemo::NeuralMesh<float> nm = dinemo::bench::DemoCarMesh(ex.Dim(), rng);
  // NeMo's crop camera (focal 3000 px) on the 640×480 image, stretched to the network input.
  const double sx = static_cast<double>(size) / 640, sy = static_cast<double>(size) / 480;
  const dinemo::PinholeCamera<double> cam{3000 * sx, 3000 * sy, 320 * sx, 240 * sy, size, size};
  dinemo::PoseEstimator<float>::Options po;
  po.num_threads = threads;
  dinemo::PoseEstimator<float> est(po);
  dinemo::bench::TimeBackboneAndPose(
      state, [&] { return ex.Extract({px, 480, 640}); },
      [&](const dinemo::FeatureMap<float>& f) { return est.Estimate(nm, f, cam.FeatureMap(14)); });
  state.counters["threads"] = threads;
}
BENCHMARK(BM_FullImageVitS14)->ArgsProduct({{224, 448}, {1, 2}})->Unit(benchmark::kMillisecond)
    ->Iterations(3)->UseRealTime();
#endif

}  // namespace

BENCHMARK(BM_OpenCvDnnVitS14)->ArgsProduct({{224, 448}, {1, 2}})->Unit(benchmark::kMillisecond)
    ->MinTime(2.0)->UseRealTime();
BENCHMARK(BM_OnnxRuntimeNodeVitS14)->ArgsProduct({{224, 448}, {1, 2}})->Unit(benchmark::kMillisecond)
    ->Iterations(20)->UseManualTime();
BENCHMARK(BM_PreprocessFast)->Arg(224)->Arg(448)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PreprocessNaive)->Arg(224)->Arg(448)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
