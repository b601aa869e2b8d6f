// Ceres refinement: every cost function passes ceres::GradientChecker (both parameterisations),
// the analytic vertex cost equals its autodiff twin, and PoseEstimator recovers seeded poses.
#include <ceres/autodiff_cost_function.h>
#include <ceres/gradient_checker.h>
#include <ceres/iteration_callback.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
// glog (through Ceres) defines CHECK; Catch's must win, so Ceres comes first.
#undef CHECK
#include <catch2/catch.hpp>

#include <numeric>

#include <algorithm>
#include <memory>
#include <numbers>
#include <random>

#include "../likelihood/synthetic_scene.hpp"
#include "autodiff_twins.hpp"
#include "vertex_score_twin.hpp"
#include "dinemo/ceres.hpp"
#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/dense_polish.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_loss_gradient.hpp"
#include "dinemo/likelihood/pose_loss.hpp"
#include "dinemo/core/rotation_metrics.hpp"
#include "dinemo/synth/feature_dataset.hpp"

using namespace dinemo;
using namespace dinemo::ceres_pose;

namespace {
constexpr double kDeg = std::numbers::pi / 180.0;

struct Fixture {
  NeuralMesh<float> nm = test::RandomNeuralMesh(16, 6, 31);
  PinholeCamerad cam = test::CarFeatureCamera();
  Pascal3DViewpointd truth{1.1, 0.25, -0.15, 5.0};
  test::SyntheticImage img = test::RenderSyntheticImage(nm, ViewpointToPose(truth), cam, 0.1, 32);
  // Evaluation pose a few degrees off the truth.
  Rigid3d T_eval = ViewpointToPose(Pascal3DViewpointd{1.1 + 3 * kDeg, 0.25 - 2 * kDeg, -0.15 + 2 * kDeg, 5.2});
};

/// The exact loss L of simulated scene `s` with its mask, as the estimator scores it, beside the
/// prepared image it reads (so neither copied nor moved).
struct SceneLoss {
  SceneLoss(const synth::SynthFeatureGenerator& gen, const synth::SynthFeatureOptions& so,
            const synth::FeatureSample& s, const LikelihoodOptions& likelihood)
      : image([&] {
          LikelihoodImage prepared;
          prepared.Prepare<Eigen::Dynamic>(s.features.View(), gen.neural_mesh().background_features, likelihood,
                                           &s.mask);
          return prepared;
        }()),
        loss(gen.neural_mesh(), image, so.FeatureCamera()) {}
  SceneLoss(const SceneLoss&) = delete;
  SceneLoss& operator=(const SceneLoss&) = delete;
  LikelihoodImage image;
  PoseLoss<> loss;
};

template <typename Param>
PoseChart ChartOf() {
  return PoseChart(std::is_same_v<Param, Se3Parameterization> ? PoseParameterization::kSe3
                                                             : PoseParameterization::kPascal3D);
}

template <typename Param>
void ParamsOf(const Rigid3d& T, std::array<double, 4>& b0, std::array<double, 3>& b1) {
  Param::FromPose(T, b0.data(), b1.data());
}

template <typename Param>
bool Check(const ceres::CostFunction& cost, double* const* blocks, double tol, std::string* log) {
  std::vector<std::unique_ptr<ceres::Manifold>> owned;
  std::vector<const ceres::Manifold*> manifolds;
  for (int b = 0; b < Param::kNumBlocks; ++b) {
    owned.emplace_back(Param::NewManifold(b));
    manifolds.push_back(owned.back().get());
  }
  // GradientChecker uses Ridders' method, whose default first step (1% of the parameter) crosses
  // the kinks of bilinear sampling (grid lines through pixel centres); start much smaller.
  ceres::NumericDiffOptions nd;
  nd.ridders_relative_initial_step_size = 1e-5;
  ceres::GradientChecker checker(&cost, &manifolds, nd);
#if DINEMO_SANITIZED_WITH_PREBUILT_CERES
  // Debian's libceres.a is not instrumented, and a ProbeResults built here and filled there trips
  // AddressSanitizer in its destructor; let the library own the results (pass/fail stays checked).
  *log = "(details not collected in the sanitizer build)";
  return checker.Probe(blocks, tol, nullptr);
#else
  ceres::GradientChecker::ProbeResults results;
  const bool ok = checker.Probe(blocks, tol, &results);
  if (!ok) *log = results.error_log;
  return ok;
#endif
}
}  // namespace

TEMPLATE_TEST_CASE("closed-form pose Jacobian equals its Jet twin", "[ceres][cost]", Pascal3DParameterization,
                   Se3Parameterization) {
  using Param = TestType;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-3.0, 3.0), unit(-1.0, 1.0), dist(2.0, 12.0);
  for (int trial = 0; trial < 50; ++trial) {
    std::array<double, 4> b0;
    std::array<double, 3> b1{unit(rng), unit(rng), dist(rng)};
    if constexpr (std::is_same_v<Param, Pascal3DParameterization>)
      b0 = {angle(rng), 0.5 * angle(rng), angle(rng), dist(rng)};
    else  // off the unit sphere too: Pose's formula is the rotation of q/|q| for any q ≠ 0
      b0 = {unit(rng), unit(rng), unit(rng), 0.5 + unit(rng) * unit(rng)};
    const double* blocks[2] = {b0.data(), b1.data()};
    Eigen::Matrix3d Ra, Rj;
    Eigen::Vector3d ta, tj;
    Eigen::Matrix<double, 12, Param::kNumParams> Ja, Jj;
    Param::PoseAndJacobian(blocks, Ra, ta, Ja);
    JetPoseAndJacobian<Param>(blocks, Rj, tj, Jj);
    INFO("trial " << trial);
    CHECK((Ra - Rj).norm() < 1e-14);
    CHECK((ta - tj).norm() < 1e-12);
    CHECK((Ja - Jj).norm() < 1e-12 * (1.0 + Jj.norm()));
    // The run-time chart forwards to the same formulas.
    const PoseChart chart = ChartOf<Param>();
    PoseLinearization lin;
    lin.Compute(chart, blocks);
    CHECK(lin.n == Param::kNumParams);
    CHECK(lin.R == Ra);
    CHECK(lin.J == Ja);
    CHECK(lin.Matches(chart, blocks));
    CHECK(chart.ToPose(blocks).RotationMatrix().isApprox(Ra, 1e-12));
  }
}

TEST_CASE("QuaternionTranslationManifold equals Ceres' product manifold", "[ceres][cost]") {
  const QuaternionTranslationManifold mine;
  const ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>> ref;
  REQUIRE(mine.AmbientSize() == ref.AmbientSize());
  REQUIRE(mine.TangentSize() == ref.TangentSize());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    std::array<double, 7> x, y, a, b;
    std::array<double, 6> d, ma, mb;
    std::array<double, 42> ja, jb;
    Eigen::Map<Eigen::Quaterniond>(x.data()) = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
    Eigen::Map<Eigen::Quaterniond>(y.data()) = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
    for (int k = 4; k < 7; ++k) x[k] = 5 * u(rng), y[k] = 5 * u(rng);
    for (double& v : d) v = 0.3 * u(rng);
    REQUIRE(mine.Plus(x.data(), d.data(), a.data()));
    REQUIRE(ref.Plus(x.data(), d.data(), b.data()));
    CHECK(a == b);
    REQUIRE(mine.PlusJacobian(x.data(), ja.data()));
    REQUIRE(ref.PlusJacobian(x.data(), jb.data()));
    CHECK(ja == jb);
    REQUIRE(mine.Minus(y.data(), x.data(), ma.data()));
    REQUIRE(ref.Minus(y.data(), x.data(), mb.data()));
    CHECK(ma == mb);
    REQUIRE(mine.MinusJacobian(x.data(), ja.data()));
    REQUIRE(ref.MinusJacobian(x.data(), jb.data()));
    CHECK(ja == jb);
  }
}

