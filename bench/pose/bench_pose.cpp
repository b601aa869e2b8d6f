// §7 timing goals, side by side in one run:
//  - car setting (32×84, D = 128, 1024-vertex cuboid, 144 hypotheses + refinement), per image;
//  - SD-DINO-sized features (64×64, D = 768) against one Eigen GEMM of
//    (foreground pixels × D)·(D × vertices) measured in the same run;
//  - Ceres vs NeMo's 300-step Adam from the same initialisation.
#include <benchmark/benchmark.h>

#include "dinemo/ceres.hpp"
#include "likelihood/synthetic_scene.hpp"

using namespace dinemo;

namespace {
struct Setting {
  NeuralMesh<float> nm;
  PinholeCamerad cam;
  test::SyntheticImage img;
};
Setting Make(int dim, const PinholeCamerad& cam) {
  Setting s{test::RandomNeuralMesh(dim, 8, 7), cam, {}};
  s.img = test::RenderSyntheticImage(s.nm, ViewpointToPose(Pascal3DViewpointd{1.0, 0.3, 0.1, 5.1}), cam, 0.15, 8);
  return s;
}
const Setting& Car() {
  static const Setting s = Make(128, test::CarFeatureCamera());
  return s;
}
const Setting& SdDino() {
  static const Setting s = Make(768, PinholeCamerad{375.0 * 64 / 84, 375.0 * 64 / 84, 32, 32, 64, 64});
  return s;
}

void Estimate(benchmark::State& state, const Setting& s, Optimizer opt, RefinementCost cost, int threads) {
  PoseEstimator<>::Options o;
  o.optimizer = opt;
  o.cost = cost;
  o.num_threads = threads;
  o.compute_covariance = false;
  PoseEstimator<> est(o);
  for (auto _ : state) benchmark::DoNotOptimize(est.Estimate(s.nm, s.img.features, s.cam, &s.img.mask));
}
void InitOnly(benchmark::State& state, const Setting& s) {
  PoseEstimator<>::Options o;
  o.max_iterations = 0;
  o.compute_covariance = false;
  PoseEstimator<> est(o);
  for (auto _ : state) benchmark::DoNotOptimize(est.Estimate(s.nm, s.img.features, s.cam, &s.img.mask));
}
void Raster144(benchmark::State& state, const Setting& s) {
  RasterBuffers rb;
  const auto grid = ViewpointGrid({});
  for (auto _ : state)
    for (const auto& vp : grid) Rasterize<float>(s.nm.mesh, ViewpointToPose(vp).Cast<float>(), s.cam.Cast<float>(), RasterOptions{}, rb);
}
void Gemm(benchmark::State& state, const Setting& s) {
  std::size_t fg = 0;
  for (auto m : s.img.mask) fg += m != 0;
  const Eigen::MatrixXf A = Eigen::MatrixXf::Random(static_cast<Eigen::Index>(fg), s.nm.FeatureDim());
  Eigen::MatrixXf C(A.rows(), s.nm.NumVertices());
  for (auto _ : state) {
    C.noalias() = A * s.nm.vertex_features.transpose();
    benchmark::DoNotOptimize(C.data());
  }
  state.counters["fg_pixels"] = static_cast<double>(fg);
}
}  // namespace

BENCHMARK_CAPTURE(Estimate, car_dense_ceres_1t, Car(), Optimizer::kCeres, RefinementCost::kDense, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, car_dense_ceres_2t, Car(), Optimizer::kCeres, RefinementCost::kDense, 2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, car_vertex_ceres_1t, Car(), Optimizer::kCeres, RefinementCost::kVertexFeature, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, car_adam300_1t, Car(), Optimizer::kAdam, RefinementCost::kDense, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(InitOnly, car_144_init_only, Car())->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Raster144, car_144_rasterisations, Car())->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, sddino_dense_ceres_1t, SdDino(), Optimizer::kCeres, RefinementCost::kDense, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Gemm, sddino_gemm_fg_x_vertices, SdDino())->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
