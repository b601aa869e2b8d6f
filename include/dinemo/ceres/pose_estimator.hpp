#pragma once
/// \file
/// PoseEstimator: 144-pose (configurable) initialisation scored with the likelihood, then
/// refinement of the best hypotheses with Ceres (or NeMo's Adam baseline), and a pose covariance.
///
/// Per image: clutter scores once; every hypothesis is rasterised into one reused RasterBuffers
/// and scored (EvaluateLoss); the best `num_refine` are refined; the one with the lowest final
/// likelihood loss wins. Refinement re-rasterises at the current pose after every Ceres
/// iteration (RefinementCallback) to update faces and visibility, which are never differentiated.

#include <ceres/autodiff_cost_function.h>
#include <ceres/covariance.h>
#include <ceres/evaluation_callback.h>
#include <ceres/first_order_function.h>
#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <limits>
#include <numbers>
#include <optional>
#include <string_view>
#include <type_traits>
#include <vector>

#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/likelihood/feature_map.hpp"
#include "dinemo/likelihood/init_grid.hpp"
#include "dinemo/likelihood/vertex_score.hpp"
#include "dinemo/likelihood/vmf.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

enum class Optimizer { kCeres, kAdam };
/// kVertexScore: the vertex-projection score (likelihood/vertex_score.hpp), coarse to fine;
/// kDense: per-pixel render-and-compare residuals; kVertexFeature: featuremetric F(π(X)) − C.
enum class RefinementCost { kDense, kVertexFeature, kVertexScore };
/// How the grid hypotheses are ranked: kVertexScore (the vertex-projection score on a coarse
/// pyramid level: one GEMM and gathers, no rasterisation) or kDense (rasterise and score each).
enum class InitScoring { kDense, kVertexScore };
enum class PoseParameterization { kPascal3D, kSe3 };
/// Ceres minimiser of the vertex-score levels: BFGS line search, or Levenberg–Marquardt.
enum class VertexScoreMinimizer { kBfgs, kLevenbergMarquardt };
enum class RobustLoss { kNone, kHuber, kCauchy };

struct PoseEstimate {
  Rigid3d T_cam_obj;
  Pascal3DViewpointd viewpoint;
  double loss = 0.0;   ///< final likelihood loss L (vmf.hpp; lower is better)
  double score = 0.0;  ///< −loss (higher is better)
  /// Standard deviations of azimuth, elevation, theta in degrees from ceres::Covariance of the
  /// PASCAL3D+ parameters, scaled by the residual variance 2·cost/(m − n); NaN when not computed
  /// or rank-deficient.
  Eigen::Vector3d covariance = Eigen::Vector3d::Constant(std::nan(""));
  int iterations = 0;  ///< refinement iterations (Ceres) or steps (Adam) of the winning hypothesis
  double milliseconds = 0.0;
};

/// NeMo's Adam on (camera centre C, theta): lr 0.05, betas (0.4, 0.6), 300 steps, lr × 0.2 every 100.
struct AdamOptions {
  double lr = 0.05;
  double beta1 = 0.4;
  double beta2 = 0.6;
  double epsilon = 1e-8;
  int steps = 300;
  int decay_every = 100;
  double decay = 0.2;

  void Check(std::string_view source = "AdamOptions") const {
    DINEMO_CHECK(lr > 0 && std::isfinite(lr), source, ".lr must be > 0");
    DINEMO_CHECK(beta1 >= 0 && beta1 < 1 && beta2 >= 0 && beta2 < 1, source, ".beta1/.beta2 must be in [0, 1)");
    DINEMO_CHECK(steps >= 0 && decay_every > 0 && decay > 0, source,
                 ": steps >= 0, decay_every > 0 and decay > 0 required");
  }
};

/// PoseEstimator<Scalar, Dim>: Scalar is the feature type (float: FeatureMap<float>,
/// NeuralMesh<float, Dim>); geometry and optimisation run in double.
template <typename Scalar = float, int Dim = Eigen::Dynamic>
class PoseEstimator {
  static_assert(std::is_same_v<Scalar, float>, "PoseEstimator: features are float");