TEMPLATE_TEST_CASE("vertex featuremetric cost passes GradientChecker and equals autodiff", "[ceres][cost]",
                   Pascal3DParameterization, Se3Parameterization) {
  using Param = TestType;
  Fixture fx;
  BilinearSampler<float> sampler(fx.img.features);
  std::array<double, 4> b0;
  std::array<double, 3> b1;
  ParamsOf<Param>(fx.T_eval, b0, b1);
  double* blocks[2] = {b0.data(), b1.data()};
  const std::uint8_t visible = 1;
  const int D = static_cast<int>(fx.nm.FeatureDim());
  int checked = 0;
  for (Eigen::Index i = 0; i < fx.nm.NumVertices(); i += 41) {
    const Eigen::Vector3d X = fx.nm.mesh.Vertex(i).cast<double>();
    const float* f = fx.nm.vertex_features.row(i).data();
    // Bilinear sampling is C⁰ across grid lines through pixel centres: skip projections so close
    // to one that the finite differences straddle it.
    const Eigen::Vector2d uv = fx.cam.Project<double>(fx.T_eval * X) - Eigen::Vector2d(0.5, 0.5);
    if ((uv - uv.array().round().matrix()).cwiseAbs().minCoeff() < 0.02) continue;
    VertexFeatureCost analytic(ChartOf<Param>(), &sampler, fx.cam, X, f, &visible, 1.0);
    std::string log;
    const bool ok = Check<Param>(analytic, blocks, 1e-5, &log);
    INFO(log);
    CHECK(ok);
    // Autodiff twin: same residuals and Jacobians.
    auto* functor = new VertexFeatureFunctor<Param>{&sampler, fx.cam, X, f, &visible, 1.0, {}};
    std::unique_ptr<ceres::CostFunction> ad;
    if constexpr (Param::kNumBlocks == 1)
      ad.reset(new ceres::AutoDiffCostFunction<VertexFeatureFunctor<Param>, ceres::DYNAMIC, 4>(functor, D));
    else
      ad.reset(new ceres::AutoDiffCostFunction<VertexFeatureFunctor<Param>, ceres::DYNAMIC, 4, 3>(functor, D));
    std::vector<double> ra(D), rb(D), ja0(D * 4), ja1(D * 3), jb0(D * 4), jb1(D * 3);
    double* ja[2] = {ja0.data(), ja1.data()};
    double* jb[2] = {jb0.data(), jb1.data()};
    REQUIRE(analytic.Evaluate(blocks, ra.data(), ja));
    REQUIRE(ad->Evaluate(blocks, rb.data(), jb));
    for (int k = 0; k < D; ++k) CHECK(ra[k] == Approx(rb[k]).margin(1e-12));
    for (int k = 0; k < D * 4; ++k) CHECK(ja0[k] == Approx(jb0[k]).margin(1e-9));
    if (Param::kNumBlocks == 2)
      for (int k = 0; k < D * 3; ++k) CHECK(ja1[k] == Approx(jb1[k]).margin(1e-9));
    ++checked;
  }
  CHECK(checked > 20);
  // Invisible vertex: zero residual, zero Jacobian.
  const std::uint8_t hidden = 0;
  VertexFeatureCost off(ChartOf<Param>(), &sampler, fx.cam, fx.nm.mesh.Vertex(0).cast<double>(),
                               fx.nm.vertex_features.row(0).data(), &hidden, 1.0);
  std::vector<double> r(D), j0(D * 4, 1.0), j1(D * 3, 1.0);
  double* j[2] = {j0.data(), j1.data()};
  off.Evaluate(blocks, r.data(), j);
  CHECK(Eigen::Map<Eigen::VectorXd>(r.data(), D).norm() == 0.0);
  CHECK(Eigen::Map<Eigen::VectorXd>(j0.data(), D * 4).norm() == 0.0);
}

TEMPLATE_TEST_CASE("dense render-and-compare cost passes GradientChecker", "[ceres][cost]",
                   Pascal3DParameterization, Se3Parameterization) {
  using Param = TestType;
  Fixture fx;
  RasterBuffers raster;
  Rasterize<float>(fx.nm.mesh, fx.T_eval.Cast<float>(), fx.cam.Cast<float>(), RasterOptions{}, raster);
  std::array<double, 4> b0;
  std::array<double, 3> b1;
  ParamsOf<Param>(fx.T_eval, b0, b1);
  double* blocks[2] = {b0.data(), b1.data()};
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    LikelihoodImage image;
    image.Prepare<Eigen::Dynamic>(fx.img.features.View(), fx.nm.background_features, {variant, 1.0}, &fx.img.mask);
    DenseState state{&image, &raster};
    int active = 0;
    for (int p = 0; p < static_cast<int>(raster.face_id.size()); p += 7) {
      if (raster.face_id[static_cast<std::size_t>(p)] < 0) continue;
      DenseCost<> cost(ChartOf<Param>(), &state, &fx.nm, fx.cam, p, 1.0);
      double r;
      std::array<double, 4> j0{};
      std::array<double, 3> j1{};
      double* j[2] = {j0.data(), j1.data()};
      cost.Evaluate(blocks, &r, j);
      if (Eigen::Map<Eigen::Vector4d>(j0.data()).norm() == 0.0) continue;  // relu inactive
      ++active;
      std::string log;
      const bool ok = Check<Param>(cost, blocks, 1e-5, &log);
      INFO(log);
      CHECK(ok);
    }
    CHECK(active > 20);
  }
}

