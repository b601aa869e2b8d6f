// Pose-estimation timings, side by side in one run:
//  - car setting (32×84, D = 128, 1024-vertex cuboid, 144 hypotheses + refinement), per image;
//  - SD-DINO-sized features (64×64, D = 768) against one Eigen GEMM of
//    (foreground pixels × D)·(D × vertices) measured in the same run;
//  - Ceres vs NeMo's 300-step Adam from the same initialisation (refinement time = Estimate − InitOnly);
//  - the compile-time deployment PoseEstimator<float, 128> against <float, Eigen::Dynamic>;
//  - Dot's kernels (Eigen, AVX2, AVX-512) on the feature rows of the likelihoods, D = 128 and 288,
//    and the default pipeline and Adam with each;
//  - VertexScoreFunction::Evaluate against its one-pass twin along a path of nearby poses.
#include <benchmark/benchmark.h>

#include "dinemo/ceres.hpp"
// PoseEstimator<float, 128> is not one of the library's compiled instances: instantiated here.
#include "dinemo/ceres/pose_estimator.ipp"
#include "dinemo/render/rasterizer.hpp"
#include "ceres/vertex_score_twin.hpp"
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

PoseEstimator<>::Options BaseOptions(RefinementCost cost, int threads) {
  PoseEstimator<>::Options o;
  o.cost = cost;
  o.num_threads = threads;
  o.compute_covariance = false;
  if (cost != RefinementCost::kVertexScore) o.init_scoring = InitScoring::kDense;  // the previous pipeline
  return o;
}
void Run(benchmark::State& state, const Setting& s, const PoseEstimator<>::Options& o) {
  PoseEstimator<> est(o);
  for (auto _ : state) benchmark::DoNotOptimize(est.Estimate(s.nm, s.img.features, s.cam, &s.img.mask));
}
void Estimate(benchmark::State& state, const Setting& s, Optimizer opt, RefinementCost cost, int threads) {
  auto o = BaseOptions(cost, threads);
  o.optimizer = opt;
  Run(state, s, o);
}
// The default pipeline with the grid ranked on every `stride`-th vertex (init_vertex_stride).
void EstimateStride(benchmark::State& state, const Setting& s, int stride) {
  auto o = BaseOptions(RefinementCost::kVertexScore, 1);
  o.init_vertex_stride = stride;
  Run(state, s, o);
}
// The default pipeline with the dense BFGS polish (dense_polish_iterations).
void EstimatePolish(benchmark::State& state, const Setting& s, int iterations) {
  auto o = BaseOptions(RefinementCost::kVertexScore, 1);
  o.dense_polish_iterations = iterations;
  Run(state, s, o);
}
// The default pipeline with the silhouette polish after each dense polish (silhouette_polish).
void EstimateSilhouette(benchmark::State& state, const Setting& s) {
  auto o = BaseOptions(RefinementCost::kVertexScore, 1);
  o.silhouette_polish = true;
  Run(state, s, o);
}
// The same hypotheses without refinement or polish: Estimate − InitOnly is the refinement's time.
void InitOnly(benchmark::State& state, const Setting& s, RefinementCost cost) {
  auto o = BaseOptions(cost, 1);
  o.max_iterations = 0;
  o.level_iterations = 0;
  o.dense_polish_iterations = 0;
  Run(state, s, o);
}
// Adam with the vertex-score initialisation (the Ceres run's hypotheses).
void AdamSameInit(benchmark::State& state, const Setting& s) {
  auto o = BaseOptions(RefinementCost::kVertexScore, 1);
  o.optimizer = Optimizer::kAdam;
  Run(state, s, o);
}
// The default pipeline with D fixed at compile time (features as fixed-size Eigen rows).
void EstimateFixedDim128(benchmark::State& state, const Setting& s) {
  NeuralMesh<float, 128> fixed;
  fixed.mesh = s.nm.mesh;
  fixed.vertex_features = s.nm.vertex_features;
  fixed.background_features = s.nm.background_features;
  PoseEstimator<float, 128> est(BaseOptions(RefinementCost::kVertexScore, 1));
  for (auto _ : state) benchmark::DoNotOptimize(est.Estimate(fixed, s.img.features, s.cam, &s.img.mask));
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
// The default pipeline or Adam with the likelihoods' dots on `kernel` (SetDotKernel), restored after.
void EstimateDot(benchmark::State& state, const Setting& s, Optimizer opt, DotKernel kernel) {
  if (!DotKernelAvailable(kernel)) {
    state.SkipWithError("this CPU cannot run the kernel");
    return;
  }
  const DotKernel before = ActiveDotKernel();
  SetDotKernel(kernel);
  auto o = BaseOptions(RefinementCost::kVertexScore, 1);
  o.optimizer = opt;
  Run(state, s, o);
  SetDotKernel(before);
}
// One pixel's feature row against each of 1024 vertex rows (the per-pixel and per-vertex dots of
// the likelihoods), with kernel `kernel`; per dot.
void DotRows(benchmark::State& state) {
  const auto kernel = static_cast<DotKernel>(state.range(0));
  const auto D = static_cast<std::ptrdiff_t>(state.range(1));
  if (!DotKernelAvailable(kernel)) {
    state.SkipWithError("this CPU cannot run the kernel");
    return;
  }
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> C = Eigen::MatrixXf::Random(1024, D);
  const Eigen::VectorXf f = Eigen::VectorXf::Random(D);
  float sum = 0.0f;
  for (auto _ : state) {
    for (Eigen::Index j = 0; j < C.rows(); ++j) sum += DotWith(kernel, f.data(), C.row(j).data(), D);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * C.rows());
  state.SetLabel(std::string(ToString(kernel)));
}
// The vertex score's f and gradient on the car's finest level (mask given) at 16 poses stepping
// away from the truth by 0.1° and 0.2 % of the distance per step, as a line search does, from an
// empty memo: arg 0 the one-pass twin (tests/ceres/vertex_score_twin.hpp), 1 VertexScoreFunction;
// per 16.
void VertexScoreEvaluate(benchmark::State& state) {
  const Setting& s = Car();
  LikelihoodImage image;
  image.Prepare<Eigen::Dynamic>(s.img.features.View(), s.nm.background_features, {LikelihoodVariant::kDinemo, 1.0},
                                &s.img.mask);
  VertexGainPyramid pyramid;
  pyramid.Build(image, s.cam, 1);
  VertexGeometry geometry;
  geometry.Compute(s.nm.mesh);
  ceres_pose::VertexScoreState vs;
  vs.level = &pyramid.level(0);
  vs.geometry = &geometry;
  vs.features = s.nm.vertex_features.data();
  const Pascal3DViewpointd truth{1.0, 0.3, 0.1, 5.1};
  vs.UpdateWeights(ViewpointToPose(truth));
  const ceres_pose::PoseChart chart(PoseParameterization::kPascal3D);
  const ceres_pose::VertexScoreFunction fn(chart, &vs);
  std::vector<std::array<double, 4>> path;
  for (int k = 0; k < 16; ++k) {
    const double step = 0.1 * k * std::numbers::pi / 180.0;
    std::array<double, 4> x{};
    chart.FromPose(ViewpointToPose(Pascal3DViewpointd{truth.azimuth + step, truth.elevation - step,
                                                      truth.theta + step, truth.distance * (1.0 + 0.002 * k)}),
                   x.data(), nullptr);
    path.push_back(x);
  }
  const bool twin = state.range(0) == 0;
  std::array<double, 4> gradient{};
  double f = 0.0, sum = 0.0;
  for (auto _ : state) {
    vs.ClearCorners();  // as at the start of each level's solve
    for (const auto& x : path) {
      if (twin)
        f = test::VertexScoreFunctionTwin(chart, vs, x.data(), gradient.data());
      else
        fn.Evaluate(x.data(), &f, gradient.data());
      sum += f + gradient[0];
    }
    benchmark::DoNotOptimize(sum);
  }
  state.SetLabel(twin ? "one-pass twin" : "VertexScoreFunction");
}
}  // namespace