 public:
  struct Options {
    LikelihoodOptions likelihood;
    ViewpointGridOptions grid;
    int num_refine = 1;  ///< best hypotheses refined (the best is kept; 3 buys little on L0 at 2× the time)
    Optimizer optimizer = Optimizer::kCeres;
    RefinementCost cost = RefinementCost::kVertexScore;
    InitScoring init_scoring = InitScoring::kVertexScore;
    int pyramid_levels = 3;        ///< vertex score: levels 0 (full) .. pyramid_levels − 1 (coarsest)
    /// Fewer levels are used where the coarsest would have a short side below this many pixels:
    /// there the masked gain is one blob, and the fixed-weight refinement pulls every vertex
    /// inwards until the object shrinks away (seen on 42×16 maps of the built-in extractor).
    int min_level_size = 8;
    int init_level = -1;           ///< vertex-score grid ranking level (−1: the coarsest)
    /// Vertex-score grid ranking with every s-th template vertex (ScoreViewpointsByVertices): the
    /// coarsest level has far fewer pixels than the template has vertices. 2 saves the car ≈ 1.1 ms
    /// per image (the ranking: 3.4 → 2.3 ms portable) at the same accuracy on the simulated
    /// benchmark, but costs 1–2 points of Acc@π/6 on SynthCars images (docs/benchmarks.md, "Grid
    /// ranking on a vertex subset"), so the default keeps every vertex.
    int init_vertex_stride = 1;
    int level_iterations = 10;     ///< vertex score: Ceres iterations per pyramid level
    /// kDinemo without a mask: rank and refine with the clamped gain max(⟨F, C⟩ − c, 0) instead
    /// of the silhouette Z's linear one, which charges every occluded pixel the object covers
    /// (vertex_score.hpp). Simulated L1–L3, Acc@π/18: 47.5 / 17.5 / 0 → 100 / 97.5 / 92.5
    /// (docs/benchmarks.md, "Clamped gain"). Features whose clutter score is close to ⟨F, C⟩ on
    /// the object (the built-in extractor's) lose ≈ 2 points of Acc@π/6 with it. The reported
    /// loss keeps the silhouette Z.
    bool clamp_unmasked_gain = true;
    /// The vertex-score residuals √w (K − g) stay large at the optimum (K − g ≈ 1.3), where
    /// Gauss–Newton's JᵀJ is a poor Hessian: LM was still moving after its 10 iterations per level
    /// under occlusion (L3 Acc@π/18 72.5%). BFGS builds the curvature from gradients and gets there
    /// in the same 10 (97.5%; docs/benchmarks.md, "BFGS for the vertex score").
    VertexScoreMinimizer vertex_score_minimizer = VertexScoreMinimizer::kBfgs;
    /// Vertex score: BFGS iterations (ceres::GradientProblemSolver) on the exact likelihood loss L
    /// from the vertex-score winner, re-rasterising at every evaluation (0: none). The vertex score
    /// is a surrogate, less precise than L: simulated L3 MedErr 4.3–4.5° against Adam's 2.9–3.0°;
    /// 5 iterations give 3.1–3.2° at ≈ 12 evaluations of L per image (docs/benchmarks.md, "Dense
    /// BFGS polish"). Off by default: it costs about twice the rest of the refinement.
    int dense_polish_iterations = 0;
    PoseParameterization parameterization = PoseParameterization::kPascal3D;
    RobustLoss robust_loss = RobustLoss::kNone;
    double robust_scale = 0.5;     ///< Huber/Cauchy scale on the residual
    int max_iterations = 50;       ///< Ceres iterations per hypothesis
    bool autodiff = false;         ///< vertex cost: autodiff twin instead of the analytic cost
    bool compute_covariance = true;
    int num_threads = 1;           ///< rasteriser threads (Ceres runs single-threaded)
    double visibility_rel_tol = 0.01;  ///< VisibleVerticesByDepth tolerance for the vertex cost
    AdamOptions adam;

    void Check(std::string_view source = "PoseEstimator::Options") const {
      likelihood.Check();
      grid.Check();
      adam.Check();
      DINEMO_CHECK(num_refine >= 1, source, ".num_refine must be >= 1, got ", num_refine);
      DINEMO_CHECK(max_iterations >= 0, source, ".max_iterations must be >= 0");
      DINEMO_CHECK(pyramid_levels >= 1 && pyramid_levels <= 8, source, ".pyramid_levels must be in 1..8, got ",
                   pyramid_levels);
      DINEMO_CHECK(init_vertex_stride >= 1, source, ".init_vertex_stride must be >= 1, got ", init_vertex_stride);
      DINEMO_CHECK(init_level >= -1 && init_level < pyramid_levels, source,
                   ".init_level must be -1 or a level below pyramid_levels, got ", init_level);
      DINEMO_CHECK(level_iterations >= 0, source, ".level_iterations must be >= 0");
      DINEMO_CHECK(dense_polish_iterations >= 0, source, ".dense_polish_iterations must be >= 0, got ",
                   dense_polish_iterations);
      DINEMO_CHECK(min_level_size >= 1, source, ".min_level_size must be >= 1, got ", min_level_size);
      DINEMO_CHECK(robust_scale > 0 && std::isfinite(robust_scale), source, ".robust_scale must be > 0");
      DINEMO_CHECK(num_threads >= 0, source, ".num_threads must be >= 0");
      DINEMO_CHECK(visibility_rel_tol >= 0, source, ".visibility_rel_tol must be >= 0");
    }
  };