TEMPLATE_TEST_CASE("vertex-score cost passes GradientChecker; its FirstOrderFunction gives ½|r|² and Jᵀr",
                   "[ceres][cost]", Pascal3DParameterization,
                   Se3Parameterization) {
  using Param = TestType;
  Fixture fx;
  std::array<double, 4> b0;
  std::array<double, 3> b1;
  ParamsOf<Param>(fx.T_eval, b0, b1);
  double* blocks[2] = {b0.data(), b1.data()};
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    LikelihoodImage image;
    image.Prepare<Eigen::Dynamic>(fx.img.features.View(), fx.nm.background_features, {variant, 1.0},
                                  variant == LikelihoodVariant::kDinemo ? &fx.img.mask : nullptr);
    VertexGainPyramid pyr;
    pyr.Build(image, fx.cam, 3);
    VertexGeometry geo;
    geo.Compute(fx.nm.mesh);
    for (int l = 0; l < pyr.NumLevels(); ++l) {
      VertexScoreState state;
      state.level = &pyr.level(l);
      state.geometry = &geo;
      state.features = fx.nm.vertex_features.data();
      const int scored = state.UpdateWeights(fx.T_eval);
      CHECK(scored > 100);
      // Bilinear sampling is C⁰ on grid lines through pixel centres: unweight vertices whose
      // projection lies so close to one that the finite differences straddle it.
      const auto& cam = state.level->camera;
      int kept = 0;
      for (Eigen::Index i = 0; i < geo.size(); ++i) {
        const Eigen::Vector2d uv = cam.Project<double>(fx.T_eval * Eigen::Vector3d(geo.X.row(i).transpose())) -
                                   Eigen::Vector2d(0.5, 0.5);
        if ((uv - uv.array().round().matrix()).cwiseAbs().minCoeff() < 0.02)
          state.sqrt_weight[static_cast<std::size_t>(i)] = 0.0;
        kept += state.sqrt_weight[static_cast<std::size_t>(i)] > 0;
      }
      CHECK(kept > 50);
      VertexScoreCost cost(ChartOf<Param>(), &state);
      CHECK(cost.num_residuals() == static_cast<int>(geo.size()));
      std::string log;
      const bool ok = Check<Param>(cost, blocks, 1e-5, &log);
      INFO("level " << l << ": " << log);
      CHECK(ok);
      // ½|r|² = ½Σ w (K − g)² with g from the naive per-vertex sampler.
      std::vector<double> r(geo.size());
      REQUIRE(cost.Evaluate(blocks, r.data(), nullptr));
      double ref = 0;
      const Eigen::Matrix3d R = fx.T_eval.RotationMatrix();
      for (Eigen::Index i = 0; i < geo.size(); ++i) {
        const double sw = state.sqrt_weight[static_cast<std::size_t>(i)];
        if (sw == 0) continue;
        const Eigen::Vector2d uv = cam.Project<double>(R * geo.X.row(i).transpose() + fx.T_eval.translation());
        const double g = SampleGain(*state.level, fx.nm.vertex_features.row(i).data(), uv.x(), uv.y(), nullptr, nullptr);
        ref += sw * sw * (state.offset - g) * (state.offset - g);
      }
      CHECK(Eigen::Map<Eigen::VectorXd>(r.data(), static_cast<Eigen::Index>(r.size())).squaredNorm() ==
            Approx(ref).epsilon(1e-9));

      // VertexScoreFunction (BFGS without a Problem): f = ½|r|², ∇f = Jᵀr of the checked cost,
      // and ∇f against central differences of f.
      constexpr int n = Param::kNumParams;
      std::array<double, n> x{};
      std::copy_n(b0.begin(), Param::kBlockSizes[0], x.begin());
      std::copy_n(b1.begin(), Param::kBlockSizes[1], x.begin() + Param::kBlockSizes[0]);
      const VertexScoreFunction fn(ChartOf<Param>(), &state);
      REQUIRE(fn.NumParameters() == n);
      double f = 0.0;
      std::array<double, n> grad{};
      REQUIRE(fn.Evaluate(x.data(), &f, grad.data()));
      CHECK(f == Approx(0.5 * ref).epsilon(1e-9));
      // Its passes (projections, gains, sums) give the one-pass twin's f and ∇f bit for bit.
      std::array<double, n> twin_grad{};
      CHECK(test::VertexScoreFunctionTwin(ChartOf<Param>(), state, x.data(), twin_grad.data()) == f);
      CHECK(twin_grad == grad);
      const auto N = static_cast<Eigen::Index>(geo.size());
      Eigen::Matrix<double, Eigen::Dynamic, n, Eigen::RowMajor> Jfull(N, n);
      Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> J0(N, 4);
      Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> J1(N, 3);
      double* jac[2] = {J0.data(), J1.data()};
      REQUIRE(cost.Evaluate(blocks, r.data(), jac));
      Jfull.leftCols(Param::kBlockSizes[0]) = J0.leftCols(Param::kBlockSizes[0]);
      if constexpr (Param::kNumBlocks == 2) Jfull.rightCols(3) = J1;
      const Eigen::Matrix<double, n, 1> jtr = Jfull.transpose() * Eigen::Map<const Eigen::VectorXd>(r.data(), N);
      const double scale = jtr.cwiseAbs().maxCoeff();
      REQUIRE(scale > 0.0);
      for (int k = 0; k < n; ++k) {
        INFO("level " << l << ", parameter " << k);
        CHECK(grad[static_cast<std::size_t>(k)] == Approx(jtr[k]).margin(1e-9 * scale));
        const double h = 1e-6;
        std::array<double, n> xp = x, xm = x;
        xp[static_cast<std::size_t>(k)] += h;
        xm[static_cast<std::size_t>(k)] -= h;
        double fp = 0.0, fm = 0.0;
        REQUIRE(fn.Evaluate(xp.data(), &fp, nullptr));
        REQUIRE(fn.Evaluate(xm.data(), &fm, nullptr));
        CHECK(grad[static_cast<std::size_t>(k)] == Approx((fp - fm) / (2 * h)).margin(1e-5 * scale));
      }
    }
  }
}

// The corner memo: along a path of nearby poses, one state (memo kept) gives the residuals and
// Jacobians of fresh states (memo empty) bit for bit; a level changed in place is seen only after
// UpdateWeights, which clears the memo (the documented contract).
TEST_CASE("vertex-score cost reuses its corner gains exactly and forgets them on UpdateWeights", "[ceres][cost]") {
  using Param = Pascal3DParameterization;
  Fixture fx;
  LikelihoodImage image;
  image.Prepare<Eigen::Dynamic>(fx.img.features.View(), fx.nm.background_features, {LikelihoodVariant::kDinemo, 1.0},
                                &fx.img.mask);
  VertexGainPyramid pyr;
  pyr.Build(image, fx.cam, 1);
  VertexGeometry geo;
  geo.Compute(fx.nm.mesh);
  const auto make_state = [&] {
    VertexScoreState st;
    st.level = &pyr.level(0);
    st.geometry = &geo;
    st.features = fx.nm.vertex_features.data();
    st.UpdateWeights(fx.T_eval);
    return st;
  };
  VertexScoreState kept = make_state();
  const std::vector<double> sqrt_weight = kept.sqrt_weight;
  VertexScoreCost kept_cost(ChartOf<Param>(), &kept);
  const auto N = static_cast<std::size_t>(geo.size());
  std::array<double, 4> b0;
  std::array<double, 3> b1;
  ParamsOf<Param>(fx.T_eval, b0, b1);
  double* blocks[1] = {b0.data()};
  std::vector<double> r(N), r_ref(N), j(4 * N), j_ref(4 * N);
  double* jac[1] = {j.data()};
  double* jac_ref[1] = {j_ref.data()};
  for (int step = 0; step < 12; ++step) {
    b0[0] += 0.004;  // azimuth: a fraction of a pixel per step, some vertices change cells
    b0[3] -= 0.003;
    VertexScoreState fresh = make_state();
    fresh.sqrt_weight = sqrt_weight;
    VertexScoreCost fresh_cost(ChartOf<Param>(), &fresh);
    REQUIRE(kept_cost.Evaluate(blocks, r.data(), jac));
    REQUIRE(fresh_cost.Evaluate(blocks, r_ref.data(), jac_ref));
    CHECK(r == r_ref);
    CHECK(j == j_ref);
  }
  // Change the level in place: the memo still answers with the old gains...
  REQUIRE(kept_cost.Evaluate(blocks, r_ref.data(), nullptr));
  GainLevel& level0 = const_cast<GainLevel&>(pyr.level(0));
  for (float& m : level0.b) m += 0.25f;
  REQUIRE(kept_cost.Evaluate(blocks, r.data(), nullptr));
  CHECK(r == r_ref);
  // ...until UpdateWeights clears it: every scored vertex loses 0.25 of gain.
  kept.UpdateWeights(fx.T_eval);
  kept.sqrt_weight = sqrt_weight;
  REQUIRE(kept_cost.Evaluate(blocks, r.data(), nullptr));
  int changed = 0;
  for (std::size_t i = 0; i < N; ++i)
    if (sqrt_weight[i] > 0) {
      CHECK(r[i] == Approx(r_ref[i] + 0.25 * sqrt_weight[i]).epsilon(1e-6));
      ++changed;
    }
  CHECK(changed > 100);
}

TEST_CASE("Options::Check rejects bad options", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.num_refine = 0;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  o = {};
  o.adam.beta1 = 1.0;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  o = {};
  o.likelihood.kappa = -1;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
}

TEST_CASE("vertex-score pyramid keeps its coarsest level at least min_level_size on the short side",
          "[ceres][estimator]") {
  PoseEstimator<>::Options o;  // pyramid_levels 3, min_level_size 8
  const PoseEstimator<> est(o);
  CHECK(est.PyramidLevelsFor(PinholeCamerad{100, 100, 42, 16, 84, 32}) == 3);  // 32 → 16 → 8
  CHECK(est.PyramidLevelsFor(PinholeCamerad{100, 100, 21, 8, 42, 16}) == 2);   // 16 → 8 (→ 4 dropped)
  CHECK(est.PyramidLevelsFor(PinholeCamerad{100, 100, 4, 4, 8, 8}) == 1);
  o.min_level_size = 0;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
}

TEST_CASE("Adam with the default (vertex-score) cost reports the vertex-score covariance", "[ceres][estimator]") {
  // Regression: the covariance used to build the vertex-feature problem without its visibility.
  PoseEstimator<>::Options o;
  o.optimizer = Optimizer::kAdam;
  o.adam.steps = 20;
  PoseEstimator<> est(o);
  Fixture fx;
  const PoseEstimate e = est.Estimate(fx.nm, fx.img.features, fx.cam, &fx.img.mask);
  CHECK(std::isfinite(e.score));
  CHECK(e.iterations == 20);
  CHECK((e.covariance.array() >= 0).all());  // finite and non-negative (NaN fails)
}

