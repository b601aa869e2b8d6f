#pragma once
/// \file
/// Definitions of PoseEstimator (pose_estimator.hpp). Included by that header when header-only;
/// in static mode compiled into dinemo::ceres_static, and included by a consumer only to
/// instantiate another configuration (a fixed Dim).

#include <algorithm>
#include <chrono>
#include <vector>

#include "dinemo/ceres/adam.hpp"
#include "dinemo/ceres/dense_polish.hpp"
#include "dinemo/ceres/dense_refiner.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/ceres/vertex_score_refiner.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/likelihood/init_grid.hpp"
#include "dinemo/likelihood/pose_loss.hpp"
#include "dinemo/likelihood/vertex_score.hpp"
#include "dinemo/likelihood/vmf.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

namespace detail {
/// EstimateStatus of an estimate from its inputs (pose_estimator_options.hpp). Feature contrast is
/// the mean squared distance of the pixels' features from their mean; below 1e-10 the map is flat.
template <typename Scalar>
EstimateStatus DegenerateInput(const FeatureMap<Scalar>& features, const PinholeCamera<double>& camera,
                               const std::vector<std::uint8_t>* mask, const Rigid3d& T_cam_obj) {
  if (mask && std::none_of(mask->begin(), mask->end(), [](std::uint8_t m) { return m != 0; }))
    return EstimateStatus::kNoForeground;
  const auto view = features.View();
  const Eigen::Index n = Eigen::Index(features.height()) * features.width(), d = features.dim();
  const Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>> F(view.data, d, n);  // D × HW
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(d);
  for (Eigen::Index p = 0; p < n; ++p) mean += F.col(p).template cast<double>();
  if (n) mean /= double(n);
  // The squared distances are ≥ 0, so their partial sum decides as soon as it passes n·1e-10:
  // after a few pixels of an ordinary map, where the whole sum would be a second pass.
  const double threshold = 1e-10 * double(n);
  double sum = 0.0;
  Eigen::Index p = 0;
  while (p < n && !(sum > threshold)) sum += (F.col(p++).template cast<double>() - mean).squaredNorm();
  if (!(sum > threshold)) return EstimateStatus::kNoFeatureContrast;
  const Eigen::Vector3d c = T_cam_obj.translation();
  if (!(c.z() > 0)) return EstimateStatus::kOutsideView;
  const Eigen::Vector2d uv = camera.Project(c);
  if (!(uv.x() >= 0 && uv.x() <= camera.width && uv.y() >= 0 && uv.y() <= camera.height))
    return EstimateStatus::kOutsideView;
  return EstimateStatus::kOk;
}
}  // namespace detail

/// Everything an estimate reuses from the last one: the grid, the prepared image, the vertex-score
/// geometry and pyramid, the grid-ranking workspace and the refiners.
template <typename Scalar, int Dim>
struct PoseEstimator<Scalar, Dim>::Workspace {
  std::vector<Pascal3DViewpointd> grid;
  RasterOptions raster_options;
  LikelihoodImage image;
  RasterBuffers raster;
  std::vector<ScoredViewpoint> best;
  VertexGeometry geometry;
  VertexGainPyramid pyramid;
  GridScoreWorkspace grid_ws;
  VertexScoreRefiner vertex_score;
  DenseRefiner<Dim> dense;
};

template <typename Scalar, int Dim>
PoseEstimator<Scalar, Dim>::PoseEstimator(Options options)
    : options_(std::move(options)), ws_(std::make_unique<Workspace>()) {
  options_.Check();
  ws_->grid = ViewpointGrid(options_.grid);
  ws_->raster_options.num_threads = options_.num_threads;
}
template <typename Scalar, int Dim>
PoseEstimator<Scalar, Dim>::PoseEstimator(const PoseEstimator& other) : PoseEstimator(other.options_) {}
template <typename Scalar, int Dim>
PoseEstimator<Scalar, Dim>& PoseEstimator<Scalar, Dim>::operator=(const PoseEstimator& other) {
  if (this != &other) *this = PoseEstimator(other.options_);
  return *this;
}
template <typename Scalar, int Dim>
PoseEstimator<Scalar, Dim>::PoseEstimator(PoseEstimator&&) noexcept = default;
template <typename Scalar, int Dim>
PoseEstimator<Scalar, Dim>& PoseEstimator<Scalar, Dim>::operator=(PoseEstimator&&) noexcept = default;
template <typename Scalar, int Dim>
PoseEstimator<Scalar, Dim>::~PoseEstimator() = default;

