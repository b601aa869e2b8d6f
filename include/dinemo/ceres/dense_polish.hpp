#pragma once
/// \file
/// Dense polish: BFGS (ceres::GradientProblemSolver) on the exact likelihood loss L from a pose,
/// in a pose parameterisation; the viewpoint probes around a polished pose; and the coarse
/// descent, a finite-difference descent on L at a scale of degrees.

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>

#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/ceres/pose_loss_gradient.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/likelihood/pose_loss.hpp"

namespace dinemo {

/// L and ∂L/∂x in a parameterisation's x (its blocks stored one after the other).
template <int Dim>
class DenseLossFunction final : public ceres::FirstOrderFunction {
 public:
  DenseLossFunction(PoseLoss<Dim>* loss, const ceres_pose::PoseChart& chart, bool smooth = false)
      : loss_(loss), chart_(chart), smooth_(smooth) {}
  [[nodiscard]] int NumParameters() const override { return chart_.NumParams(); }
  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    *cost = LossAndGradientIn(*loss_, chart_, x, gradient, smooth_);
    return std::isfinite(*cost);
  }

 private:
  PoseLoss<Dim>* loss_;
  ceres_pose::PoseChart chart_;
  bool smooth_;
};

/// Evaluations of L per line search of the polish.
inline constexpr int kPolishLineSearchEvaluations = 4;

/// Ends a Ceres line-search minimisation after `limit` iterations whose line search used
/// kPolishLineSearchEvaluations evaluations (0: never).
class PolishStallStop final : public ceres::IterationCallback {
 public:
  explicit PolishStallStop(int limit) : left_(limit) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (left_ > 0 && s.iteration > 0 && s.line_search_function_evaluations >= kPolishLineSearchEvaluations &&
        --left_ == 0)
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    return ceres::SOLVER_CONTINUE;
  }

 private:
  int left_;
};

/// `iterations` of BFGS on L from T0 (with `smooth`, on the silhouette-smoothed loss,
/// PoseLoss::SmoothLossAndGradient); the result carries the exact L at the end point. L is only piecewise
/// smooth (faces change between evaluations), so the Wolfe search seldom meets its curvature
/// condition: the line search is capped at kPolishLineSearchEvaluations per step, which keeps the
/// accuracy of Ceres' default of 20 at a fraction of the evaluations (docs/benchmarks.md). With
/// `stall_limit` > 0 the polish also ends after that many line searches that used the cap.
template <int Dim>
PoseEstimate PolishDense(PoseLoss<Dim>& loss, const ceres_pose::PoseChart& chart, const Rigid3d& T0, int iterations,
                         int stall_limit = 0, bool smooth = false) {
  std::array<double, 7> x{};
  chart.FromPose(T0, x.data(), x.data() + chart.BlockSize(0));
  const auto problem = chart.NewGradientProblem(new DenseLossFunction<Dim>(&loss, chart, smooth));
  ceres::GradientProblemSolver::Options so;
  so.line_search_direction_type = ceres::BFGS;
  so.max_num_iterations = iterations;
  so.max_num_line_search_step_size_iterations = kPolishLineSearchEvaluations;
  so.logging_type = ceres::SILENT;
  PolishStallStop stall(stall_limit);
  if (stall_limit > 0) so.callbacks.push_back(&stall);
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(so, *problem, x.data(), &summary);
  const double* blocks[2] = {x.data(), x.data() + chart.BlockSize(0)};
  PoseEstimate e;
  e.T_cam_obj = chart.ToPose(blocks);
  e.loss = loss.Loss(e.T_cam_obj);
  e.iterations = static_cast<int>(summary.iterations.size());
  return e;
}

/// The lowest exact loss L of the six poses whose viewpoint (PoseToViewpoint) is T_cam_obj's with
/// its azimuth, elevation or in-plane rotation θ moved by ±`degrees`, the camera-frame translation
/// kept; the pose and its L, iterations 0. The first of equal losses wins, in the order azimuth −,
/// +, elevation −, +, θ −, +. Six evaluations of L, no gradient.
template <int Dim>
PoseEstimate ProbeViewpoints(PoseLoss<Dim>& loss, const Rigid3d& T_cam_obj, double degrees) {
  DINEMO_CHECK(degrees > 0 && degrees < 90, "ProbeViewpoints: degrees must be in (0, 90), got ", degrees);
  const Pascal3DViewpointd vp = PoseToViewpoint(T_cam_obj);
  const double step = degrees * (std::numbers::pi / 180.0);
  PoseEstimate best;
  best.loss = std::numeric_limits<double>::infinity();
  for (double Pascal3DViewpointd::*angle :
       {&Pascal3DViewpointd::azimuth, &Pascal3DViewpointd::elevation, &Pascal3DViewpointd::theta})
    for (const double sign : {-1.0, 1.0}) {
      Pascal3DViewpointd moved = vp;
      moved.*angle += sign * step;
      const Rigid3d T = ViewpointRotationAt(moved, T_cam_obj.translation());
      const double l = loss.Loss(T);
      if (l < best.loss) {
        best.T_cam_obj = T;
        best.loss = l;
      }
    }
  return best;
}

