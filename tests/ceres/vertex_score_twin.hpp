#pragma once
/// \file
/// The naive twin of ceres_pose::VertexScoreFunction::Evaluate (tests and bench_pose).

#include <Eigen/Core>

#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/parameterization.hpp"

namespace dinemo::test {

/// One pass over the vertices, each through VertexScoreResidual, f and ∂f/∂(vec R, t) summed in
/// vertex order, ∂f/∂x into `gradient` (chart.NumParams()); returns f.
inline double VertexScoreFunctionTwin(const ceres_pose::PoseChart& chart, const ceres_pose::VertexScoreState& s,
                                      const double* x, double* gradient) {
  const double* blocks[2] = {x, x + chart.BlockSize(0)};
  ceres_pose::PoseLinearization lin;
  lin.Compute(chart, blocks);
  s.BeginEvaluation();
  double f = 0.0;
  Eigen::Matrix<double, 12, 1> g = Eigen::Matrix<double, 12, 1>::Zero();
  for (Eigen::Index i = 0; i < s.geometry->size(); ++i) {
    double r = 0.0;
    Eigen::RowVector3d dr_dP;
    if (!ceres_pose::VertexScoreResidual(s, i, lin.R, lin.t, r, &dr_dP)) continue;
    f += r * r;
    const Eigen::Vector3d rd = r * dr_dP.transpose();
    for (int c = 0; c < 3; ++c) g.segment<3>(3 * c) += s.geometry->X(i, c) * rd;
    g.tail<3>() += rd;
  }
  lin.Pullback(g, gradient);
  return 0.5 * f;
}

}  // namespace dinemo::test