BENCHMARK(VertexScoreEvaluate)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(DotRows)->ArgsProduct({{0, 1, 2}, {128, 288}})->ArgNames({"kernel", "D"})->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(EstimateDot, car_default_1t_dot_eigen, Car(), Optimizer::kCeres, DotKernel::kEigen)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateDot, car_default_1t_dot_avx2, Car(), Optimizer::kCeres, DotKernel::kAvx2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateDot, car_default_1t_dot_avx512, Car(), Optimizer::kCeres, DotKernel::kAvx512)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateDot, car_adam300_dot_eigen, Car(), Optimizer::kAdam, DotKernel::kEigen)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateDot, car_adam300_dot_avx2, Car(), Optimizer::kAdam, DotKernel::kAvx2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateDot, car_adam300_dot_avx512, Car(), Optimizer::kAdam, DotKernel::kAvx512)->Unit(benchmark::kMillisecond);
// Default pipeline: vertex-score grid ranking + coarse-to-fine vertex-score Ceres refinement.
BENCHMARK_CAPTURE(Estimate, car_default_1t, Car(), Optimizer::kCeres, RefinementCost::kVertexScore, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateFixedDim128, car_default_1t_dim128, Car())->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, car_default_2t, Car(), Optimizer::kCeres, RefinementCost::kVertexScore, 2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateStride, car_init_stride2_1t, Car(), 2)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimatePolish, car_polish0_1t, Car(), 0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimatePolish, car_polish5_1t, Car(), 5)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(EstimateSilhouette, car_silhouette_1t, Car())->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(InitOnly, car_default_init_only, Car(), RefinementCost::kVertexScore)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(AdamSameInit, car_adam300_same_init, Car())->Unit(benchmark::kMillisecond);
// The previous pipeline (rasterise all 144 hypotheses, dense / featuremetric refinement).
BENCHMARK_CAPTURE(Estimate, car_dense_ceres_1t, Car(), Optimizer::kCeres, RefinementCost::kDense, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, car_vertex_feature_ceres_1t, Car(), Optimizer::kCeres, RefinementCost::kVertexFeature, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(InitOnly, car_144_dense_init_only, Car(), RefinementCost::kDense)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Raster144, car_144_rasterisations, Car())->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Estimate, sddino_default_1t, SdDino(), Optimizer::kCeres, RefinementCost::kVertexScore, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Gemm, sddino_gemm_fg_x_vertices, SdDino())->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