template <typename Scalar, int Dim>
PoseEstimate PoseEstimator<Scalar, Dim>::Estimate(const NeuralMesh<Scalar, Dim>& nmesh,
                                                  const FeatureMap<Scalar>& features,
                                                  const PinholeCamera<double>& camera,
                                                  const std::vector<std::uint8_t>* mask) {
  const auto t0 = std::chrono::steady_clock::now();
  camera.Check("PoseEstimator::Estimate camera");
  DINEMO_CHECK(camera.width == features.width() && camera.height == features.height(),
               "PoseEstimator::Estimate: camera is ", camera.width, "x", camera.height,
               " but the feature map is ", features.width(), "x", features.height());
  DINEMO_CHECK(nmesh.FeatureDim() == features.dim(), "PoseEstimator::Estimate: neural mesh has D = ",
               nmesh.FeatureDim(), " but the feature map has D = ", features.dim());
  Workspace& w = *ws_;
  const Options& o = options_;
  w.image.template Prepare<Dim>(features.View(), nmesh.background_features, o.likelihood, mask);
  PoseLoss<Dim> loss(nmesh, w.image, camera, w.raster_options);

  const bool vertex_score = o.optimizer == Optimizer::kCeres && o.cost == RefinementCost::kVertexScore;
  // The covariance of the vertex-score cost needs the pyramid too (also after Adam).
  const bool vertex_score_covariance = o.compute_covariance && o.cost == RefinementCost::kVertexScore;
  if (vertex_score || vertex_score_covariance || o.init_scoring == InitScoring::kVertexScore) {
    w.geometry.Compute(nmesh.mesh);  // one pass over the faces
    w.pyramid.Build(w.image, camera, PyramidLevelsFor(camera), o.clamp_unmasked_gain);
    w.vertex_score.Bind(w.geometry, nmesh.vertex_features.data(), w.pyramid);
  }

  // Grid ranking.
  const auto k = static_cast<std::size_t>(o.num_refine);
  if (o.init_scoring == InitScoring::kVertexScore) {
    const int top = w.pyramid.NumLevels() - 1;
    const int l = o.init_level < 0 ? top : std::min(o.init_level, top);
    ScoreViewpointsByVertices<Dim>(w.pyramid.level(l), w.geometry, nmesh.vertex_features, w.grid, k, w.grid_ws,
                                   w.best, o.init_vertex_stride);
  } else {
    ScoreViewpoints<Dim>(w.image, nmesh, w.grid, k,
                         [&](const Rigid3d& T, RasterBuffers& out) { loss.RasterizeInto(T, out); }, w.raster, w.best);
  }

  // Refinement of each hypothesis.
  const auto vertex_loss = [&](const Rigid3d& T) {
    return -VertexScore<Dim>(w.pyramid.level(0), w.geometry, nmesh.vertex_features, T);
  };
  const ceres_pose::PoseChart chart(o.parameterization);
  // Dense polish of `e` (its loss the exact L), kept where it lowers L; nothing without iterations.
  // With silhouette_polish and a mask, a polish of the smoothed loss from its end, kept where it
  // lowers L: without a mask L's lower minima under occlusion lie away from the truth.
  const auto polish = [&](PoseEstimate& e, int stall_limit) {
    if (o.dense_polish_iterations == 0) return;
    PoseEstimate polished = PolishDense(loss, chart, e.T_cam_obj, o.dense_polish_iterations, stall_limit);
    if (o.silhouette_polish && mask) {
      PoseEstimate smooth = PolishDense(loss, chart, polished.T_cam_obj, o.dense_polish_iterations,
                                        o.runner_up_stall_limit, /*smooth=*/true);
      if (smooth.loss < polished.loss) {
        smooth.iterations += polished.iterations;
        polished = smooth;
      }
    }
    if (polished.loss < e.loss) {
      polished.iterations += e.iterations;
      e = polished;
    }
  };
  // Each hypothesis refined; its loss is what refined poses are compared by: the dense loss, or
  // on the vertex-score path −S on level 0 (cheap; the exact L of the polished ones comes below).
  std::vector<PoseEstimate> refined;
  refined.reserve(w.best.size());
  for (const auto& hypothesis : w.best) {
    PoseEstimate e;
    const Rigid3d T0 = ViewpointToPose(hypothesis.viewpoint);
    const double loss0 = vertex_score ? vertex_loss(T0)
                         : o.init_scoring == InitScoring::kDense ? hypothesis.loss
                                                                 : loss.Loss(T0);
    if (o.optimizer == Optimizer::kAdam) {
      e = RefineAdam(loss, T0, o.adam);
    } else if (vertex_score) {
      e = w.vertex_score.Refine(chart, T0, o.level_iterations, o.vertex_score_minimizer);
      e.loss = vertex_loss(e.T_cam_obj);
    } else {
      e = w.dense.Refine(loss, T0, o.cost, o);
    }
    // Never worse than the hypothesis itself (the refined cost is a surrogate of the loss).
    if (loss0 < e.loss) {
      e.T_cam_obj = T0;
      e.loss = loss0;
    }
    refined.push_back(e);
  }
  // Best first; stable, so that ties keep the grid's order.
  std::stable_sort(refined.begin(), refined.end(),
                   [](const PoseEstimate& a, const PoseEstimate& b) { return a.loss < b.loss; });
  PoseEstimate result = refined.front();

  if (vertex_score) {
    // The best polished_hypotheses by S, polished and compared by the exact loss L. Only the
    // vertex-score winner's polish runs to its iteration limit.
    const std::size_t polished =
        o.dense_polish_iterations > 0 ? std::min<std::size_t>(refined.size(), std::size_t(o.polished_hypotheses)) : 0;
    // A candidate scored by L, polished as a runner-up, and the winner where its L is lower.
    const auto challenge = [&](PoseEstimate e) {
      e.loss = loss.Loss(e.T_cam_obj);
      polish(e, o.runner_up_stall_limit);
      if (e.loss < result.loss) result = e;
    };
    // A pose whose L is already below the winner's, polished as a runner-up (which never raises
    // L) and made the winner.
    const auto promote = [&](PoseEstimate e) {
      e.iterations = result.iterations;
      polish(e, o.runner_up_stall_limit);
      result = e;
    };
    result.loss = loss.Loss(result.T_cam_obj);
    polish(result, 0);
    for (std::size_t i = 1; i < polished; ++i) challenge(refined[i]);
    // Viewpoint probes around the winner; a lower one is polished as the runners-up are.
    for (int round = 0; o.viewpoint_probe_degrees > 0 && round < o.viewpoint_probe_rounds; ++round) {
      PoseEstimate probe = ProbeViewpoints(loss, result.T_cam_obj, o.viewpoint_probe_degrees);
      if (!(probe.loss < result.loss)) break;
      promote(probe);
    }
    // The winner at the grid's distance, where the refinement left it far from that prior.
    if (o.distance_reset_factor > 0) {
      const double norm = result.T_cam_obj.translation().norm(), d = o.grid.distance;
      if (norm > 0 && (norm > d * o.distance_reset_factor || norm * o.distance_reset_factor < d)) {
        PoseEstimate reset;
        reset.T_cam_obj = PoseAtDistance(result.T_cam_obj, d);
        reset.iterations = result.iterations;
        challenge(reset);
      }
    }
    // A coarse descent from the winner, where the mask makes L's lower minima trustworthy.
    if (o.coarse_descent_steps > 0 && mask) {
      const PoseEstimate descended =
          CoarseDescent([&](const Rigid3d& T) { return loss.Loss(T); }, result.T_cam_obj, result.loss,
                        o.coarse_descent_degrees, o.coarse_descent_steps);
      if (descended.iterations > 0) promote(descended);  // it lowered L
    }
    // The winner's confused viewpoints, each as it is and refined on the vertex score (which finds
    // the basin on some meshes and leaves it on others), polished as the runners-up are, and
    // compared by the exact loss.
    if (o.refine_confusions) {
      const Pascal3DViewpointd vp = PoseToViewpoint(result.T_cam_obj);
      const Eigen::Vector3d t_cam_obj = result.T_cam_obj.translation();
      for (PoseConfusion c :
           {PoseConfusion::kFrontBack, PoseConfusion::kLeftRight, PoseConfusion::kFrontBackLeftRight}) {
        PoseEstimate confused;
        confused.T_cam_obj = ViewpointRotationAt(ConfusedViewpoint(vp, c), t_cam_obj);
        challenge(confused);
        challenge(w.vertex_score.Refine(chart, confused.T_cam_obj, o.level_iterations, o.vertex_score_minimizer));
      }
    }
  }

  result.viewpoint = PoseToViewpoint(result.T_cam_obj);
  result.score = -result.loss;
  result.status = detail::DegenerateInput(features, camera, mask, result.T_cam_obj);
  // Covariance. Where the inputs do not determine the pose its spread is not measured either (a
  // flat map gives a flat loss and standard deviations of 1e8 degrees): it stays NaN.
  if (o.compute_covariance && result.status == EstimateStatus::kOk)
    result.covariance = vertex_score_covariance ? w.vertex_score.Covariance(result.T_cam_obj)
                                                : w.dense.Covariance(loss, result.T_cam_obj, o.cost, o);
  result.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace dinemo
