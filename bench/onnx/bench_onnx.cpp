// OpenCV DNN 4.6 vs onnxruntime-node 1.17 on the same seeded ViT-S/14 ONNX files (224², 448²),
// 1 and 2 threads, in one run; plus the preprocessing fast path against its naive twin.
//
// onnxruntime runs in a node process (tests/oracles/ort_run.js --bench): it times each
// session.run itself and the benchmark reports those times through manual timing, so both
// runtimes are measured around the forward call alone (no process start, no model load).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "dinemo/onnx/onnx_extractor.hpp"

namespace {

namespace fs = std::filesystem;
using namespace dinemo::onnx;

std::string Env(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v ? v : fallback;
}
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
  for (auto _ : state) benchmark::DoNotOptimize(ex.Forward(blob, size, size));
  state.counters["threads"] = threads;
}

// Writes a float32 .npy of `blob` shaped (1, 3, S, S) for the node process.
void WriteBlobNpy(const fs::path& path, const std::vector<float>& blob, int size) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 3, " +
                       std::to_string(size) + ", " + std::to_string(size) + "), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const char len[2] = {static_cast<char>(header.size() & 0xff), static_cast<char>(header.size() >> 8)};
  out.write(len, 2);
  out << header;
  out.write(reinterpret_cast<const char*>(blob.data()), static_cast<std::streamsize>(blob.size() * 4));
}

// onnxruntime-node: per-run times measured inside node. Args: {size, threads}.
void BM_OnnxRuntimeNodeVitS14(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  if (!HaveModel(state, size)) return;
  const std::string node = Env("DINEMO_NODE", DINEMO_NODE_DEFAULT);
  const std::string modules = Env("DINEMO_ORT_NODE_PATH", DINEMO_ORT_NODE_PATH_DEFAULT);
  if (node.empty() || modules.empty() || !fs::exists(fs::path(modules) / "onnxruntime-node")) {
    state.SkipWithError("onnxruntime-node not installed (set DINEMO_ORT_NODE_PATH)");
    return;
  }
  const fs::path input = fs::temp_directory_path() / ("dinemo_bench_onnx_" + std::to_string(size) + ".npy");
  WriteBlobNpy(input, RandomBlob(size), size);
  const int runs = static_cast<int>(state.max_iterations);
  const std::string cmd = "NODE_PATH='" + modules + "' '" + node + "' '" DINEMO_ORT_SCRIPT "' --model '" +
                          ModelPath(size).string() + "' --input '" + input.string() + "' --bench " +
                          std::to_string(runs) + " --warmup 2 --threads " + std::to_string(threads);
  std::string json;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) json += buf;
    if (pclose(p) != 0) json.clear();
  }
  fs::remove(input);
  const auto open = json.find("\"run_ms\":[");
  if (open == std::string::npos) {
    state.SkipWithError(("node run failed: " + cmd).c_str());
    return;
  }
  std::vector<double> ms;
  std::stringstream ss(json.substr(open + 10));
  for (double v; ss >> v;) {
    ms.push_back(v);
    if (ss.peek() == ',') ss.ignore();
    else break;
  }
  std::size_t i = 0;
  for (auto _ : state) state.SetIterationTime(ms[i++ % ms.size()] / 1e3);
  state.counters["threads"] = threads;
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

}  // namespace

BENCHMARK(BM_OpenCvDnnVitS14)->ArgsProduct({{224, 448}, {1, 2}})->Unit(benchmark::kMillisecond)
    ->MinTime(2.0)->UseRealTime();
BENCHMARK(BM_OnnxRuntimeNodeVitS14)->ArgsProduct({{224, 448}, {1, 2}})->Unit(benchmark::kMillisecond)
    ->Iterations(20)->UseManualTime();
BENCHMARK(BM_PreprocessFast)->Arg(224)->Arg(448)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PreprocessNaive)->Arg(224)->Arg(448)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