  explicit PoseEstimator(Options options = {}) : options_(std::move(options)) {
    options_.Check();
    grid_ = ViewpointGrid(options_.grid);
    raster_options_.num_threads = options_.num_threads;
  }
  // Copies share nothing but the options (workspaces are per estimator).
  PoseEstimator(const PoseEstimator& other) : PoseEstimator(other.options_) {}
  PoseEstimator& operator=(const PoseEstimator& other) {
    if (this != &other) *this = PoseEstimator(other.options_);
    return *this;
  }
  PoseEstimator(PoseEstimator&&) noexcept = default;
  PoseEstimator& operator=(PoseEstimator&&) noexcept = default;
  ~PoseEstimator() = default;
  [[nodiscard]] const Options& options() const { return options_; }

  /// `mask`: H·W, nonzero = object (DINeMo's fixed Z); ignored by the kNemo likelihood.
  PoseEstimate Estimate(const NeuralMesh<Scalar, Dim>& nmesh, const FeatureMap<Scalar>& features,
                        const PinholeCamera<double>& camera,
                        const std::vector<std::uint8_t>* mask = nullptr) {
    const auto t0 = std::chrono::steady_clock::now();
    camera.Check("PoseEstimator::Estimate camera");
    DINEMO_CHECK(camera.width == features.width() && camera.height == features.height(),
                 "PoseEstimator::Estimate: camera is ", camera.width, "x", camera.height,
                 " but the feature map is ", features.width(), "x", features.height());
    DINEMO_CHECK(nmesh.FeatureDim() == features.dim(), "PoseEstimator::Estimate: neural mesh has D = ",
                 nmesh.FeatureDim(), " but the feature map has D = ", features.dim());
    nmesh_ = &nmesh;
    camera_ = camera;
    camera_f_ = camera.Cast<float>();
    image_.template Prepare<Dim>(features.View(), nmesh.background_features, options_.likelihood, mask);
    const bool vertex_score = options_.optimizer == Optimizer::kCeres && options_.cost == RefinementCost::kVertexScore;
    // The covariance of the vertex-score cost needs the pyramid too (also after Adam).
    const bool vertex_score_covariance = options_.compute_covariance && options_.cost == RefinementCost::kVertexScore;
    if (vertex_score || vertex_score_covariance || options_.init_scoring == InitScoring::kVertexScore) {
      // Cheap (one pass over the faces); a Problem is sized by the vertex count.
      if (geometry_.size() != nmesh.NumVertices()) {
        vs_->pascal.reset();
        vs_->se3.reset();
      }
      geometry_.Compute(nmesh.mesh);
      vs_->state.geometry = &geometry_;
      vs_->state.features = nmesh.vertex_features.data();
      pyramid_.Build(image_, camera_, PyramidLevelsFor(camera), options_.clamp_unmasked_gain);
    }
    const auto k = static_cast<std::size_t>(options_.num_refine);
    if (options_.init_scoring == InitScoring::kVertexScore) {
      const int top = pyramid_.NumLevels() - 1;
      const int l = options_.init_level < 0 ? top : std::min(options_.init_level, top);
      ScoreViewpointsByVertices<Dim>(pyramid_.level(l), geometry_, nmesh.vertex_features, grid_, k, grid_ws_, best_,
                                     options_.init_vertex_stride);
    } else {
      ScoreViewpoints<Dim>(image_, nmesh, grid_, k,
                           [&](const Rigid3d& T, RasterBuffers& out) { Rasterize(T, out); }, raster_, best_);
    }
    PoseEstimate result;
    result.loss = std::numeric_limits<double>::infinity();
    for (const auto& hypothesis : best_) {
      PoseEstimate e;
      const Rigid3d T0 = ViewpointToPose(hypothesis.viewpoint);
      // What refined poses are compared by: the dense loss, or on the vertex-score path −S on
      // level 0 (cheap; the winner's dense loss is computed once at the end).
      const double loss0 = vertex_score ? -VertexScore<Dim>(pyramid_.level(0), geometry_, nmesh.vertex_features, T0)
                           : options_.init_scoring == InitScoring::kDense ? hypothesis.loss
                                                                           : Loss(T0);
      if (options_.optimizer == Optimizer::kAdam) {
        e = RefineAdam(T0);
      } else if (vertex_score) {
        e = options_.parameterization == PoseParameterization::kPascal3D
                ? RefineVertexScore<ceres_pose::Pascal3DParameterization>(T0)
                : RefineVertexScore<ceres_pose::Se3Parameterization>(T0);
      } else {
        e = RefineCeres(T0, options_.cost, options_.max_iterations);
      }
      // Never worse than the hypothesis itself (the refined cost is a surrogate of the loss).
      if (loss0 < e.loss) {
        e.T_cam_obj = T0;
        e.loss = loss0;
      }
      if (e.loss < result.loss) result = e;
    }
    if (vertex_score) {
      result.loss = Loss(result.T_cam_obj);
      if (options_.dense_polish_iterations > 0) {
        PoseEstimate polished = options_.parameterization == PoseParameterization::kPascal3D
                                    ? PolishDense<ceres_pose::Pascal3DParameterization>(result.T_cam_obj)
                                    : PolishDense<ceres_pose::Se3Parameterization>(result.T_cam_obj);
        if (polished.loss < result.loss) {
          polished.iterations += result.iterations;
          result = polished;
        }
      }
    }
    if (options_.compute_covariance)
      result.covariance = vertex_score_covariance ? VertexScoreCovariance(result.T_cam_obj) : Covariance(result.T_cam_obj);
    result.viewpoint = PoseToViewpoint(result.T_cam_obj);
    result.score = -result.loss;
    result.milliseconds =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return result;
  }

