// Training throughput with given features (D = 128, 2 threads),
// pseudo-labelling one image (all template views, D = 128, 1 thread) and the classical
// extractor.
//
// One "image" = a 32×84 feature map (NeMo's 256×672 car crop at stride 8), D = 128, with
// pseudo-labels for the 1024 vertices of the car cuboid, half of them visible (a cuboid shows
// about half its surface), and 5 background samples. One step = loss + gradients of a batch of
// 16 images + an Adam step (bank by back-propagation) or the momentum update.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/features.hpp"
#include "dinemo/features/mask.hpp"
#include "dinemo/synth/part_mesh.hpp"
#include "dinemo/synth/synth_cars.hpp"
#include "dinemo/train.hpp"
#include "features/classical_naive.hpp"

namespace {

using namespace dinemo::train;

constexpr int kH = 32, kW = 84, kD = 128, kN = 1024, kBatch = 16, kStride = 8;

struct Data {
  std::vector<dinemo::FeatureMap<float>> maps;
  std::vector<std::vector<float>> xy;
  std::vector<std::vector<std::uint8_t>> visible;
  std::vector<std::vector<std::int32_t>> bg;
  std::vector<ContrastiveSample<float>> samples;
};

Data MakeData(int d_in) {
  Data d;
  std::mt19937 rng(3);
  std::normal_distribution<float> n01;
  std::uniform_real_distribution<float> ux(0.f, kW * kStride), uy(0.f, kH * kStride);
  for (int s = 0; s < kBatch; ++s) {
    dinemo::FeatureMap<float> fm(kH, kW, d_in, kStride);
    for (std::size_t i = 0; i < fm.values().size(); ++i) fm.data()[i] = n01(rng);
    fm.Normalize();
    d.maps.push_back(std::move(fm));
    std::vector<float> xy(2 * kN);
    std::vector<std::uint8_t> vis(kN);
    for (int j = 0; j < kN; ++j) xy[2 * j] = ux(rng), xy[2 * j + 1] = uy(rng), vis[j] = (j + s) % 2;
    d.xy.push_back(std::move(xy));
    d.visible.push_back(std::move(vis));
    std::vector<std::int32_t> bg;
    for (int q = 0; q < 5; ++q) bg.push_back(static_cast<std::int32_t>(rng() % (kH * kW)));
    d.bg.push_back(std::move(bg));
  }
  for (int s = 0; s < kBatch; ++s) {
    const auto& fm = d.maps[s];
    d.samples.push_back({{fm.data(), kH, kW, fm.dim()}, kStride, d.xy[s], d.visible[s], d.bg[s]});
  }
  return d;
}

// Args: background bank size K, threads, head (0: features given at D = 128; 1: 256 -> 128 head).
void BM_TrainStepAdam(benchmark::State& state) {
  const int k = static_cast<int>(state.range(0)), head = static_cast<int>(state.range(2));
  const Data data = MakeData(head ? 256 : kD);
  auto params = ContrastiveParameters<float>::Random(kN, k, kD, head ? 256 : 0, 1);
  PartContrastiveOptions opt;
  opt.num_threads = static_cast<int>(state.range(1));
  PartContrastiveLoss<float> loss(opt);
  AdamOptimizer<float> adam(AdamOptions{1e-3});
  ContrastiveGradients<float> grads;
  for (auto _ : state) {
    const auto t = loss.Evaluate(params, data.samples, &grads);
    adam.Step(params, grads);
    benchmark::DoNotOptimize(t.loss);
  }
  state.SetItemsProcessed(state.iterations() * kBatch);
}
BENCHMARK(BM_TrainStepAdam)
    ->ArgNames({"K", "threads", "head"})
    ->Args({512, 1, 0})->Args({512, 2, 0})
    ->Args({2560, 1, 0})->Args({2560, 2, 0})
    ->Args({512, 2, 1})
    ->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// NeMo's variant: no bank gradient, momentum update of the bank, FIFO clutter queue.
void BM_TrainStepMomentum(benchmark::State& state) {
  const int k = static_cast<int>(state.range(0));
  const Data data = MakeData(kD);
  auto params = ContrastiveParameters<float>::Random(kN, k, kD, 0, 1);
  PartContrastiveOptions opt;
  opt.num_threads = static_cast<int>(state.range(1));
  opt.bank_gradients = false;
  PartContrastiveLoss<float> loss(opt);
  MomentumBankUpdate<float> momentum;
  for (auto _ : state) {
    const auto t = loss.Evaluate(params, data.samples);
    momentum.Update(params, data.samples, loss);
    benchmark::DoNotOptimize(t.loss);
  }
  state.SetItemsProcessed(state.iterations() * kBatch);
}
BENCHMARK(BM_TrainStepMomentum)
    ->ArgNames({"K", "threads"})
    ->Args({2560, 1})->Args({2560, 2})
    ->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();

// Pseudo-labels of one SynthCars image at NeMo's 256×672 crop (32×84 features, D = 128) against
// the car cuboid's template features from 12 azimuths × 3 elevations (dinemo train's defaults).
// Arg: 0 raw, 1 bidirectional (vote + re-match).
void BM_PseudoLabelImage(benchmark::State& state) {
  dinemo::synth::SynthCarOptions so;
  so.image_height = 256;
  so.image_width = 672;
  so.focal = 3000;
  const dinemo::synth::SynthCarGenerator gen(so);
  const dinemo::synth::CarModel reference = gen.ReferenceCar();
  const auto templ = dinemo::BuildCuboidTemplate(dinemo::CoverageBox(std::vector{reference.mesh}), 1000);
  dinemo::ClassicalExtractor ex;
  const dinemo::TexturedMesh reference_mesh = dinemo::synth::ToTexturedMesh(reference);
  dinemo::TexturedMeshRenderer renderer(reference_mesh);
  const auto tf = BuildTemplateFeatures(templ, DefaultTemplateViews(12), so.Camera(), ex, renderer);
  const auto sample = gen.Generate(0, dinemo::synth::OcclusionLevel::kL0);
  const auto fm = ex.Extract(dinemo::ImageViewU8{sample.rgb, so.image_height, so.image_width});
  const auto mask = dinemo::MaskToFeatureMap(sample.mask, so.image_width, so.image_height, fm.width(), fm.height());
  PseudoLabelOptions po;
  po.bidirectional = state.range(0) != 0;
  const PseudoLabeller labeller(tf, po);
  PseudoLabelWorkspace ws;
  for (auto _ : state) {
    const auto labels = labeller.Label(fm, &mask, ws);
    benchmark::DoNotOptimize(labels.positions.data());
  }
  state.counters["views"] = tf.NumViews();
  state.counters["vertices"] = static_cast<double>(tf.num_vertices);
  state.counters["D"] = static_cast<double>(tf.Dim());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PseudoLabelImage)->ArgName("bidirectional")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

std::vector<std::uint8_t> TestImage(int h, int w) {
  std::vector<std::uint8_t> px(static_cast<std::size_t>(h) * w * 3);
  std::mt19937 rng(5);
  for (auto& p : px) p = static_cast<std::uint8_t>(rng() & 0xff);
  return px;
}

// Args: height, width.
void BM_ClassicalExtractor(benchmark::State& state) {
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const auto px = TestImage(h, w);
  dinemo::ClassicalExtractor ex;
  for (auto _ : state) {
    auto fm = ex.Extract(dinemo::ImageViewU8{px, h, w});
    benchmark::DoNotOptimize(fm.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ClassicalExtractor)->Args({256, 672})->Unit(benchmark::kMillisecond);

void BM_ClassicalExtractorNaive(benchmark::State& state) {
  const int h = static_cast<int>(state.range(0)), w = static_cast<int>(state.range(1));
  const auto px = TestImage(h, w);
  for (auto _ : state) {
    auto fm = dinemo::ExtractClassicalFeaturesNaive(dinemo::ImageViewU8{px, h, w});
    benchmark::DoNotOptimize(fm.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ClassicalExtractorNaive)->Args({256, 672})->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