namespace {
// Rotation errors (degrees) of the estimator on `n` seeded images at random PASCAL3D+-like poses.
std::vector<double> RunEstimator(PoseEstimator<>& est, int n, bool with_mask, unsigned seed,
                                 std::vector<PoseEstimate>* estimates = nullptr) {
  const auto nm = test::RandomNeuralMesh(24, 8, seed);
  const auto cam = test::CarFeatureCamera();
  std::mt19937 rng(seed + 100);
  std::uniform_real_distribution<double> az(0, 2 * std::numbers::pi), el(-5 * kDeg, 40 * kDeg),
      th(-15 * kDeg, 15 * kDeg), dist(4.6, 5.4);
  std::vector<double> errors;
  for (int i = 0; i < n; ++i) {
    const Pascal3DViewpointd vp{az(rng), el(rng), th(rng), dist(rng)};
    const auto img = test::RenderSyntheticImage(nm, ViewpointToPose(vp), cam, 0.15, seed + 7 * i);
    const PoseEstimate e = est.Estimate(nm, img.features, cam, with_mask ? &img.mask : nullptr);
    errors.push_back(GeodesicError(ViewpointRotation(vp), ViewpointRotation(e.viewpoint)) / kDeg);
    if (estimates) estimates->push_back(e);
  }
  return errors;
}
}  // namespace

TEST_CASE("PoseEstimator recovers seeded poses (dense cost, both likelihoods)", "[ceres][estimator]") {
  for (const auto variant : {LikelihoodVariant::kDinemo, LikelihoodVariant::kNemo}) {
    PoseEstimator<>::Options o;
    o.likelihood.variant = variant;
    // The dense pipeline as named: dense grid scoring and dense refinement (the defaults are
    // the vertex-score pipeline, tested on the simulated benchmark below).
    o.cost = RefinementCost::kDense;
    o.init_scoring = InitScoring::kDense;
    PoseEstimator<> est(o);
    std::vector<PoseEstimate> estimates;
    const auto errors = RunEstimator(est, 6, true, 41, &estimates);
    // Thresholds measured on this seeded set (the grid alone leaves ~12° on average); see
    // docs/benchmarks.md for the state of refinement accuracy.
    auto sorted = errors;
    std::sort(sorted.begin(), sorted.end());
    INFO("variant " << static_cast<int>(variant) << " errors: " << Catch::Detail::stringify(errors));
    CHECK(sorted[sorted.size() / 2] < 15.0);
    CHECK(sorted.front() < 10.0);
    for (const auto& e : estimates) {
      CHECK(e.iterations > 0);
      CHECK(std::isfinite(e.score));
      CHECK((e.covariance.array() >= 0).all());
    }
  }
}

TEST_CASE("PoseEstimator: vertex cost, SE(3), robust loss and Adam agree", "[ceres][estimator]") {
  struct Case { const char* name; PoseEstimator<>::Options o; };
  std::vector<Case> cases;
  PoseEstimator<>::Options dense;  // these variants start from the dense grid scoring
  dense.cost = RefinementCost::kDense;
  dense.init_scoring = InitScoring::kDense;
  {
    PoseEstimator<>::Options o = dense;
    o.cost = RefinementCost::kVertexFeature;
    cases.push_back({"vertex", o});
    o.parameterization = PoseParameterization::kSe3;
    cases.push_back({"vertex-se3", o});
  }
  {
    PoseEstimator<>::Options o = dense;
    o.parameterization = PoseParameterization::kSe3;
    o.robust_loss = RobustLoss::kCauchy;
    cases.push_back({"dense-se3-cauchy", o});
    PoseEstimator<>::Options a = dense;
    a.optimizer = Optimizer::kAdam;
    a.compute_covariance = false;
    cases.push_back({"adam", a});
  }
  for (auto& c : cases) {
    PoseEstimator<> est(c.o);
    const auto errors = RunEstimator(est, 4, true, 51);
    auto sorted = errors;
    std::sort(sorted.begin(), sorted.end());
    INFO(c.name << " errors: " << Catch::Detail::stringify(errors));
    CHECK(sorted.front() < 10.0);
    CHECK(sorted.back() < 40.0);  // no front/back flip
  }
}

namespace {
// Rotation errors (degrees) on scenes of the simulated benchmark (synth/feature_dataset.hpp:
// noise σ = 0.5, clutter, distractors, shape variation; DINeMo likelihood).
std::vector<double> RunSynth(const PoseEstimator<>::Options& o, synth::OcclusionLevel level, int n, bool with_mask,
                             std::vector<double>* losses = nullptr) {
  synth::SynthFeatureOptions so;
  so.seed = 11;
  const synth::SynthFeatureGenerator gen(so);
  PoseEstimator<> est(o);
  std::vector<double> errors;
  for (int i = 0; i < n; ++i) {
    const auto s = gen.Generate(i, level);
    const PoseEstimate e = est.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), with_mask ? &s.mask : nullptr);
    errors.push_back(GeodesicError(ViewpointRotation(s.record.viewpoint), ViewpointRotation(e.viewpoint)) / kDeg);
    if (losses) losses->push_back(e.loss);
  }
  return errors;
}
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double FractionBelow(const std::vector<double>& v, double deg) {
  return static_cast<double>(std::count_if(v.begin(), v.end(), [&](double e) { return e < deg; })) /
         static_cast<double>(v.size());
}
}  // namespace

TEST_CASE("PoseEstimator on the simulated benchmark: L0 within a few degrees, L2 mostly within 30", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  const auto l0 = RunSynth(o, synth::OcclusionLevel::kL0, 12, true);
  INFO("L0 errors " << Catch::Detail::stringify(l0));
  CHECK(Median(l0) < 3.5);
  CHECK(FractionBelow(l0, 10.0) >= 11.0 / 12.0);
  const auto l2 = RunSynth(o, synth::OcclusionLevel::kL2, 8, true);
  INFO("L2 errors " << Catch::Detail::stringify(l2));
  CHECK(FractionBelow(l2, 30.0) >= 6.0 / 8.0);
  // The previous pipeline (dense grid scoring and dense refinement) stays near the grid's spacing.
  PoseEstimator<>::Options dense = o;
  dense.cost = RefinementCost::kDense;
  dense.init_scoring = InitScoring::kDense;
  dense.num_refine = 1;
  const auto d0 = RunSynth(dense, synth::OcclusionLevel::kL0, 6, true);
  INFO("dense L0 errors " << Catch::Detail::stringify(d0));
  CHECK(Median(d0) > Median(l0));
}

TEST_CASE("BFGS converges where LM stops short on the vertex score under occlusion", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.dense_polish_iterations = 0;  // the vertex-score stage alone
  o.vertex_score_minimizer = VertexScoreMinimizer::kLevenbergMarquardt;
  std::vector<double> loss_lm, loss_bfgs;
  const auto e_lm = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss_lm);
  o.vertex_score_minimizer = VertexScoreMinimizer::kBfgs;
  const auto e_bfgs = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss_bfgs);
  INFO("L3 errors LM " << Catch::Detail::stringify(e_lm) << ", BFGS " << Catch::Detail::stringify(e_bfgs));
  // Same hypotheses and iteration budget; BFGS ends at a lower dense loss and nearer the truth.
  CHECK(std::accumulate(loss_bfgs.begin(), loss_bfgs.end(), 0.0) < std::accumulate(loss_lm.begin(), loss_lm.end(), 0.0));
  CHECK(Median(e_bfgs) < Median(e_lm));
  CHECK(FractionBelow(e_bfgs, 10.0) >= FractionBelow(e_lm, 10.0));
}

TEST_CASE("without a mask the clamped gain keeps the occluded poses that the linear gain loses", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.dense_polish_iterations = 0;  // the vertex-score stage alone
  o.likelihood.variant = LikelihoodVariant::kDinemo;
  o.clamp_unmasked_gain = false;
  const auto e_lin = RunSynth(o, synth::OcclusionLevel::kL2, 8, false);
  o.clamp_unmasked_gain = true;
  const auto e_clamp = RunSynth(o, synth::OcclusionLevel::kL2, 8, false);
  INFO("L2 without a mask: linear " << Catch::Detail::stringify(e_lin) << ", clamped " << Catch::Detail::stringify(e_clamp));
  CHECK(FractionBelow(e_clamp, 10.0) >= 7.0 / 8.0);
  CHECK(FractionBelow(e_lin, 10.0) <= 4.0 / 8.0);
  CHECK(Median(e_clamp) < 5.0);
}