  /// The likelihood loss L at the parameters x of `Param` (its blocks one after the other) for
  /// the image of the last Estimate, and ∂L/∂x into `grad` (Param::kNumParams values; may be
  /// null). Re-rasterises at x; faces are not differentiated. What the dense polish minimises.
  template <typename Param>
  double LossAndGradient(const double* x, double* grad) {
    using J = ceres::Jet<double, Param::kNumParams>;
    std::array<J, Param::kNumParams> xj;
    for (int k = 0; k < Param::kNumParams; ++k) xj[static_cast<std::size_t>(k)] = J(x[k], k);
    const J* blocks[2] = {xj.data(), xj.data() + Param::kBlockSizes[0]};
    ceres_pose::Mat3<J> R;
    ceres_pose::Vec3<J> t;
    Param::Pose(blocks, R, t);
    return LossAndGradientOf<Param::kNumParams>(R, t, grad);
  }

  /// Vertex-score pyramid levels used on a feature map of `camera`'s size (≥ 1).
  [[nodiscard]] int PyramidLevelsFor(const PinholeCamera<double>& camera) const {
    int levels = options_.pyramid_levels;
    while (levels > 1 && (std::min(camera.width, camera.height) >> (levels - 1)) < options_.min_level_size) --levels;
    return levels;
  }

  /// The likelihood loss of a pose (rasterised here).
  double Loss(const Rigid3d& T_cam_obj) {
    Rasterize(T_cam_obj, raster_);
    return EvaluateLoss<Dim>(image_, raster_, *nmesh_);
  }

 private:
  void Rasterize(const Rigid3d& T, RasterBuffers& out) {
    dinemo::Rasterize<float>(nmesh_->mesh, T.Cast<float>(), camera_f_, raster_options_, out);
  }

