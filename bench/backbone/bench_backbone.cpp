// TfjsCnnExtractor::Extract (network input, forward, resampling, normalisation) on a seeded image.
// Args: image width (height = width · 128 / 336), layer set, threads.
//   layer set 0: block_12_add, input_scale 2 (stride 8, 96-D; the default)
//   layer set 1: block_5_add + block_12_add + block_15_add, input_scale 1 (stride 8, 288-D)
//   layer set 2: block_5_add + block_12_add + block_15_add, input_scale 2 (stride 4, 288-D)
// The model: $DINEMO_BACKBONE_MODEL, else build/models/mobilenet_v2/model.json (scripts/fetch_models).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <random>

#include "dinemo/backbone.hpp"

namespace {

std::string ModelPath() {
  const char* env = std::getenv("DINEMO_BACKBONE_MODEL");
  return env ? env : DINEMO_BENCH_BACKBONE_MODEL;
}

void BM_TfjsCnnExtract(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const int height = width * 128 / 336;
  if (!std::filesystem::exists(ModelPath())) {
    state.SkipWithError(("missing " + ModelPath() + " (run scripts/fetch_models)").c_str());
    return;
  }
  dinemo::backbone::TfjsCnnOptions o;
  o.model_path = ModelPath();
  if (state.range(1) > 0) o.layers = {"block_5_add", "block_12_add", "block_15_add"};
  o.input_scale = state.range(1) == 1 ? 1 : 2;
  o.threads = static_cast<int>(state.range(2));
  dinemo::backbone::TfjsCnnExtractor extractor(o);
  std::vector<std::uint8_t> img(static_cast<std::size_t>(height) * width * 3);
  std::mt19937 rng(1);
  for (auto& v : img) v = static_cast<std::uint8_t>(rng() & 0xff);
  const dinemo::ImageViewU8 view{img, height, width};
  benchmark::DoNotOptimize(extractor.Extract(view));  // first call: buffers and OpenBLAS start-up
  for (auto _ : state) {
    auto f = extractor.Extract(view);
    benchmark::DoNotOptimize(f.data());
  }
  state.counters["stride"] = extractor.Stride();
  state.counters["dim"] = extractor.Dim();
}

}  // namespace

BENCHMARK(BM_TfjsCnnExtract)
    ->ArgNames({"width", "layers", "threads"})
    ->ArgsProduct({{336, 672}, {0, 1, 2}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_MAIN();
