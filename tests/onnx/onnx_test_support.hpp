#pragma once
// Shared by the ONNX tests: where the fixture's models are, how to run the onnxruntime oracle.

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "npy_min.hpp"
#include "test_support.hpp"

namespace dinemo::test {

/// Folder written by tests/onnx/make_models.py (the onnx_models fixture).
inline std::filesystem::path ModelsDir() {
  const char* env = std::getenv("DINEMO_ONNX_MODELS");
  return env ? env : DINEMO_ONNX_MODELS_DEFAULT;
}

/// `name` from the environment, else the build's default.
inline std::string Setting(const char* name, const char* fallback) {
  const char* env = std::getenv(name);
  return env ? env : fallback;
}

/// True when `name` was written by the fixture; loud skip otherwise (torch/onnx missing).
inline bool HaveModel(const std::string& name) {
  if (std::filesystem::exists(ModelsDir() / name)) return true;
  std::cerr << "\n*** SKIPPED: " << (ModelsDir() / name).string()
            << " is absent (the onnx_models fixture needs python3-torch python3-onnx) ***\n";
  WARN("SKIPPED: model " << name << " is absent");
  return false;
}

/// Runs tests/oracles/ort_run.js (onnxruntime-node) on `input` → `output`. False with a loud skip
/// when node or onnxruntime-node is not installed; a failed run fails the test.
inline bool RunOrt(const std::filesystem::path& model, const std::filesystem::path& input,
                   const std::filesystem::path& output) {
  const std::string node = Setting("DINEMO_NODE", DINEMO_NODE_DEFAULT);
  const std::string modules = Setting("DINEMO_ORT_NODE_PATH", DINEMO_ORT_NODE_PATH_DEFAULT);
  if (node.empty() || node.ends_with("NOTFOUND") || modules.empty() ||
      !std::filesystem::exists(std::filesystem::path(modules) / "onnxruntime-node")) {
    std::cerr << "\n*** SKIPPED: node or onnxruntime-node is not installed (DINEMO_ORT_NODE_PATH='"
              << modules << "'); the onnxruntime comparison did not run ***\n";
    WARN("SKIPPED: onnxruntime-node is not installed");
    return false;
  }
  const auto script = SourceDir() / "tests" / "oracles" / "ort_run.js";
  const std::string cmd = "NODE_PATH='" + modules + "' '" + node + "' '" + script.string() +
                          "' --model '" + model.string() + "' --input '" + input.string() +
                          "' --output '" + output.string() + "' --threads 1";
  const int rc = std::system(cmd.c_str());
  INFO(cmd);
  REQUIRE(rc == 0);
  return true;
}

inline double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

}  // namespace dinemo::test
