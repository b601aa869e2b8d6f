#pragma once
/// \file
/// What PoseEstimator is configured with and what it returns: the refinement choices, NeMo's Adam
/// settings, PoseEstimatorOptions and PoseEstimate. Eigen only (no Ceres header), so that a
/// consumer of the compiled estimator parses nothing of Ceres.

#include <Eigen/Core>
#include <cmath>
#include <string_view>

#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/likelihood/options.hpp"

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

/// Whether the inputs determined the pose. Anything but kOk means they did not: the pose is still
/// the likelihood's best, and callers should not trust it (the CLI flags it and warns).
///  - kNoForeground: a mask was given and it is empty;
///  - kNoFeatureContrast: every pixel has the same feature (a blank image, an all-zero map);
///  - kOutsideView: the estimated object centre projects outside the image or behind the camera
///    (a principal point far from the image, for one).
enum class EstimateStatus { kOk, kNoForeground, kNoFeatureContrast, kOutsideView };

[[nodiscard]] constexpr std::string_view ToString(EstimateStatus s) {
  switch (s) {
    case EstimateStatus::kOk: return "ok";
    case EstimateStatus::kNoForeground: return "no_foreground";
    case EstimateStatus::kNoFeatureContrast: return "no_feature_contrast";
    case EstimateStatus::kOutsideView: return "outside_view";
  }
  return "unknown";
}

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
  EstimateStatus status = EstimateStatus::kOk;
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

