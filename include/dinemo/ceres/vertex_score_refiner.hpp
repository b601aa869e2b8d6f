#pragma once
/// \file
/// Vertex-score refinement (likelihood/vertex_score.hpp) coarse to fine, and its covariance: the
/// estimator's default refinement.
///
/// On each pyramid level, coarsest first, the per-vertex weights are fixed at the current pose
/// and ½Σ r² is minimised there: BFGS on a reused ceres::GradientProblem, or Levenberg–Marquardt
/// on a reused ceres::Problem. Both are built once per mesh size and per parameterisation over
/// the refiner's own parameter array.

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <Eigen/Core>
#include <array>
#include <memory>

#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/covariance.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/likelihood/vertex_score.hpp"

namespace dinemo {

class VertexScoreRefiner {
 public:
  /// The mesh and image to refine on: its geometry, its N×D row-major vertex features (both
  /// referenced) and the image's gain pyramid. A different vertex count rebuilds the problems.
  void Bind(const VertexGeometry& geometry, const float* features, const VertexGainPyramid& pyramid) {
    if (bound_size_ != geometry.size()) {
      ws_ = std::make_unique<Workspace>();
      bound_size_ = geometry.size();
    }
    ws_->state.geometry = &geometry;
    ws_->state.features = features;
    pyramid_ = &pyramid;
  }

  /// Refines from T0 with `level_iterations` per level; the result's loss is not set (the
  /// caller scores it), its iterations are summed over the levels.
  PoseEstimate Refine(const ceres_pose::PoseChart& chart, const Rigid3d& T0, int level_iterations,
                      VertexScoreMinimizer minimizer) {
    const bool bfgs = minimizer == VertexScoreMinimizer::kBfgs;
    const auto blocks = ws_->Blocks();
    ceres::GradientProblemSolver::Options bo;
    bo.line_search_direction_type = ceres::BFGS;
    bo.max_num_iterations = level_iterations;
    bo.logging_type = ceres::SILENT;
    bo.minimizer_progress_to_stdout = false;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.max_num_iterations = level_iterations;
    // Built (once) before the weights are set: building resets the state.
    ceres::Problem* lm = bfgs ? nullptr : &Problem(chart);
    ceres::GradientProblem* gp = bfgs ? &GradientProblem(chart) : nullptr;
    chart.FromPose(T0, blocks[0], blocks[1]);
    int iterations = 0;
    for (int l = pyramid_->NumLevels() - 1; l >= 0; --l) {
      ws_->state.level = &pyramid_->level(l);
      if (ws_->state.UpdateWeights(chart.ToPose(blocks.data())) == 0) break;
      if (bfgs) {
        ceres::GradientProblemSolver::Summary summary;
        ceres::Solve(bo, *gp, ws_->x.data(), &summary);
        iterations += static_cast<int>(summary.iterations.size());
      } else {
        ceres::Solver::Summary summary;
        ceres::Solve(so, lm, &summary);
        iterations += static_cast<int>(summary.iterations.size());
      }
    }
    PoseEstimate e;
    e.T_cam_obj = chart.ToPose(blocks.data());
    e.iterations = iterations;
    return e;
  }

  /// Std of (a, e, θ) in degrees from the level-0 problem at T (ViewpointStdDegrees).
  Eigen::Vector3d Covariance(const Rigid3d& T) {
    const ceres_pose::PoseChart chart(PoseParameterization::kPascal3D);
    ceres::Problem& problem = Problem(chart);
    chart.FromPose(T, ws_->x.data(), nullptr);
    ws_->state.level = &pyramid_->level(0);
    const int m = ws_->state.UpdateWeights(T);
    double cost = 0.0;
    problem.Evaluate(ceres::Problem::EvaluateOptions{}, &cost, nullptr, nullptr, nullptr);
    return ViewpointStdDegrees(problem, ws_->x.data(), cost, m);
  }

 private:
  // The problems point at the state and the parameters, so these live on the heap.
  struct Workspace {
    ceres_pose::VertexScoreState state;
    /// The parameters, one block after the other: block 0 (4 values in both parameterisations)
    /// then the SE(3) translation; what the GradientProblem sees as one x.
    std::array<double, 7> x{};
    static_assert(ceres_pose::Pascal3DParameterization::kBlockSizes[0] == 4 &&
                  ceres_pose::Se3Parameterization::kBlockSizes[0] == 4);
    [[nodiscard]] std::array<double*, 2> Blocks() { return {x.data(), x.data() + 4}; }
    std::array<std::unique_ptr<ceres::Problem>, 2> lm;            // by chart (Pascal, SE(3)): LM, covariance
    std::array<std::unique_ptr<ceres::GradientProblem>, 2> bfgs;  // by chart: BFGS
  };

  /// The reused Problem (one block of N residuals; a robust loss would act on its whole norm, so
  /// none).
  ceres::Problem& Problem(const ceres_pose::PoseChart& chart) {
    auto& problem = ws_->lm[chart.IsSe3() ? 1 : 0];
    if (!problem) {
      ws_->state.level = &pyramid_->level(0);
      ws_->state.sqrt_weight.assign(static_cast<std::size_t>(bound_size_), 0.0);
      problem = std::make_unique<ceres::Problem>();
      const auto blocks = ws_->Blocks();
      std::vector<double*> pb(blocks.begin(), blocks.begin() + chart.NumBlocks());
      problem->AddResidualBlock(new ceres_pose::VertexScoreCost(chart, &ws_->state), nullptr, pb);
      for (int b = 0; b < chart.NumBlocks(); ++b)
        if (ceres::Manifold* m = chart.NewManifold(b)) problem->SetManifold(blocks[static_cast<std::size_t>(b)], m);
    }
    return *problem;
  }

  /// The reused GradientProblem: VertexScoreFunction on the shared state.
  ceres::GradientProblem& GradientProblem(const ceres_pose::PoseChart& chart) {
    auto& problem = ws_->bfgs[chart.IsSe3() ? 1 : 0];
    if (!problem) problem = chart.NewGradientProblem(new ceres_pose::VertexScoreFunction(chart, &ws_->state));
    return *problem;
  }

  std::unique_ptr<Workspace> ws_;
  Eigen::Index bound_size_ = -1;
  const VertexGainPyramid* pyramid_ = nullptr;
};

}  // namespace dinemo
