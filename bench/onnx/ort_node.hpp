#pragma once
// onnxruntime-node timed from a benchmark: tests/oracles/ort_run.js --bench runs the model in a
// node process and times each session.run itself, so the benchmark reports those times (manual
// timing) around the forward alone (no process start, no model load). Shared by bench_onnx and
// bench_dinov2.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "onnx/npy_min.hpp"  // tests/onnx: the .npy the node process reads

namespace dinemo::bench {

/// Runs `model` on `blob` (1, 3, h, w) in onnxruntime-node for state.max_iterations runs after 2
/// warm-ups and reports each run's wall time as the iteration time (UseManualTime), with the
/// counters threads and proc_cpu_ms (process CPU time of all threads per run). Skips the
/// benchmark with a reason when node, onnxruntime-node or the run fails.
inline void TimeOnnxRuntimeNode(benchmark::State& state, const std::filesystem::path& model,
                                const std::vector<float>& blob, int h, int w, int threads) {
  namespace fs = std::filesystem;
  const auto env = [](const char* name, const char* fallback) {
    const char* v = std::getenv(name);
    return std::string(v ? v : fallback);
  };
  const std::string node = env("DINEMO_NODE", DINEMO_NODE_DEFAULT);
  const std::string modules = env("DINEMO_ORT_NODE_PATH", DINEMO_ORT_NODE_PATH_DEFAULT);
  if (node.empty() || modules.empty() || !fs::exists(fs::path(modules) / "onnxruntime-node")) {
    state.SkipWithError("onnxruntime-node not installed (set DINEMO_ORT_NODE_PATH)");
    return;
  }
  const fs::path input = fs::temp_directory_path() /
                         ("dinemo_bench_ort_" + std::to_string(h) + "x" + std::to_string(w) + ".npy");
  dinemo::test::WriteNpyF32(input, {1, 3, h, w}, blob);
  const int runs = static_cast<int>(state.max_iterations);
  const std::string cmd = "NODE_PATH='" + modules + "' '" + node + "' '" DINEMO_ORT_SCRIPT "' --model '" +
                          model.string() + "' --input '" + input.string() + "' --bench " + std::to_string(runs) +
                          " --warmup 2 --threads " + std::to_string(threads);
  std::string json;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) json += buf;
    if (pclose(p) != 0) json.clear();
  }
  fs::remove(input);
  if (json.find("\"run_ms\":[") == std::string::npos) {
    state.SkipWithError(("node run failed: " + cmd).c_str());
    return;
  }
  auto parse = [&](const std::string& key) {
    std::vector<double> v;
    const auto at = json.find("\"" + key + "\":[");
    if (at == std::string::npos) return v;
    std::stringstream ss(json.substr(at + key.size() + 4));
    for (double x; ss >> x;) {
      v.push_back(x);
      if (ss.peek() == ',') ss.ignore();
      else break;
    }
    return v;
  };
  const std::vector<double> ms = parse("run_ms"), cpu = parse("cpu_ms");
  std::size_t i = 0;
  for (auto _ : state) state.SetIterationTime(ms[i++ % ms.size()] / 1e3);
  double cpu_sum = 0;
  for (double c : cpu) cpu_sum += c;
  state.counters["threads"] = threads;
  state.counters["proc_cpu_ms"] = cpu.empty() ? 0.0 : cpu_sum / static_cast<double>(cpu.size());
}

}  // namespace dinemo::bench
