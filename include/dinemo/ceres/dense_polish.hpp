#pragma once
/// \file
/// Dense polish: BFGS (ceres::GradientProblemSolver) on the exact likelihood loss L from a pose,
/// in a pose parameterisation; and the viewpoint probes around a polished pose.

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>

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
  DenseLossFunction(PoseLoss<Dim>* loss, const ceres_pose::PoseChart& chart) : loss_(loss), chart_(chart) {}
  [[nodiscard]] int NumParameters() const override { return chart_.NumParams(); }
  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    *cost = LossAndGradientIn(*loss_, chart_, x, gradient);
    return std::isfinite(*cost);
  }

 private:
  PoseLoss<Dim>* loss_;
  ceres_pose::PoseChart chart_;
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

/// `iterations` of BFGS on L from T0; the result carries L at the end point. L is only piecewise
/// smooth (faces change between evaluations), so the Wolfe search seldom meets its curvature
/// condition: the line search is capped at kPolishLineSearchEvaluations per step, which keeps the
/// accuracy of Ceres' default of 20 at a fraction of the evaluations (docs/benchmarks.md). With
/// `stall_limit` > 0 the polish also ends after that many line searches that used the cap.
template <int Dim>
PoseEstimate PolishDense(PoseLoss<Dim>& loss, const ceres_pose::PoseChart& chart, const Rigid3d& T0, int iterations,
                         int stall_limit = 0) {
  std::array<double, 7> x{};
  chart.FromPose(T0, x.data(), x.data() + chart.BlockSize(0));
  const auto problem = chart.NewGradientProblem(new DenseLossFunction<Dim>(&loss, chart));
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

}  // namespace dinemo