// What the polish minimises: L and its gradient in the PASCAL3D+ and SE(3) parameters, against
// central differences of L (re-rasterised at each point; steps this small rarely move a face).
TEMPLATE_TEST_CASE("LossAndGradientIn matches central differences of the loss", "[ceres][estimator]",
                   Pascal3DParameterization, Se3Parameterization) {
  using Param = TestType;
  synth::SynthFeatureOptions so;
  so.seed = 5;
  const synth::SynthFeatureGenerator gen(so);
  for (const auto variant : {LikelihoodVariant::kDinemo, LikelihoodVariant::kNemo}) {
    PoseEstimator<>::Options o;
    o.compute_covariance = false;
    o.dense_polish_iterations = 0;  // the base point below is the vertex-score estimate
    o.likelihood.variant = variant;
    PoseEstimator<> est(o);
    const auto s = gen.Generate(2, synth::OcclusionLevel::kL1);
    const PoseEstimate e = est.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
    // The loss bound to this mesh and image, as the estimator scores them.
    SceneLoss scene(gen, so, s, o.likelihood);
    PoseLoss<>& loss = scene.loss;
    CHECK(loss.Loss(e.T_cam_obj) == Approx(e.loss).epsilon(1e-12));
    // Off the optimum, where the gradient is not small.
    Pascal3DViewpointd vp = e.viewpoint;
    vp.azimuth += 0.05;
    vp.elevation -= 0.03;
    vp.distance += 0.2;
    std::array<double, 7> x{};
    Param::FromPose(ViewpointToPose(vp), x.data(), x.data() + Param::kBlockSizes[0]);
    std::array<double, 7> g{};
    const double L = LossAndGradientIn(loss, ChartOf<Param>(), x.data(), g.data());
    CHECK(L == Approx(loss.Loss(ViewpointToPose(vp))).epsilon(1e-6));  // EvaluateLoss sums in another order
    double norm = 0;
    for (int k = 0; k < Param::kNumParams; ++k) {
      const double h = 1e-6;
      auto xp = x, xm = x;
      xp[static_cast<std::size_t>(k)] += h;
      xm[static_cast<std::size_t>(k)] -= h;
      const double fd = (LossAndGradientIn(loss, ChartOf<Param>(), xp.data(), nullptr) -
                         LossAndGradientIn(loss, ChartOf<Param>(), xm.data(), nullptr)) / (2 * h);
      CAPTURE(k, variant == LikelihoodVariant::kNemo);
      CHECK(g[static_cast<std::size_t>(k)] == Approx(fd).epsilon(1e-3).margin(1e-6));
      norm += g[static_cast<std::size_t>(k)] * g[static_cast<std::size_t>(k)];
    }
    CHECK(std::sqrt(norm) > 1e-3);
  }
}

TEST_CASE("dense BFGS polish lowers the loss of the vertex-score estimate and its error under occlusion",
          "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.dense_polish_iterations = 0;
  std::vector<double> loss0, loss1;
  const auto e0 = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss0);
  o.dense_polish_iterations = 5;
  const auto e1 = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss1);
  INFO("L3 errors without polish " << Catch::Detail::stringify(e0) << ", with " << Catch::Detail::stringify(e1));
  // The vertex-score stage is the same; the polish is kept only where it lowers the loss.
  for (std::size_t i = 0; i < loss0.size(); ++i) CHECK(loss1[i] <= loss0[i]);
  CHECK(std::inner_product(loss0.begin(), loss0.end(), loss1.begin(), 0, std::plus<>(),
                           [](double a, double b) { return b < a; }) >= 6);
  CHECK(Median(e1) < Median(e0));
  // The same in SE(3) (quaternion × R³ manifold).
  o.parameterization = PoseParameterization::kSe3;
  std::vector<double> loss2;
  const auto e2 = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss2);
  o.dense_polish_iterations = 0;
  std::vector<double> loss3;
  const auto e3 = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss3);
  INFO("SE(3) errors " << Catch::Detail::stringify(e2) << " " << Catch::Detail::stringify(e3));
  INFO("SE(3) losses with polish " << Catch::Detail::stringify(loss2) << ", without " << Catch::Detail::stringify(loss3));
  for (std::size_t i = 0; i < loss2.size(); ++i) CHECK(loss2[i] <= loss3[i]);
  // Some do not move: a failed estimate where L's gradient is 0, or one within 2° whose first
  // step is rejected (which ones depends on the dot kernel's rounding). Those that move get closer.
  int moved = 0;
  double error_with = 0.0, error_without = 0.0;
  for (std::size_t i = 0; i < loss2.size(); ++i) {
    if (!(loss2[i] < loss3[i])) continue;
    ++moved;
    error_with += e2[i];
    error_without += e3[i];
  }
  CHECK(moved >= 3);
  CHECK(error_with < error_without);
  o.dense_polish_iterations = -1;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
}

TEST_CASE("refining the winner's confused viewpoints never ends at a higher loss", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.dense_polish_iterations = 0;
  std::vector<double> loss_off, loss_on;
  const auto e_off = RunSynth(o, synth::OcclusionLevel::kL2, 8, true, &loss_off);
  o.refine_confusions = true;
  const auto e_on = RunSynth(o, synth::OcclusionLevel::kL2, 8, true, &loss_on);
  INFO("L2 errors without " << Catch::Detail::stringify(e_off) << ", with " << Catch::Detail::stringify(e_on));
  // The three partners are extra candidates, compared by the exact loss the estimate reports.
  for (std::size_t i = 0; i < loss_off.size(); ++i) CHECK(loss_on[i] <= loss_off[i]);
  // On the simulated car the features tell front from back: no estimate is flipped by it.
  for (std::size_t i = 0; i < e_on.size(); ++i)
    if (e_off[i] < 30.0) CHECK(e_on[i] < 30.0);
  // With the polish, each confused viewpoint is polished as it is and after its vertex-score
  // refinement: six more candidates, still compared by the exact loss.
  o.dense_polish_iterations = PoseEstimator<>::Options{}.dense_polish_iterations;
  std::vector<double> polished_on, polished_off;
  o.refine_confusions = false;
  RunSynth(o, synth::OcclusionLevel::kL2, 8, true, &polished_off);
  o.refine_confusions = true;
  const auto e_polished = RunSynth(o, synth::OcclusionLevel::kL2, 8, true, &polished_on);
  INFO("L2 errors with the polish " << Catch::Detail::stringify(e_polished));
  for (std::size_t i = 0; i < polished_off.size(); ++i) CHECK(polished_on[i] <= polished_off[i]);
}

TEST_CASE("polishing more of the refined hypotheses never ends at a higher loss", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.num_refine = 3;
  std::vector<std::vector<double>> losses(3);
  std::vector<std::vector<double>> errors(3);
  for (int k = 1; k <= 3; ++k) {
    o.polished_hypotheses = k;
    errors[k - 1] = RunSynth(o, synth::OcclusionLevel::kL2, 6, true, &losses[k - 1]);
  }
  INFO("L2 errors with 1, 2, 3 polished: " << Catch::Detail::stringify(errors));
  // The candidates of k polished hypotheses are those of k − 1 and one more, each polished from
  // the same pose in the same way.
  for (int k = 1; k < 3; ++k) {
    REQUIRE(losses[k].size() == losses[k - 1].size());
    for (std::size_t i = 0; i < losses[k].size(); ++i) CHECK(losses[k][i] <= losses[k - 1][i]);
  }
  o.polished_hypotheses = 0;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  o.polished_hypotheses = 2;
  o.runner_up_stall_limit = -1;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
}

