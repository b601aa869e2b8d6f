#pragma once
// Shared by the per-image benchmarks (image → features → pose): the demo neural mesh and the
// backbone / pose split of the wall time.
#include <benchmark/benchmark.h>

#include <chrono>
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/neural_mesh.hpp"

namespace dinemo::bench {

/// NeMo's car cuboid with seeded random unit vertex and background features of dimension `dim`
/// (a real one comes from training; the pose pipeline's cost does not depend on the values).
inline NeuralMesh<float> DemoCarMesh(int dim, std::mt19937& rng) {
  NeuralMesh<float> nm;
  nm.mesh = BuildCuboidTemplate<float>(CarBox());
  std::normal_distribution<float> n(0.0f, 1.0f);
  nm.vertex_features.resize(nm.mesh.NumVertices(), dim);
  nm.background_features.resize(8, dim);
  for (Eigen::Index i = 0; i < nm.vertex_features.size(); ++i) nm.vertex_features.data()[i] = n(rng);
  for (Eigen::Index i = 0; i < nm.background_features.size(); ++i) nm.background_features.data()[i] = n(rng);
  nm.Normalize();
  return nm;
}

/// Times `extract()` then `estimate(features)` per iteration; counters backbone_ms, pose_ms.
template <typename Extract, typename Estimate>
void TimeBackboneAndPose(benchmark::State& state, Extract&& extract, Estimate&& estimate) {
  double backbone = 0, pose = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto f = extract();
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(estimate(f));
    const auto t2 = std::chrono::steady_clock::now();
    backbone += std::chrono::duration<double, std::milli>(t1 - t0).count();
    pose += std::chrono::duration<double, std::milli>(t2 - t1).count();
  }
  state.counters["backbone_ms"] = backbone / static_cast<double>(state.iterations());
  state.counters["pose_ms"] = pose / static_cast<double>(state.iterations());
}

}  // namespace dinemo::bench
