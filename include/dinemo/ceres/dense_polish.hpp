#pragma once
/// \file
/// Dense polish: BFGS (ceres::GradientProblemSolver) on the exact likelihood loss L from a pose,
/// in a pose parameterisation.

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>

#include <array>
#include <cmath>
#include <memory>

#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/ceres/pose_loss_gradient.hpp"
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

/// `iterations` of BFGS on L from T0; the result carries L at the end point. L is only piecewise
/// smooth (faces change between evaluations), so the Wolfe search seldom meets its curvature
/// condition: the line search is capped at 4 evaluations per step, which keeps the accuracy of
/// Ceres' default of 20 at a fraction of the evaluations (docs/benchmarks.md).
template <int Dim>
PoseEstimate PolishDense(PoseLoss<Dim>& loss, const ceres_pose::PoseChart& chart, const Rigid3d& T0, int iterations) {
  std::array<double, 7> x{};
  chart.FromPose(T0, x.data(), x.data() + chart.BlockSize(0));
  ceres::Manifold* manifold = chart.NewJointManifold();
  auto* f = new DenseLossFunction<Dim>(&loss, chart);
  auto problem = manifold ? std::make_unique<ceres::GradientProblem>(f, manifold)
                          : std::make_unique<ceres::GradientProblem>(f);
  ceres::GradientProblemSolver::Options so;
  so.line_search_direction_type = ceres::BFGS;
  so.max_num_iterations = iterations;
  so.max_num_line_search_step_size_iterations = 4;
  so.logging_type = ceres::SILENT;
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(so, *problem, x.data(), &summary);
  const double* blocks[2] = {x.data(), x.data() + chart.BlockSize(0)};
  PoseEstimate e;
  e.T_cam_obj = chart.ToPose(blocks);
  e.loss = loss.Loss(e.T_cam_obj);
  e.iterations = static_cast<int>(summary.iterations.size());
  return e;
}

}  // namespace dinemo