TEST_CASE("PolishStallStop ends a minimisation at the stall_limit-th line search that uses its whole budget",
          "[ceres][estimator]") {
  const auto step = [](int iteration, int evaluations) {
    ceres::IterationSummary s;
    s.iteration = iteration;
    s.line_search_function_evaluations = evaluations;
    return s;
  };
  PolishStallStop two(2);
  CHECK(two(step(0, kPolishLineSearchEvaluations)) == ceres::SOLVER_CONTINUE);  // iteration 0 has no search
  CHECK(two(step(1, 1)) == ceres::SOLVER_CONTINUE);
  CHECK(two(step(2, kPolishLineSearchEvaluations)) == ceres::SOLVER_CONTINUE);
  CHECK(two(step(3, kPolishLineSearchEvaluations - 1)) == ceres::SOLVER_CONTINUE);
  CHECK(two(step(4, kPolishLineSearchEvaluations)) == ceres::SOLVER_TERMINATE_SUCCESSFULLY);
  PolishStallStop never(0);
  for (int i = 1; i < 10; ++i) CHECK(never(step(i, kPolishLineSearchEvaluations)) == ceres::SOLVER_CONTINUE);
}

namespace {
/// The estimator's vertex-score stage alone: no polish, probes, distance reset or covariance.
PoseEstimator<>::Options VertexScoreOnly() {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.dense_polish_iterations = 0;
  o.viewpoint_probe_degrees = 0.0;
  o.distance_reset_factor = 0.0;
  return o;
}

/// For scenes 0..n − 1 of the seed-5 simulated car at `level`: `f(i, e, loss)` with the scene's
/// vertex-score estimate e (VertexScoreOnly) and the exact loss L of the scene.
template <typename F>
void ForEachVertexScoreEstimate(synth::OcclusionLevel level, int n, F&& f) {
  synth::SynthFeatureOptions so;
  so.seed = 5;
  const synth::SynthFeatureGenerator gen(so);
  const PoseEstimator<>::Options o = VertexScoreOnly();
  PoseEstimator<> est(o);
  for (int i = 0; i < n; ++i) {
    const auto s = gen.Generate(i, level);
    const PoseEstimate e = est.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
    SceneLoss scene(gen, so, s, o.likelihood);
    f(i, e, scene.loss);
  }
}
}  // namespace

TEST_CASE("a polish cut by its stall limit ends where an iteration cap at that count ends it", "[ceres][estimator]") {
  int cut = 0;
  ForEachVertexScoreEstimate(synth::OcclusionLevel::kL3, 6, [&](int i, const PoseEstimate& e, PoseLoss<>& loss) {
    Pascal3DViewpointd vp = e.viewpoint;
    vp.azimuth += 0.15;
    vp.elevation -= 0.05;
    const Rigid3d T0 = ViewpointToPose(vp);
    const ceres_pose::PoseChart chart(PoseParameterization::kPascal3D);
    const PoseEstimate stalled = PolishDense(loss, chart, T0, 40, 1);
    // Iterations count Ceres' iteration 0 too.
    const PoseEstimate capped = PolishDense(loss, chart, T0, stalled.iterations - 1, 0);
    CAPTURE(i, stalled.iterations);
    CHECK(stalled.iterations == capped.iterations);
    CHECK(stalled.loss == capped.loss);
    CHECK((stalled.T_cam_obj.translation() - capped.T_cam_obj.translation()).norm() == 0.0);
    CHECK((stalled.T_cam_obj.RotationMatrix() - capped.T_cam_obj.RotationMatrix()).norm() == 0.0);
    CHECK(stalled.loss <= loss.Loss(T0));
    if (stalled.iterations - 1 < 40) ++cut;
  });
  CHECK(cut >= 1);  // the stop happened, the comparison above is not between two full runs
}

TEST_CASE("the smoothed polish descends on L plus the silhouette term, whose gradient it includes",
          "[ceres][estimator][silhouette]") {
  int moved = 0;
  ForEachVertexScoreEstimate(synth::OcclusionLevel::kL2, 4, [&](int i, const PoseEstimate& e, PoseLoss<>& loss) {
    const ceres_pose::PoseChart chart(PoseParameterization::kPascal3D);
    std::array<double, 7> x{};
    chart.FromPose(e.T_cam_obj, x.data(), x.data() + chart.BlockSize(0));
    // The smoothed objective in the chart is the pose's L + LossScale()·S, with its gradient.
    std::array<double, 7> g{}, g_exact{};
    const double smooth = LossAndGradientIn(loss, chart, x.data(), g.data(), /*smooth=*/true);
    const double exact = LossAndGradientIn(loss, chart, x.data(), g_exact.data());
    CHECK(smooth == Approx(loss.SmoothLossAndGradient(e.T_cam_obj, nullptr)).epsilon(1e-9));
    CHECK(exact == Approx(loss.Loss(e.T_cam_obj)).epsilon(1e-6));
    double diff = 0;
    for (int k = 0; k < chart.NumParams(); ++k) diff += std::abs(g[std::size_t(k)] - g_exact[std::size_t(k)]);
    CAPTURE(i, smooth, exact, diff);
    CHECK(diff > 0.0);  // the silhouette term contributes to the gradient
    const PoseEstimate p = PolishDense(loss, chart, e.T_cam_obj, 12, 0, /*smooth=*/true);
    // BFGS descends on the smoothed objective, not on L.
    CHECK(loss.SmoothLossAndGradient(p.T_cam_obj, nullptr) <= smooth);
    moved += (p.T_cam_obj.translation() - e.T_cam_obj.translation()).norm() > 0;
  });
  CHECK(moved >= 1);
}

TEST_CASE("the silhouette polish never ends at a higher loss", "[ceres][estimator][silhouette]") {
  // Without probes and distance reset the winner is the lowest L of the polished hypotheses; each
  // polish with the option ends at the lower L of the plain polish and the smoothed polish after it.
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.num_refine = 3;
  o.viewpoint_probe_degrees = 0.0;
  o.distance_reset_factor = 0.0;
  std::vector<double> loss_off, loss_on;
  const auto e_off = RunSynth(o, synth::OcclusionLevel::kL2, 8, true, &loss_off);
  o.silhouette_polish = true;
  const auto e_on = RunSynth(o, synth::OcclusionLevel::kL2, 8, true, &loss_on);
  INFO("L2 errors without " << Catch::Detail::stringify(e_off) << ", with " << Catch::Detail::stringify(e_on));
  REQUIRE(loss_on.size() == loss_off.size());
  int lowered = 0;
  for (std::size_t i = 0; i < loss_off.size(); ++i) {
    CHECK(loss_on[i] <= loss_off[i]);
    lowered += loss_on[i] < loss_off[i];
  }
  CHECK(lowered >= 1);  // it acted: the comparison is not between two equal runs
  // Without a mask it does not run: the estimates are those without it, bit for bit.
  std::vector<double> unmasked_on, unmasked_off;
  const auto u_on = RunSynth(o, synth::OcclusionLevel::kL2, 3, false, &unmasked_on);
  o.silhouette_polish = false;
  const auto u_off = RunSynth(o, synth::OcclusionLevel::kL2, 3, false, &unmasked_off);
  CHECK(unmasked_on == unmasked_off);
  CHECK(u_on == u_off);
  CHECK_FALSE(PoseEstimator<>::Options{}.silhouette_polish);  // opt-in: the default pipeline is unchanged
}