/// PoseEstimator's configuration (also spelled `PoseEstimator<>::Options`). Check() names the
/// first field out of range.
struct PoseEstimatorOptions {
  LikelihoodOptions likelihood;
  ViewpointGridOptions grid;
  int num_refine = 1;  ///< best grid hypotheses refined; the lowest final loss wins
  Optimizer optimizer = Optimizer::kCeres;
  RefinementCost cost = RefinementCost::kVertexScore;
  InitScoring init_scoring = InitScoring::kVertexScore;
  int pyramid_levels = 3;        ///< vertex score: levels 0 (full) .. pyramid_levels − 1 (coarsest)
  /// Fewer levels are used where the coarsest would have a short side below this many pixels:
  /// there the masked gain is one blob, and the fixed-weight refinement pulls every vertex
  /// inwards until the object shrinks away.
  int min_level_size = 8;
  int init_level = -1;           ///< vertex-score grid ranking level (−1: the coarsest)
  /// Vertex-score grid ranking with every s-th template vertex (ScoreViewpointsByVertices): the
  /// coarsest level has far fewer pixels than the template has vertices. A stride above 1 is
  /// cheaper and loses accuracy on image features (docs/benchmarks.md), so the default keeps
  /// every vertex.
  int init_vertex_stride = 1;
  int level_iterations = 10;     ///< vertex score: Ceres iterations per pyramid level
  /// kDinemo without a mask: rank and refine with the clamped gain max(⟨F, C⟩ − c, 0) instead
  /// of the silhouette Z's linear one, which charges every occluded pixel the object covers
  /// (vertex_score.hpp), so that occluders do not push the pose away. Features whose clutter
  /// score is close to ⟨F, C⟩ on the object lose a little accuracy with it (docs/benchmarks.md).
  /// The reported loss keeps the silhouette Z.
  bool clamp_unmasked_gain = true;
  /// The vertex-score residuals √w (K − g) stay large at the optimum, where Gauss–Newton's JᵀJ is
  /// a poor Hessian; BFGS builds the curvature from gradients and converges in fewer iterations
  /// under occlusion (docs/benchmarks.md).
  VertexScoreMinimizer vertex_score_minimizer = VertexScoreMinimizer::kBfgs;
  /// Vertex score: BFGS iterations (ceres::GradientProblemSolver) on the exact likelihood loss L
  /// from each polished hypothesis (polished_hypotheses), re-rasterising at every evaluation (0:
  /// none). The vertex score is a surrogate whose optimum lies away from L's on features computed
  /// from images; the polish moves the estimate to L's, and on the demo's meshes many polishes use
  /// the whole budget (docs/benchmarks.md, "Pose precision on image features").
  int dense_polish_iterations = 12;
  /// Vertex score, with a mask: every polish is followed, from its end, by a second BFGS run on
  /// the silhouette-smoothed loss (PoseLoss::SmoothLossAndGradient) that ends as a runner-up's
  /// does (runner_up_stall_limit); its pose is kept where its exact L is lower. L's analytic
  /// gradient misses what L gains or loses as the silhouette covers or uncovers pixels, so the
  /// polish stops on slopes; the smoothed loss's gradient includes that term. Without a mask it
  /// does not run: there L's lower minima under occlusion lie away from the truth. Off by default:
  /// on the demo's meshes it gains most on the baseline meshes and loses on the chairs, at a cost
  /// above a tenth of Adam's on the classical meshes (docs/benchmarks.md, "Pose precision on
  /// image features").
  bool silhouette_polish = false;
  /// Vertex score: how many of the refined hypotheses, best vertex score first, are polished; the
  /// lowest exact loss L of the polished ones wins. The surrogate ranks the refined hypotheses
  /// unlike L: after the polish, L often prefers another than S's best (docs/benchmarks.md).
  /// 1 polishes the vertex-score winner only; num_refine or more polishes all.
  int polished_hypotheses = 2;
  /// Vertex score: the polish of every polished hypothesis but the vertex-score winner ends after
  /// this many line searches that use all their evaluations (0: no such end). There L is kinked
  /// (faces change between evaluations) and the steps are a small fraction of BFGS's. That polish
  /// only has to tell whether the hypothesis beats the winner, so it stops early; the winner's
  /// polish is never cut (docs/benchmarks.md, "Pose precision on image features").
  int runner_up_stall_limit = 2;
  /// Vertex score: after the polishes, L at the winner's viewpoint moved by ± this many degrees in
  /// azimuth, elevation and in-plane rotation (ProbeViewpoints, six evaluations of L); where the
  /// lowest of them is below the winner's L, that pose is polished as a runner-up and wins. On
  /// features computed from images L has minima a few degrees apart, and the polish ends in the
  /// nearest; NeMo's Adam, with its 300 steps, reaches lower ones (docs/benchmarks.md, "Pose
  /// precision on image features"). 0: no probes.
  double viewpoint_probe_degrees = 3.0;
  /// Vertex score: probe rounds, each from the last round's winner, while a probe lowers L.
  int viewpoint_probe_rounds = 1;
  /// Vertex score: after the probes, where the winner's distance lies beyond this factor of the
  /// grid's (above grid.distance · f or below grid.distance / f), the winner moved to the grid's
  /// distance along its ray (PoseAtDistance, core/viewpoint.hpp) is polished as a runner-up and
  /// wins where its L is lower. The grid's distance is the estimator's prior of the object's
  /// distance (NeMo's crops bring objects to 5). Under occlusion the vertex-score stage can move
  /// the distance by a third and the polish does not bring it back; Adam, which starts at the
  /// grid's distance too, stays near it (docs/benchmarks.md, "Pose precision on image features").
  /// 0: never.
  double distance_reset_factor = 1.2;
  /// Vertex score, with a mask only: after the distance reset, up to this many steps of
  /// CoarseDescent (ceres/dense_polish.hpp) on L from the winner, differences of
  /// coarse_descent_degrees in azimuth, elevation, in-plane rotation and log-distance; the pose
  /// it reaches is polished as a runner-up and wins where its L is lower. L's analytic gradient
  /// misses what L gains as silhouette pixels change, so the polish stops on slopes that the
  /// differences see. Without a mask L's lower minima under occlusion lie away from the truth
  /// (the simulated benchmark loses there), so it does not run. Off by default: on the demo's
  /// meshes it gains at π/18 and in MedErr on most, at a cost beyond a tenth of Adam's
  /// (docs/benchmarks.md, "Pose precision on image features"). Its first step evaluates the
  /// probes' six poses too, so it is meant with viewpoint_probe_degrees 0. 0: off.
  int coarse_descent_steps = 0;
  double coarse_descent_degrees = 3.0;  ///< the coarse descent's first difference scale
  /// Vertex score: also try the winner's three confused viewpoints (front/back, left/right and
  /// both; ConfusedViewpoint, core/viewpoint.hpp), each as it is and refined on the vertex score,
  /// polish those six as the runners-up, and keep whichever pose has the lowest exact loss L. It
  /// helps where L prefers the truth but the search misses it (semantic features); where L itself
  /// scores the flip better (the classical-feature meshes of docs/benchmarks.md) it adds flips, so
  /// it is off by default.
  bool refine_confusions = false;
  PoseParameterization parameterization = PoseParameterization::kPascal3D;
  RobustLoss robust_loss = RobustLoss::kNone;
  double robust_scale = 0.5;     ///< Huber/Cauchy scale on the residual
  int max_iterations = 50;       ///< Ceres iterations per hypothesis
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
    DINEMO_CHECK(polished_hypotheses >= 1, source, ".polished_hypotheses must be >= 1, got ", polished_hypotheses);
    DINEMO_CHECK(runner_up_stall_limit >= 0, source, ".runner_up_stall_limit must be >= 0, got ",
                 runner_up_stall_limit);
    DINEMO_CHECK(viewpoint_probe_degrees >= 0 && viewpoint_probe_degrees < 90, source,
                 ".viewpoint_probe_degrees must be 0 or in (0, 90), got ", viewpoint_probe_degrees);
    DINEMO_CHECK(viewpoint_probe_rounds >= 0, source, ".viewpoint_probe_rounds must be >= 0, got ",
                 viewpoint_probe_rounds);
    DINEMO_CHECK(distance_reset_factor == 0 || (distance_reset_factor > 1 && std::isfinite(distance_reset_factor)),
                 source, ".distance_reset_factor must be 0 or finite and > 1, got ", distance_reset_factor);
    DINEMO_CHECK(coarse_descent_steps >= 0, source, ".coarse_descent_steps must be >= 0, got ", coarse_descent_steps);
    DINEMO_CHECK(coarse_descent_degrees > 0 && coarse_descent_degrees < 90, source,
                 ".coarse_descent_degrees must be in (0, 90), got ", coarse_descent_degrees);
    DINEMO_CHECK(min_level_size >= 1, source, ".min_level_size must be >= 1, got ", min_level_size);
    DINEMO_CHECK(robust_scale > 0 && std::isfinite(robust_scale), source, ".robust_scale must be > 0");
    DINEMO_CHECK(num_threads >= 0, source, ".num_threads must be >= 0");
    DINEMO_CHECK(visibility_rel_tol >= 0, source, ".visibility_rel_tol must be >= 0");
  }
};

}  // namespace dinemo
