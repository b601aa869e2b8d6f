// Generation speed of the simulators (one record each, single thread).
#include <benchmark/benchmark.h>

#include "dinemo/synth.hpp"

namespace {

void BM_SymmetricNeuralMesh(benchmark::State& state) {
  const auto mesh = dinemo::BuildCuboidTemplate<double>(dinemo::CarBox(), 1000);
  dinemo::synth::SymmetricFeatureOptions o;
  o.dim = static_cast<int>(state.range(0));
  o.front_back = 0.5;
  o.left_right = 0.5;
  for (auto _ : state) {
    dinemo::synth::Rng rng(1);
    benchmark::DoNotOptimize(dinemo::synth::MakeSymmetricNeuralMesh<float>(mesh, o, rng));
  }
}
BENCHMARK(BM_SymmetricNeuralMesh)->Arg(128)->Unit(benchmark::kMillisecond);

void BM_FeatureSample(benchmark::State& state) {
  dinemo::synth::SynthFeatureOptions o;
  o.features.dim = static_cast<int>(state.range(0));
  const dinemo::synth::SynthFeatureGenerator gen(o);
  const auto level = static_cast<dinemo::synth::OcclusionLevel>(state.range(1));
  int scene = 0;
  for (auto _ : state) benchmark::DoNotOptimize(gen.Generate(scene++, level));
}
BENCHMARK(BM_FeatureSample)->Args({128, 0})->Args({128, 2})->Unit(benchmark::kMillisecond);

void BM_CarSample(benchmark::State& state) {
  dinemo::synth::SynthCarOptions o;
  o.image_height = static_cast<int>(state.range(0));
  o.image_width = static_cast<int>(state.range(0) * 21 / 8);
  o.focal = 3000.0 * o.image_width / 672.0;
  const dinemo::synth::SynthCarGenerator gen(o);
  const auto level = static_cast<dinemo::synth::OcclusionLevel>(state.range(1));
  int scene = 0;
  for (auto _ : state) benchmark::DoNotOptimize(gen.Generate(scene++, level));
}
BENCHMARK(BM_CarSample)->Args({128, 0})->Args({128, 2})->Args({256, 0})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