namespace {
Eigen::Matrix3d AboutZ(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }
Eigen::Matrix3d AboutX(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
}  // namespace

TEST_CASE("ProbeViewpoints returns the lowest loss of the six moved viewpoints", "[ceres][estimator]") {
  const double degrees = 4.0, d = degrees * std::numbers::pi / 180.0;
  ForEachVertexScoreEstimate(synth::OcclusionLevel::kL2, 3, [&](int i, const PoseEstimate& e, PoseLoss<>& loss) {
    const PoseEstimate probe = ProbeViewpoints(loss, e.T_cam_obj, degrees);
    // The six rotations built in the group instead of through the viewpoint's angles:
    // R_cam_obj = Rx(π) Rz(θ) Rx(e − π/2) Rz(−a) (core/viewpoint.hpp), so moving a right-multiplies
    // by Rz(∓d), moving θ left-multiplies by Rx(π) Rz(±d) Rx(π) = Rz(∓d), and moving e
    // left-multiplies by Rx(π) Rz(θ) Rx(±d) Rz(−θ) Rx(π).
    const Eigen::Matrix3d R = e.T_cam_obj.RotationMatrix();
    const double th = e.viewpoint.theta;
    std::vector<Eigen::Matrix3d> moved;
    for (const double sign : {-1.0, 1.0}) moved.push_back(R * AboutZ(-sign * d));
    for (const double sign : {-1.0, 1.0})
      moved.push_back(AboutX(std::numbers::pi) * AboutZ(th) * AboutX(sign * d) * AboutZ(-th) * AboutX(std::numbers::pi) * R);
    for (const double sign : {-1.0, 1.0}) moved.push_back(AboutZ(-sign * d) * R);
    double best = std::numeric_limits<double>::infinity();
    std::size_t best_k = 0;
    for (std::size_t k = 0; k < moved.size(); ++k) {
      const double l = loss.Loss(Rigid3d(moved[k], e.T_cam_obj.translation()));
      if (l < best) {
        best = l;
        best_k = k;
      }
    }
    CAPTURE(i, best_k);
    CHECK(probe.loss == Approx(best).epsilon(1e-12));
    CHECK((probe.T_cam_obj.RotationMatrix() - moved[best_k]).norm() < 1e-9);
    CHECK((probe.T_cam_obj.translation() - e.T_cam_obj.translation()).norm() == 0.0);
    CHECK(probe.loss == loss.Loss(probe.T_cam_obj));
    CHECK(GeodesicError(probe.T_cam_obj.RotationMatrix(), R) == Approx(d).epsilon(1e-9));
    if (i == 0) {
      CHECK_THROWS_AS(ProbeViewpoints(loss, e.T_cam_obj, 0.0), Error);
      CHECK_THROWS_AS(ProbeViewpoints(loss, e.T_cam_obj, 90.0), Error);
    }
  });
}

TEST_CASE("probing the winner's viewpoints never ends at a higher loss", "[ceres][estimator]") {
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  o.dense_polish_iterations = 0;  // vertex-score estimates, off L's minimum: some probes lower L
  o.viewpoint_probe_degrees = 0.0;
  std::vector<double> loss_off, loss_on, loss_rounds;
  const auto e_off = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss_off);
  o.viewpoint_probe_degrees = 3.0;
  const auto e_on = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss_on);
  o.viewpoint_probe_rounds = 3;
  const auto e_rounds = RunSynth(o, synth::OcclusionLevel::kL3, 8, true, &loss_rounds);
  INFO("L3 errors without probes " << Catch::Detail::stringify(e_off) << ", one round "
                                   << Catch::Detail::stringify(e_on) << ", three " << Catch::Detail::stringify(e_rounds));
  // A probe replaces the winner only where its polished loss is lower; a later round starts from
  // the last round's winner.
  REQUIRE(loss_on.size() == loss_off.size());
  REQUIRE(loss_rounds.size() == loss_off.size());
  int lowered = 0;
  for (std::size_t i = 0; i < loss_off.size(); ++i) {
    CHECK(loss_on[i] <= loss_off[i]);
    CHECK(loss_rounds[i] <= loss_on[i]);
    lowered += loss_on[i] < loss_off[i];
  }
  CHECK(lowered >= 1);  // the probes acted: the comparison is not between two equal runs
  for (const double bad : {-1.0, 90.0, std::nan("")}) {
    o.viewpoint_probe_degrees = bad;
    CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  }
  o.viewpoint_probe_degrees = 3.0;
  o.viewpoint_probe_rounds = -1;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
}

TEST_CASE("PoseAtDistance moves a pose along the ray through its origin", "[ceres][estimator]") {
  const Rigid3d T(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -1).normalized())),
                  Eigen::Vector3d(0.3, -0.2, 4.1));
  const Rigid3d moved = PoseAtDistance(T, 5.0);
  CHECK(moved.translation().norm() == Approx(5.0).epsilon(1e-14));
  CHECK((moved.RotationMatrix() - T.RotationMatrix()).norm() < 1e-15);
  // The origin projects where it did: the same direction from the camera.
  CHECK(moved.translation().normalized().cross(T.translation().normalized()).norm() < 1e-15);
  CHECK(moved.translation().dot(T.translation()) > 0);
  CHECK_THROWS_AS(PoseAtDistance(Rigid3d(T.rotation(), Eigen::Vector3d::Zero()), 5.0), Error);
  CHECK_THROWS_AS(PoseAtDistance(T, 0.0), Error);
  CHECK_THROWS_AS(PoseAtDistance(T, std::nan("")), Error);
}