/// Halvings of the coarse descent's scale after a step that finds no lower loss.
inline constexpr int kCoarseDescentHalvings = 2;
/// Points of the coarse descent's line search: h, 2h, 4h and 8h along the descent direction.
inline constexpr int kCoarseDescentLineSteps = 4;

/// Descent on `loss` (any callable Rigid3d → double) from T0, whose loss is `loss0`, by central
/// differences at a scale h of `degrees`, in x = (azimuth, elevation, θ, log |t|) with θ the
/// in-plane rotation and t the camera-frame translation, which moves along its own ray. A step
/// evaluates the loss at x ± h·e_k (eight poses; the log-distance moves by h in radians), then
/// along −g, g the central-difference gradient, at h, 2h, 4h and 8h, stopping after the first
/// point past h that is not the step's lowest so far; the lowest pose of the step replaces x
/// where it lowers the loss. After a step that lowers nothing, h is halved, at most
/// kCoarseDescentHalvings times. At most `steps` steps, halvings included.
///
/// It exists because L's analytic gradient holds each pixel's face fixed (likelihood/vmf.hpp):
/// it misses what L gains or loses as silhouette pixels change, and on maps computed from images
/// BFGS stops on slopes that differences a few degrees wide still see (docs/benchmarks.md,
/// "Pose precision on image features"). Returns the last pose and its loss (never above
/// `loss0`); iterations is the number of steps that lowered it.
template <typename LossFn>
PoseEstimate CoarseDescent(LossFn&& loss, const Rigid3d& T0, double loss0, double degrees, int steps) {
  DINEMO_CHECK(degrees > 0 && degrees < 90, "CoarseDescent: degrees must be in (0, 90), got ", degrees);
  DINEMO_CHECK(steps >= 0, "CoarseDescent: steps must be >= 0, got ", steps);
  PoseEstimate cur;
  cur.T_cam_obj = T0;
  cur.loss = loss0;
  double h = degrees * (std::numbers::pi / 180.0);
  int halvings = 0;
  for (int step = 0; step < steps; ++step) {
    const Pascal3DViewpointd vp = PoseToViewpoint(cur.T_cam_obj);
    const Eigen::Vector3d t = cur.T_cam_obj.translation();
    const auto at = [&](const Eigen::Vector4d& dx) {
      Pascal3DViewpointd moved = vp;
      moved.azimuth += dx[0];
      moved.elevation += dx[1];
      moved.theta += dx[2];
      return ViewpointRotationAt(moved, t * std::exp(dx[3]));
    };
    Eigen::Vector4d g, best_dx = Eigen::Vector4d::Zero();
    double best = cur.loss;
    const auto try_point = [&](const Eigen::Vector4d& dx) {
      const double l = loss(at(dx));
      if (l < best) {
        best = l;
        best_dx = dx;
      }
      return l;
    };
    for (int k = 0; k < 4; ++k) {
      const double plus = try_point(h * Eigen::Vector4d::Unit(k));
      const double minus = try_point(-h * Eigen::Vector4d::Unit(k));
      g[k] = (plus - minus) / (2 * h);
    }
    if (g.norm() > 0 && std::isfinite(g.norm())) {
      const Eigen::Vector4d u = -g.normalized();
      double length = h;
      for (int i = 0; i < kCoarseDescentLineSteps; ++i, length *= 2) {
        const double lowest = best;
        if (!(try_point(length * u) < lowest) && i > 0) break;
      }
    }
    if (best < cur.loss) {
      cur.T_cam_obj = at(best_dx);
      cur.loss = best;
      ++cur.iterations;
    } else if (halvings++ < kCoarseDescentHalvings) {
      h *= 0.5;
    } else {
      break;
    }
  }
  return cur;
}

}  // namespace dinemo