  // Re-rasterises at the current parameters after every iteration (faces, visibility).
  template <typename Param>
  struct RefinementCallback final : ceres::IterationCallback {
    PoseEstimator* self;
    double* const* blocks;
    RefinementCost cost;
    ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
      self->UpdateAssignment(ceres_pose::ToPose<Param>(blocks), cost);
      return ceres::SOLVER_CONTINUE;
    }
  };
  // Computes the shared pose linearisation once per evaluation point.
  template <typename Param>
  struct LinearizationCallback final : ceres::EvaluationCallback {
    ceres_pose::PoseLinearization<Param>* lin;
    double* const* blocks;
    void PrepareForEvaluation(bool, bool new_point) override {
      if (new_point || !lin->valid) lin->Compute(blocks);
    }
  };

  void UpdateAssignment(const Rigid3d& T, RefinementCost cost) {
    Rasterize(T, refine_raster_);
    if (cost == RefinementCost::kVertexFeature)
      VisibleVerticesByDepth<float>(refine_raster_, nmesh_->mesh, T.Cast<float>(), camera_f_,
                                    options_.visibility_rel_tol, visible_);
  }

  ceres::LossFunction* NewLoss() const {
    switch (options_.robust_loss) {
      case RobustLoss::kHuber: return new ceres::HuberLoss(options_.robust_scale);
      case RobustLoss::kCauchy: return new ceres::CauchyLoss(options_.robust_scale);
      default: return nullptr;
    }
  }

  /// Adds the residual blocks of `cost` (kDense or kVertexFeature) on `blocks`.
  template <typename Param>
  void AddResiduals(ceres::Problem& problem, double* const* blocks, RefinementCost cost_kind,
                    const ceres_pose::PoseLinearization<Param>* lin) {
    std::vector<double*> pb(blocks, blocks + Param::kNumBlocks);
    if (cost_kind == RefinementCost::kDense) {
      dense_state_ = {&image_, &refine_raster_};
      const int n = static_cast<int>(image_.features.NumPixels());
      const bool mask_only = image_.HasMask();
      for (int p = 0; p < n; ++p) {
        if (mask_only && !image_.fg[static_cast<std::size_t>(p)]) continue;  // constant residual
        problem.AddResidualBlock(new ceres_pose::DenseCost<Param, Dim>(&dense_state_, nmesh_, camera_, p, 1.0, lin),
                                 NewLoss(), pb);
      }
    } else {
      const int D = static_cast<int>(nmesh_->FeatureDim());
      for (Eigen::Index i = 0; i < nmesh_->NumVertices(); ++i) {
        const Eigen::Vector3d X = nmesh_->mesh.vertices.row(i).transpose().template cast<double>();
        const float* f = nmesh_->vertex_features.row(i).data();
        const std::uint8_t* vis = &visible_[static_cast<std::size_t>(i)];
        ceres::CostFunction* cost;
        if (options_.autodiff) {
          auto* functor = new ceres_pose::VertexFeatureFunctor<Param>{&*sampler_, camera_, X, f, vis, 1.0, {}};
          if constexpr (Param::kNumBlocks == 1)
            cost = new ceres::AutoDiffCostFunction<ceres_pose::VertexFeatureFunctor<Param>, ceres::DYNAMIC, 4>(functor, D);
          else
            cost = new ceres::AutoDiffCostFunction<ceres_pose::VertexFeatureFunctor<Param>, ceres::DYNAMIC, 4, 3>(functor, D);
        } else {
          cost = new ceres_pose::VertexFeatureCost<Param>(&*sampler_, camera_, X, f, vis, 1.0, lin);
        }
        problem.AddResidualBlock(cost, NewLoss(), pb);
      }
    }
    for (int b = 0; b < Param::kNumBlocks; ++b)
      if (ceres::Manifold* m = Param::NewManifold(b)) problem.SetManifold(blocks[b], m);
  }

  /// Ceres on `cost` (kDense or kVertexFeature) from T0 in the configured parameterisation.
  PoseEstimate RefineCeres(const Rigid3d& T0, RefinementCost cost, int max_iterations) {
    return options_.parameterization == PoseParameterization::kPascal3D
               ? RefineCeres<ceres_pose::Pascal3DParameterization>(T0, cost, max_iterations)
               : RefineCeres<ceres_pose::Se3Parameterization>(T0, cost, max_iterations);
  }

  template <typename Param>
  PoseEstimate RefineCeres(const Rigid3d& T0, RefinementCost cost, int max_iterations) {
    std::array<double, 4> b0{};
    std::array<double, 3> b1{};
    Param::FromPose(T0, b0.data(), b1.data());
    double* blocks[2] = {b0.data(), b1.data()};
    sampler_.emplace(image_.features);
    UpdateAssignment(T0, cost);
    ceres_pose::PoseLinearization<Param> lin;
    LinearizationCallback<Param> eval_cb;
    eval_cb.lin = &lin;
    eval_cb.blocks = blocks;
    ceres::Problem::Options popts;
    popts.evaluation_callback = &eval_cb;
    ceres::Problem problem(popts);
    AddResiduals<Param>(problem, blocks, cost, &lin);
    RefinementCallback<Param> iter_cb;
    iter_cb.self = this;
    iter_cb.blocks = blocks;
    iter_cb.cost = cost;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = max_iterations;
    so.num_threads = 1;
    so.update_state_every_iteration = true;
    so.callbacks.push_back(&iter_cb);
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    PoseEstimate e;
    e.T_cam_obj = ceres_pose::ToPose<Param>(blocks);
    e.loss = Loss(e.T_cam_obj);
    e.iterations = static_cast<int>(summary.iterations.size());
    return e;
  }

  /// The reused vertex-score problem of a parameterisation (built once per mesh).
  template <typename Param>
  ceres::Problem& VertexScoreProblem() {
    auto& problem = std::is_same_v<Param, ceres_pose::Pascal3DParameterization> ? vs_->pascal : vs_->se3;
    if (!problem) {
      vs_->state.level = &pyramid_.level(0);
      vs_->state.sqrt_weight.assign(static_cast<std::size_t>(geometry_.size()), 0.0);
      problem = std::make_unique<ceres::Problem>();
      const auto blocks = vs_->Blocks();
      std::vector<double*> pb(blocks.begin(), blocks.begin() + Param::kNumBlocks);
      // One block of N residuals: a robust loss would act on its whole norm, so none.
      problem->AddResidualBlock(new ceres_pose::VertexScoreCost<Param>(&vs_->state), nullptr, pb);
      for (int b = 0; b < Param::kNumBlocks; ++b)
        if (ceres::Manifold* m = Param::NewManifold(b)) problem->SetManifold(blocks[static_cast<std::size_t>(b)], m);
    }
    return *problem;
  }

  /// The reused BFGS problem of a parameterisation: VertexScoreFunction on the shared state.
  template <typename Param>
  ceres::GradientProblem& VertexScoreGradientProblem() {
    constexpr bool kPascal = std::is_same_v<Param, ceres_pose::Pascal3DParameterization>;
    auto& problem = kPascal ? vs_->pascal_bfgs : vs_->se3_bfgs;
    if (!problem) {
      auto* f = new ceres_pose::VertexScoreFunction<Param>(&vs_->state);
      if constexpr (kPascal)
        problem = std::make_unique<ceres::GradientProblem>(f);
      else
        problem = std::make_unique<ceres::GradientProblem>(
            f, new ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>());
    }
    return *problem;
  }

  /// Coarse to fine: on each pyramid level (coarsest first) fix the weights at the current pose
  /// and minimise ½Σ r² there: BFGS on the reused GradientProblem, or LM on the reused Problem
  /// (its parameters in the member blocks).
  template <typename Param>
  PoseEstimate RefineVertexScore(const Rigid3d& T0) {
    const bool bfgs = options_.vertex_score_minimizer == VertexScoreMinimizer::kBfgs;
    const auto blocks = vs_->Blocks();
    ceres::GradientProblemSolver::Options bo;
    bo.line_search_direction_type = ceres::BFGS;
    bo.max_num_iterations = options_.level_iterations;
    bo.logging_type = ceres::SILENT;
    bo.minimizer_progress_to_stdout = false;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.max_num_iterations = options_.level_iterations;
    // Built (once) before the weights are set: building resets the state.
    ceres::Problem* lm = bfgs ? nullptr : &VertexScoreProblem<Param>();
    ceres::GradientProblem* gp = bfgs ? &VertexScoreGradientProblem<Param>() : nullptr;
    Param::FromPose(T0, blocks[0], blocks[1]);
    int iterations = 0;
    for (int l = pyramid_.NumLevels() - 1; l >= 0; --l) {
      vs_->state.level = &pyramid_.level(l);
      if (vs_->state.UpdateWeights(ceres_pose::ToPose<Param>(blocks.data())) == 0) break;
      if (bfgs) {
        ceres::GradientProblemSolver::Summary summary;
        ceres::Solve(bo, *gp, vs_->x.data(), &summary);
        iterations += static_cast<int>(summary.iterations.size());
      } else {
        ceres::Solver::Summary summary;
        ceres::Solve(so, lm, &summary);
        iterations += static_cast<int>(summary.iterations.size());
      }
    }
    PoseEstimate e;
    e.T_cam_obj = ceres_pose::ToPose<Param>(blocks.data());
    e.loss = -VertexScore<Dim>(pyramid_.level(0), geometry_, nmesh_->vertex_features, e.T_cam_obj);
    e.iterations = iterations;
    return e;
  }

  /// Covariance of (a, e, θ) from the level-0 vertex-score problem at T.
  Eigen::Vector3d VertexScoreCovariance(const Rigid3d& T) {
    using Param = ceres_pose::Pascal3DParameterization;
    ceres::Problem& problem = VertexScoreProblem<Param>();
    Param::FromPose(T, vs_->x.data(), nullptr);
    vs_->state.level = &pyramid_.level(0);
    const int m = vs_->state.UpdateWeights(T);
    double cost = 0.0;
    problem.Evaluate(ceres::Problem::EvaluateOptions{}, &cost, nullptr, nullptr, nullptr);
    return CovarianceOf(problem, cost, m);
  }

  Eigen::Vector3d CovarianceOf(ceres::Problem& problem, double cost, int m) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> pairs{{vs_->x.data(), vs_->x.data()}};
    Eigen::Vector3d out = Eigen::Vector3d::Constant(std::nan(""));
    if (!cov.Compute(pairs, &problem)) return out;
    Eigen::Matrix<double, 4, 4, Eigen::RowMajor> c;
    cov.GetCovarianceBlock(vs_->x.data(), vs_->x.data(), c.data());
    const double sigma2 = m > 4 ? 2.0 * cost / (m - 4) : std::nan("");
    for (int k = 0; k < 3; ++k) out[k] = std::sqrt(c(k, k) * sigma2) * 180.0 / std::numbers::pi;
    return out;
  }

  /// The exact loss L at the pose (R, t), given as Jets over N parameters x (re-rasterised
  /// there), and ∂L/∂x into `grad` (N; may be null). The left-perturbation gradient (∇_ρ, ∇_φ) of
  /// vmf.hpp maps to x by ∂L/∂x_k = ∇_ρ · (∂t/∂x_k − φ_k × t) + ∇_φ · φ_k, φ_k = vee(∂R/∂x_k Rᵀ).
  template <int N>
  double LossAndGradientOf(const ceres_pose::Mat3<ceres::Jet<double, N>>& R,
                         const ceres_pose::Vec3<ceres::Jet<double, N>>& t, double* grad) {
    Eigen::Matrix3d Rd;
    Eigen::Vector3d td;
    for (int i = 0; i < 3; ++i) {
      td[i] = t[i].a;
      for (int j = 0; j < 3; ++j) Rd(i, j) = R(i, j).a;
    }
    const Rigid3d T(Rd, td);
    Rasterize(T, raster_);
    Eigen::Matrix<double, 6, 1> g6;
    const double loss = EvaluateLossAndGradient<Dim>(image_, raster_, *nmesh_, T, camera_, grad ? &g6 : nullptr);
    if (!grad) return loss;
    for (int k = 0; k < N; ++k) {
      Eigen::Matrix3d dR;
      Eigen::Vector3d dt;
      for (int i = 0; i < 3; ++i) {
        dt[i] = t[i].v[k];
        for (int j = 0; j < 3; ++j) dR(i, j) = R(i, j).v[k];
      }
      const Eigen::Matrix3d W = dR * Rd.transpose();
      const Eigen::Vector3d phi(W(2, 1), W(0, 2), W(1, 0));
      const Eigen::Vector3d rho = dt - phi.cross(td);
      grad[k] = g6.head<3>().dot(rho) + g6.tail<3>().dot(phi);
    }
    return loss;
  }

  /// L and ∂L/∂x in a parameterisation's x (its blocks stored one after the other).
  template <typename Param>
  struct DenseLossFunction final : ceres::FirstOrderFunction {
    explicit DenseLossFunction(PoseEstimator* estimator) : self(estimator) {}
    PoseEstimator* self;
    [[nodiscard]] int NumParameters() const override { return Param::kNumParams; }
    bool Evaluate(const double* x, double* cost, double* gradient) const override {
      *cost = self->template LossAndGradient<Param>(x, gradient);
      return std::isfinite(*cost);
    }
  };

  /// BFGS on the exact loss L from T0 (dense_polish_iterations). L is only piecewise smooth:
  /// faces change between evaluations, so the Wolfe search seldom meets its curvature condition
  /// and spent up to Ceres' default 20 evaluations on one step; 4 give the same accuracy at half
  /// the evaluations (≈ 12 for 5 iterations).
  template <typename Param>
  PoseEstimate PolishDense(const Rigid3d& T0) {
    std::array<double, Param::kNumParams> x{};
    Param::FromPose(T0, x.data(), x.data() + Param::kBlockSizes[0]);
    auto* f = new DenseLossFunction<Param>(this);
    std::unique_ptr<ceres::GradientProblem> problem;
    if constexpr (std::is_same_v<Param, ceres_pose::Se3Parameterization>)
      problem = std::make_unique<ceres::GradientProblem>(
          f, new ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>());
    else
      problem = std::make_unique<ceres::GradientProblem>(f);
    ceres::GradientProblemSolver::Options so;
    so.line_search_direction_type = ceres::BFGS;
    so.max_num_iterations = options_.dense_polish_iterations;
    so.max_num_line_search_step_size_iterations = 4;
    so.logging_type = ceres::SILENT;
    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(so, *problem, x.data(), &summary);
    const double* blocks[2] = {x.data(), x.data() + Param::kBlockSizes[0]};
    PoseEstimate e;
    e.T_cam_obj = ceres_pose::ToPose<Param>(blocks);
    e.loss = Loss(e.T_cam_obj);
    e.iterations = static_cast<int>(summary.iterations.size());
    return e;
  }

  /// NeMo's Adam on (C, θ) with the exact loss and its gradient, re-rasterising every step.
  PoseEstimate RefineAdam(const Rigid3d& T0) {
    const auto& a = options_.adam;
    const Pascal3DViewpointd vp0 = PoseToViewpoint(T0);
    Eigen::Vector4d x;  // C_x, C_y, C_z, θ
    // Not `x << C, θ`: GCC 12 with AVX reads that 3-vector temporary as a 4-wide load (-Warray-bounds).
    x.head<3>() = ViewpointCameraCentre(vp0);
    x[3] = vp0.theta;
    Eigen::Vector4d m = Eigen::Vector4d::Zero(), v = Eigen::Vector4d::Zero();
    double lr = a.lr;
    for (int step = 0; step < a.steps; ++step) {
      if (step > 0 && step % a.decay_every == 0) lr *= a.decay;
      using J = ceres::Jet<double, 4>;
      const J C0(x[0], 0), C1(x[1], 1), C2(x[2], 2), th(x[3], 3);
      ceres_pose::Mat3<J> R;
      ceres_pose::Vec3<J> t;
      using std::atan2;
      using std::hypot;
      using std::sqrt;
      const J d = sqrt(C0 * C0 + C1 * C1 + C2 * C2);
      ceres_pose::ViewpointPoseMatrices(atan2(C0, -C1), atan2(C2, sqrt(C0 * C0 + C1 * C1)), th, d, R, t);
      Eigen::Vector4d g;
      LossAndGradientOf<4>(R, t, g.data());
      m = a.beta1 * m + (1 - a.beta1) * g;
      v = a.beta2 * v + (1 - a.beta2) * g.cwiseProduct(g);
      const double bc1 = 1 - std::pow(a.beta1, step + 1), bc2 = 1 - std::pow(a.beta2, step + 1);
      x -= lr * (m / bc1).cwiseQuotient(((v / bc2).cwiseSqrt().array() + a.epsilon).matrix());
    }
    const double d = x.head<3>().norm();
    const Pascal3DViewpointd vp{std::atan2(x[0], -x[1]), std::atan2(x[2], std::hypot(x[0], x[1])), x[3], d};
    PoseEstimate e;
    e.T_cam_obj = ViewpointToPose(vp);
    e.loss = Loss(e.T_cam_obj);
    e.iterations = a.steps;
    return e;
  }

  /// Std of azimuth/elevation/theta (degrees) from ceres::Covariance of the PASCAL3D+ parameters
  /// at T, with the refinement cost (faces and visibility of T).
  Eigen::Vector3d Covariance(const Rigid3d& T) {
    using Param = ceres_pose::Pascal3DParameterization;
    std::array<double, 4> b0{};
    Param::FromPose(T, b0.data(), nullptr);
    double* blocks[2] = {b0.data(), nullptr};
    sampler_.emplace(image_.features);
    UpdateAssignment(T, options_.cost);
    ceres::Problem problem;
    AddResiduals<Param>(problem, blocks, options_.cost, nullptr);
    double cost = 0.0;
    problem.Evaluate(ceres::Problem::EvaluateOptions{}, &cost, nullptr, nullptr, nullptr);
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> pairs{{b0.data(), b0.data()}};
    Eigen::Vector3d out = Eigen::Vector3d::Constant(std::nan(""));
    if (!cov.Compute(pairs, &problem)) return out;
    Eigen::Matrix<double, 4, 4, Eigen::RowMajor> c;
    cov.GetCovarianceBlock(b0.data(), b0.data(), c.data());
    const int m = problem.NumResiduals();
    const double sigma2 = m > 4 ? 2.0 * cost / (m - 4) : std::nan("");
    for (int k = 0; k < 3; ++k) out[k] = std::sqrt(c(k, k) * sigma2) * 180.0 / std::numbers::pi;
    return out;
  }

  Options options_;
  std::vector<Pascal3DViewpointd> grid_;
  RasterOptions raster_options_;
  const NeuralMesh<Scalar, Dim>* nmesh_ = nullptr;
  PinholeCamera<double> camera_;
  PinholeCamera<float> camera_f_;
  LikelihoodImage image_;
  RasterBuffers raster_, refine_raster_;
  std::vector<ScoredViewpoint> best_;
  std::vector<std::uint8_t> visible_;
  std::optional<BilinearSampler<float>> sampler_;
  ceres_pose::DenseState dense_state_;
  // Vertex-score path: geometry of the last mesh, the image's gain pyramid, grid GEMM workspace,
  // one reused Problem (LM, covariance) and GradientProblem (BFGS) per parameterisation, both
  // over the member parameters. They point at the state and the parameters, so these live on
  // the heap (stable across moves).
  struct VertexScoreWorkspace {
    ceres_pose::VertexScoreState state;
    /// The parameters, one block after the other: block 0 (4 values in both parameterisations)
    /// then the SE(3) translation; what the GradientProblem sees as one x.
    std::array<double, 7> x{};
    static_assert(ceres_pose::Pascal3DParameterization::kBlockSizes[0] == 4 &&
                  ceres_pose::Se3Parameterization::kBlockSizes[0] == 4);
    [[nodiscard]] std::array<double*, 2> Blocks() { return {x.data(), x.data() + 4}; }
    std::unique_ptr<ceres::Problem> pascal, se3;                   // LM, covariance
    std::unique_ptr<ceres::GradientProblem> pascal_bfgs, se3_bfgs;  // BFGS
  };
  VertexGeometry geometry_;
  VertexGainPyramid pyramid_;
  GridScoreWorkspace grid_ws_;
  std::unique_ptr<VertexScoreWorkspace> vs_ = std::make_unique<VertexScoreWorkspace>();
};

}  // namespace dinemo