TEST_CASE("the distance reset replaces a winner only beyond the factor and only with a lower loss", "[ceres][estimator]") {
  // Vertex-score estimates, so that the reset pose itself is the challenger and its L decides; a
  // factor of 1.02 about the grid's 5 puts part of the simulated scenes (distances 4.5 to 5.5)
  // beyond it.
  synth::SynthFeatureOptions so;
  so.seed = 5;
  const synth::SynthFeatureGenerator gen(so);
  PoseEstimator<>::Options o = VertexScoreOnly();
  PoseEstimator<> off(o);
  const double factor = 1.02, d = o.grid.distance;
  o.distance_reset_factor = factor;
  PoseEstimator<> on(o);
  int beyond = 0, replaced = 0;
  for (const auto level : {synth::OcclusionLevel::kL2, synth::OcclusionLevel::kL3})
    for (int i = 0; i < 8; ++i) {
      const auto s = gen.Generate(i, level);
      const PoseEstimate a = off.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
      const PoseEstimate b = on.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
      const double norm = a.T_cam_obj.translation().norm();
      const bool far = norm > d * factor || norm * factor < d;
      const bool same = (a.T_cam_obj.translation() - b.T_cam_obj.translation()).norm() == 0.0 &&
                        (a.T_cam_obj.RotationMatrix() - b.T_cam_obj.RotationMatrix()).norm() == 0.0;
      CAPTURE(int(level), i, norm, a.loss, b.loss);
      beyond += far;
      if (!far) {
        CHECK(same);
        CHECK(b.loss == a.loss);
        continue;
      }
      // The challenger is the winner at the grid's distance, scored by the exact L.
      SceneLoss scene(gen, so, s, o.likelihood);
      PoseLoss<>& loss = scene.loss;
      const Rigid3d reset = PoseAtDistance(a.T_cam_obj, d);
      const double reset_loss = loss.Loss(reset);
      if (same) {
        CHECK(reset_loss >= a.loss);
      } else {
        ++replaced;
        CHECK(b.loss < a.loss);
        CHECK(b.loss == Approx(reset_loss).epsilon(1e-12));
        CHECK((b.T_cam_obj.translation() - reset.translation()).norm() == 0.0);
        CHECK((b.T_cam_obj.RotationMatrix() - reset.RotationMatrix()).norm() < 1e-12);
      }
    }
  INFO("beyond the factor " << beyond << ", replaced " << replaced);
  CHECK(replaced >= 1);          // the reset acted: the comparison is not between two equal runs
  CHECK(beyond - replaced >= 1);  // and it was refused where its loss was not lower
  for (const double bad : {-1.0, 0.5, 1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    o.distance_reset_factor = bad;
    CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  }
}

TEST_CASE("CoarseDescent ends within half its last scale of a bowl's minimum and never raises the loss",
          "[ceres][estimator]") {
  // f = |x − x*|² in x = (azimuth, elevation, θ, log |t|): central differences of a quadratic are
  // its gradient, so each step's line points at x*. The descent stops only where no point at the
  // last scale h/4 lowers f, which on this bowl means |x − x*| ≤ h/8 (a point at distance h/4
  // along the exact direction lowers f wherever |x − x*| > h/8).
  const double deg = std::numbers::pi / 180.0;
  const Pascal3DViewpointd target{0.4, 0.2, -0.1, 5.0};
  const auto x_of = [](const Rigid3d& T) {
    const Pascal3DViewpointd vp = PoseToViewpoint(T);
    return Eigen::Vector4d(vp.azimuth, vp.elevation, vp.theta, std::log(T.translation().norm()));
  };
  const Eigen::Vector4d x_star = x_of(ViewpointToPose(target));
  int evaluations = 0;
  const auto bowl = [&](const Rigid3d& T) {
    ++evaluations;
    Eigen::Vector4d dx = x_of(T) - x_star;
    dx[0] = std::remainder(dx[0], 2 * std::numbers::pi);
    return dx.squaredNorm();
  };
  const Rigid3d T0 = ViewpointToPose(Pascal3DViewpointd{0.4 + 12 * deg, 0.2 - 12 * deg, -0.1 + 12 * deg, 5.0 * 1.16});
  const double f0 = bowl(T0);
  const double degrees = 3.0;
  const PoseEstimate e = CoarseDescent(bowl, T0, f0, degrees, 40);
  CAPTURE(e.iterations, evaluations, std::sqrt(e.loss));
  CHECK(e.loss == bowl(e.T_cam_obj));
  CHECK(e.loss < f0);
  CHECK(std::sqrt(e.loss) <= degrees * deg / 8 * (1 + 1e-9));
  CHECK(e.iterations >= 2);
  CHECK(evaluations < 40 * 13);  // it stopped on the halving rule, not on the step budget
  // The translation moves along its own ray only: the object's origin stays on the optical axis.
  CHECK(e.T_cam_obj.translation().normalized().cross(T0.translation().normalized()).norm() < 1e-12);

  // At the minimum nothing lowers f: the pose comes back unchanged, after the three scales.
  const Rigid3d T_star = ViewpointToPose(target);
  const double f_star = bowl(T_star);
  evaluations = 0;
  const PoseEstimate at_min = CoarseDescent(bowl, T_star, f_star, degrees, 40);
  CHECK(evaluations == 3 * (8 + 2));  // eight differences and two line points at each scale
  CHECK(at_min.iterations == 0);
  CHECK(at_min.loss == f_star);
  CHECK((at_min.T_cam_obj.RotationMatrix() - T_star.RotationMatrix()).norm() == 0.0);
  // No steps, no evaluations.
  evaluations = 0;
  const PoseEstimate none = CoarseDescent(bowl, T0, f0, degrees, 0);
  CHECK(evaluations == 0);
  CHECK(none.loss == f0);
  CHECK_THROWS_AS(CoarseDescent(bowl, T0, f0, 0.0, 4), Error);
  CHECK_THROWS_AS(CoarseDescent(bowl, T0, f0, 90.0, 4), Error);
  CHECK_THROWS_AS(CoarseDescent(bowl, T0, f0, degrees, -1), Error);
}

TEST_CASE("the coarse descent acts only with a mask, from the winner, and never ends at a higher loss",
          "[ceres][estimator]") {
  // Vertex-score estimates with no polish: the estimate with the descent is then CoarseDescent's
  // pose from the estimate without it, which the test computes on its own.
  synth::SynthFeatureOptions so;
  so.seed = 5;
  const synth::SynthFeatureGenerator gen(so);
  PoseEstimator<>::Options o = VertexScoreOnly();
  PoseEstimator<> off(o);
  o.coarse_descent_steps = 8;
  PoseEstimator<> on(o);
  int lower = 0;
  for (const auto level : {synth::OcclusionLevel::kL1, synth::OcclusionLevel::kL3})
    for (int i = 0; i < 4; ++i) {
      const auto s = gen.Generate(i, level);
      const PoseEstimate a = off.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
      const PoseEstimate b = on.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
      SceneLoss scene(gen, so, s, o.likelihood);
      PoseLoss<>& loss = scene.loss;
      const PoseEstimate e = CoarseDescent([&](const Rigid3d& T) { return loss.Loss(T); }, a.T_cam_obj, a.loss,
                                           o.coarse_descent_degrees, o.coarse_descent_steps);
      CAPTURE(int(level), i, a.loss, b.loss, e.loss, e.iterations);
      CHECK(b.loss <= a.loss);
      CHECK(b.loss == Approx(e.loss).epsilon(1e-12));
      CHECK((b.T_cam_obj.translation() - e.T_cam_obj.translation()).norm() < 1e-12);
      CHECK((b.T_cam_obj.RotationMatrix() - e.T_cam_obj.RotationMatrix()).norm() < 1e-12);
      lower += b.loss < a.loss;
      // Without a mask it does not run: the estimate is the one without it, bit for bit.
      const PoseEstimate c = off.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera());
      const PoseEstimate d = on.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera());
      CHECK(d.loss == c.loss);
      CHECK((d.T_cam_obj.translation() - c.T_cam_obj.translation()).norm() == 0.0);
      CHECK((d.T_cam_obj.RotationMatrix() - c.T_cam_obj.RotationMatrix()).norm() == 0.0);
    }
  INFO("lower with the descent: " << lower << " of 8");
  CHECK(lower >= 4);  // it acted: the comparison is not between two equal runs
  o.coarse_descent_steps = -1;
  CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  o.coarse_descent_steps = 8;
  for (const double bad : {0.0, -3.0, 90.0, std::nan("")}) {
    o.coarse_descent_degrees = bad;
    CHECK_THROWS_AS(PoseEstimator<>(o), Error);
  }
}

TEST_CASE("estimates from inputs that do not determine the pose are flagged", "[ceres][estimator]") {
  synth::SynthFeatureOptions so;
  so.seed = 11;
  const synth::SynthFeatureGenerator gen(so);
  PoseEstimator<>::Options o;
  o.compute_covariance = false;
  PoseEstimator<> est(o);
  const auto s = gen.Generate(0, synth::OcclusionLevel::kL0);
  const auto camera = so.FeatureCamera();
  CHECK(est.Estimate(gen.neural_mesh(), s.features, camera, &s.mask).status == EstimateStatus::kOk);
  // An all-black mask: nothing is the object.
  const std::vector<std::uint8_t> black(s.mask.size(), 0);
  CHECK(est.Estimate(gen.neural_mesh(), s.features, camera, &black).status == EstimateStatus::kNoForeground);
  // Every pixel the same feature (a blank image), zero or not.
  auto flat = s.features;
  for (int r = 0; r < flat.height(); ++r)
    for (int c = 0; c < flat.width(); ++c) flat.At(r, c) = s.features.At(0, 0);
  CHECK(est.Estimate(gen.neural_mesh(), flat, camera, nullptr).status == EstimateStatus::kNoFeatureContrast);
  auto zero = s.features;
  std::fill(zero.data(), zero.data() + std::size_t(zero.height()) * zero.width() * zero.dim(), 0.0f);
  CHECK(est.Estimate(gen.neural_mesh(), zero, camera, nullptr).status == EstimateStatus::kNoFeatureContrast);
  // Contrast carried by the last pixel alone, 10 % above and below 1e-10: one coordinate moved by
  // δ gives δ²(n − 1)/n², so the test sees every pixel.
  const double n = double(flat.height()) * flat.width();
  for (const double factor : {1.1, 0.9}) {
    auto last = flat;
    const float moved = last.At(flat.height() - 1, flat.width() - 1)[0] +
                        static_cast<float>(std::sqrt(factor * 1e-10 * n * n / (n - 1)));
    last.At(flat.height() - 1, flat.width() - 1)[0] = moved;
    CAPTURE(factor);
    CHECK(est.Estimate(gen.neural_mesh(), last, camera, nullptr).status ==
          (factor > 1 ? EstimateStatus::kOk : EstimateStatus::kNoFeatureContrast));
  }
  // A principal point far outside the image puts the object there.
  auto far = camera;
  far.cx = 50.0 * camera.width;
  CHECK(est.Estimate(gen.neural_mesh(), s.features, far, &s.mask).status == EstimateStatus::kOutsideView);
  CHECK(ToString(EstimateStatus::kOutsideView) == "outside_view");
  // Every refinement cost takes an empty mask (the dense cost then has no residual: Ceres
  // aborted on it), and a flagged estimate reports no spread.
  for (const RefinementCost cost : {RefinementCost::kVertexScore, RefinementCost::kDense, RefinementCost::kVertexFeature}) {
    PoseEstimator<>::Options oc;
    oc.cost = cost;
    oc.compute_covariance = true;
    PoseEstimator<> e(oc);
    const PoseEstimate r = e.Estimate(gen.neural_mesh(), s.features, camera, &black);
    CHECK(r.status == EstimateStatus::kNoForeground);
    for (const double sd : r.covariance) CHECK(std::isnan(sd));
    CHECK(std::isfinite(r.viewpoint.azimuth));
  }
}
