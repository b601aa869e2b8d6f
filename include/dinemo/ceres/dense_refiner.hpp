#pragma once
/// \file
/// Ceres refinement on the per-pixel render-and-compare residuals (RefinementCost::kDense) or the
/// featuremetric vertex residuals F(π(X)) − C (kVertexFeature), and their covariance. Faces and
/// visibility are re-rasterised at the current pose after every iteration; they are never
/// differentiated.

#include <ceres/evaluation_callback.h>
#include <ceres/iteration_callback.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/covariance.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/likelihood/pose_loss.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

template <int Dim = Eigen::Dynamic>
class DenseRefiner {
 public:
  /// Refines from T0 on `cost` (kDense or kVertexFeature) with the options' parameterisation,
  /// robust loss and iteration cap; the result carries L (`loss`) at the end.
  PoseEstimate Refine(PoseLoss<Dim>& loss, const Rigid3d& T0, RefinementCost cost, const PoseEstimatorOptions& o) {
    const ceres_pose::PoseChart chart(o.parameterization);
    std::array<double, 4> b0{};
    std::array<double, 3> b1{};
    chart.FromPose(T0, b0.data(), b1.data());
    double* blocks[2] = {b0.data(), b1.data()};
    sampler_.emplace(loss.image().features);
    UpdateAssignment(loss, T0, cost, o);
    ceres_pose::PoseLinearization lin;
    LinearizationCallback eval_cb;
    eval_cb.chart = &chart;
    eval_cb.lin = &lin;
    eval_cb.blocks = blocks;
    ceres::Problem::Options popts;
    popts.evaluation_callback = &eval_cb;
    ceres::Problem problem(popts);
    AddResiduals(problem, chart, loss, blocks, cost, o, &lin);
    if (problem.NumResidualBlocks() == 0) {  // nothing to fit: the hypothesis stands
      PoseEstimate e;
      e.T_cam_obj = T0;
      e.loss = loss.Loss(T0);
      return e;
    }
    RefinementCallback iter_cb;
    iter_cb.self = this;
    iter_cb.chart = &chart;
    iter_cb.loss = &loss;
    iter_cb.options = &o;
    iter_cb.blocks = blocks;
    iter_cb.cost = cost;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = o.max_iterations;
    so.num_threads = 1;
    so.update_state_every_iteration = true;
    so.callbacks.push_back(&iter_cb);
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    PoseEstimate e;
    e.T_cam_obj = chart.ToPose(blocks);
    e.loss = loss.Loss(e.T_cam_obj);
    e.iterations = static_cast<int>(summary.iterations.size());
    return e;
  }

  /// Std of (a, e, θ) in degrees (ViewpointStdDegrees) of `cost` at T, PASCAL3D+ parameters.
  Eigen::Vector3d Covariance(PoseLoss<Dim>& loss, const Rigid3d& T, RefinementCost cost, const PoseEstimatorOptions& o) {
    const ceres_pose::PoseChart chart(PoseParameterization::kPascal3D);
    std::array<double, 4> b0{};
    chart.FromPose(T, b0.data(), nullptr);
    double* blocks[2] = {b0.data(), nullptr};
    sampler_.emplace(loss.image().features);
    UpdateAssignment(loss, T, cost, o);
    ceres::Problem problem;
    AddResiduals(problem, chart, loss, blocks, cost, o, nullptr);
    double value = 0.0;
    problem.Evaluate(ceres::Problem::EvaluateOptions{}, &value, nullptr, nullptr, nullptr);
    return ViewpointStdDegrees(problem, b0.data(), value, problem.NumResiduals());
  }

 private:
  // Re-rasterises at the current parameters after every iteration (faces, visibility).
  struct RefinementCallback final : ceres::IterationCallback {
    DenseRefiner* self;
    const ceres_pose::PoseChart* chart;
    PoseLoss<Dim>* loss;
    const PoseEstimatorOptions* options;
    double* const* blocks;
    RefinementCost cost;
    ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
      self->UpdateAssignment(*loss, chart->ToPose(blocks), cost, *options);
      return ceres::SOLVER_CONTINUE;
    }
  };
  // Computes the shared pose linearisation once per evaluation point.
  struct LinearizationCallback final : ceres::EvaluationCallback {
    const ceres_pose::PoseChart* chart;
    ceres_pose::PoseLinearization* lin;
    double* const* blocks;
    void PrepareForEvaluation(bool, bool new_point) override {
      if (new_point || !lin->valid) lin->Compute(*chart, blocks);
    }
  };

  void UpdateAssignment(const PoseLoss<Dim>& loss, const Rigid3d& T, RefinementCost cost,
                        const PoseEstimatorOptions& o) {
    loss.RasterizeInto(T, raster_);
    if (cost == RefinementCost::kVertexFeature)
      VisibleVerticesByDepth<float>(raster_, loss.neural_mesh().mesh, T.Cast<float>(), loss.camera().template Cast<float>(),
                                    o.visibility_rel_tol, visible_);
  }

  static ceres::LossFunction* NewLoss(const PoseEstimatorOptions& o) {
    switch (o.robust_loss) {
      case RobustLoss::kHuber: return new ceres::HuberLoss(o.robust_scale);
      case RobustLoss::kCauchy: return new ceres::CauchyLoss(o.robust_scale);
      default: return nullptr;
    }
  }

  /// Adds the residual blocks of `cost_kind` (kDense or kVertexFeature) on `blocks`.
  void AddResiduals(ceres::Problem& problem, const ceres_pose::PoseChart& chart, const PoseLoss<Dim>& loss,
                    double* const* blocks, RefinementCost cost_kind, const PoseEstimatorOptions& o,
                    const ceres_pose::PoseLinearization* lin) {
    const auto& nmesh = loss.neural_mesh();
    const auto& image = loss.image();
    std::vector<double*> pb(blocks, blocks + chart.NumBlocks());
    if (cost_kind == RefinementCost::kDense) {
      dense_state_ = {&image, &raster_};
      const int n = static_cast<int>(image.features.NumPixels());
      const bool mask_only = image.HasMask();
      for (int p = 0; p < n; ++p) {
        if (mask_only && !image.fg[static_cast<std::size_t>(p)]) continue;  // constant residual
        problem.AddResidualBlock(
            new ceres_pose::DenseCost<Dim>(chart, &dense_state_, &nmesh, loss.camera(), p, 1.0, lin), NewLoss(o), pb);
      }
    } else {
      for (Eigen::Index i = 0; i < nmesh.NumVertices(); ++i) {
        const Eigen::Vector3d X = nmesh.mesh.vertices.row(i).transpose().template cast<double>();
        const float* f = nmesh.vertex_features.row(i).data();
        const std::uint8_t* vis = &visible_[static_cast<std::size_t>(i)];
        auto* c = new ceres_pose::VertexFeatureCost(chart, &*sampler_, loss.camera(), X, f, vis, 1.0, lin);
        problem.AddResidualBlock(c, NewLoss(o), pb);
      }
    }
    // No residual (nothing of the object in the map, e.g. an empty mask): the blocks are not in
    // the problem, and Ceres refuses a manifold on an unknown block.
    for (int b = 0; b < chart.NumBlocks(); ++b)
      if (problem.HasParameterBlock(blocks[b]))
        if (ceres::Manifold* m = chart.NewManifold(b)) problem.SetManifold(blocks[b], m);
  }

  RasterBuffers raster_;
  std::vector<std::uint8_t> visible_;
  std::optional<BilinearSampler<float>> sampler_;
  ceres_pose::DenseState dense_state_;
};

}  // namespace dinemo
