#pragma once
/// \file
/// Ceres cost functions for pose refinement.
///
/// (i)  VertexFeatureCost: per mesh vertex i, the D residuals w·(F(π(T X_i)) − C_i), with F the
///      bilinearly sampled feature map (pixel-perfect-sfm's featuremetric residual). Invisible
///      vertices (flag 0 in a shared visibility vector) give 0 residuals and 0 Jacobians.
///      VertexFeatureCost is analytic (its autodiff twin is in the tests).
/// (ii) DenseCost: per pixel p, the residual 1 − s_p(m) of the render-and-compare
///      likelihood (vmf.hpp) with the face covering p fixed (from a shared RasterBuffers):
///        kNemo:   s_p = max(o_p, c_p)                  (per-pixel Z);
///        kDinemo: s_p = o_p inside the mask / silhouette (0 where uncovered), c_p outside.
///      ½Σ(1 − s_p)² is a least-squares surrogate of the loss L: both decrease as every s_p rises,
///      and it lets Ceres use Gauss–Newton, robust losses and covariances.
///
/// (iii) VertexScoreCost: one block of N residuals √w_i (K − g(π(T X_i); C_i)), the vertex-projection
///      score of likelihood/vertex_score.hpp on one pyramid level, with the projected-area weights
///      w_i fixed per solve (like visibility; differentiating them would let the object shrink away).
///      ½Σ w_i (K − g_i)² = const − K·S + ½Σ w_i g_i²: for K = 2 (above every gain of a unit feature)
///      each residual falls as its gain rises, and Gauss–Newton gets the curvature Σ w ∇g ∇gᵀ. With
///      the weights and the scored vertices fixed, its minimum is not the maximum of S at the new
///      pose; the estimator keeps the hypothesis wherever level-0 S falls (docs/conventions.md).
///      Each vertex remembers the pixel gains it sampled last (VertexScoreState::corners, 16 pixels):
///      most evaluations of a solve find a vertex in or next to a cell it has seen, and skip the
///      corners' D-dot products. VertexScoreFunction is the same ½Σ r_i² with its gradient, for
///      BFGS without a Problem: its projections, gains and sums run as separate passes.
///
/// Visibility and faces are never differentiated: the shared buffers are re-computed between
/// iterations (RefinementCallback in pose_estimator.hpp), so within one evaluation they are fixed.
/// Analytic costs read the pose and ∂(R, t)/∂x from a PoseLinearization shared through an
/// EvaluationCallback when its parameters match, and compute their own otherwise (so
/// ceres::GradientChecker, which bypasses callbacks, still checks them).

#include <ceres/cost_function.h>
#include <ceres/first_order_function.h>
#include <ceres/jet.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/core/camera.hpp"
#include "dinemo/core/dot.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/likelihood/vertex_score.hpp"
#include "dinemo/likelihood/vmf.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo::ceres_pose {

/// Points this close to the camera plane (or behind it) are treated as invisible.
inline constexpr double kMinDepth = 1e-3;

class VertexFeatureCost final : public ceres::CostFunction {
 public:
  /// `feature` (D floats) and everything pointed to must outlive the cost.
  VertexFeatureCost(const PoseChart& chart, const BilinearSampler<float>* sampler, const PinholeCamera<double>& camera,
                    const Eigen::Vector3d& X_obj, const float* feature, const std::uint8_t* visible,
                    double weight, const PoseLinearization* shared = nullptr)
      : chart_(chart), sampler_(sampler), camera_(camera), X_(X_obj), feature_(feature), visible_(visible),
        weight_(weight), shared_(shared), df_(static_cast<std::size_t>(3 * sampler->dim())) {
    set_num_residuals(sampler->dim());
    for (int b = 0; b < chart.NumBlocks(); ++b) mutable_parameter_block_sizes()->push_back(chart.BlockSize(b));
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const int D = sampler_->dim();
    PoseLinearization local;
    const PoseLinearization* lin = shared_;
    if (!lin || !lin->Matches(chart_, x)) {
      local.Compute(chart_, x);
      lin = &local;
    }
    const Eigen::Vector3d P = lin->R * X_ + lin->t;
    if (!*visible_ || !(P.z() > kMinDepth)) {
      std::fill(residuals, residuals + D, 0.0);
      if (jacobians) ZeroJacobians(chart_, D, jacobians);
      return true;
    }
    const double iz = 1.0 / P.z();
    const double u = camera_.fx * P.x() * iz + camera_.cx, v = camera_.fy * P.y() * iz + camera_.cy;
    double* f = df_.data();
    double* du = f + D;
    double* dv = f + 2 * D;
    sampler_->Evaluate(u, v, f, jacobians ? du : nullptr, jacobians ? dv : nullptr);
    for (int k = 0; k < D; ++k) residuals[k] = weight_ * (f[k] - feature_[k]);
    if (!jacobians) return true;
    // ∂(u, v)/∂x = ∂π/∂P ∂P/∂x (2 × N).
    Eigen::Matrix<double, 2, 3> dpi;
    dpi << camera_.fx * iz, 0, -camera_.fx * P.x() * iz * iz, 0, camera_.fy * iz,
        -camera_.fy * P.y() * iz * iz;
    const Eigen::Matrix<double, 2, Eigen::Dynamic, 0, 2, 7> duv = dpi * lin->PointJacobian(X_);
    int col0 = 0;
    for (int b = 0; b < chart_.NumBlocks(); ++b) {
      const int nb = chart_.BlockSize(b);
      if (jacobians[b])
        for (int k = 0; k < D; ++k)
          for (int i = 0; i < nb; ++i)
            jacobians[b][k * nb + i] = weight_ * (du[k] * duv(0, col0 + i) + dv[k] * duv(1, col0 + i));
      col0 += nb;
    }
    return true;
  }

 private:
  PoseChart chart_;
  const BilinearSampler<float>* sampler_;
  PinholeCamera<double> camera_;
  Eigen::Vector3d X_;
  const float* feature_;
  const std::uint8_t* visible_;
  double weight_;
  const PoseLinearization* shared_;
  mutable std::vector<double> df_;  // f, ∂f/∂u, ∂f/∂v (one residual block is never evaluated concurrently)
};

/// The shared, per-iteration state of DenseCost: which face covers each pixel.
struct DenseState {
  const LikelihoodImage* image = nullptr;
  const RasterBuffers* raster = nullptr;
};

template <int Dim = Eigen::Dynamic>
class DenseCost final : public ceres::CostFunction {
 public:
  DenseCost(const PoseChart& chart, const DenseState* state, const NeuralMesh<float, Dim>* nmesh,
            const PinholeCamera<double>& camera, int pixel, double weight, const PoseLinearization* shared = nullptr)
      : chart_(chart), state_(state), nmesh_(nmesh), camera_(camera), pixel_(pixel), weight_(weight), shared_(shared) {
    set_num_residuals(1);
    for (int b = 0; b < chart.NumBlocks(); ++b) mutable_parameter_block_sizes()->push_back(chart.BlockSize(b));
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const LikelihoodImage& img = *state_->image;
    const auto p = static_cast<std::size_t>(pixel_);
    const std::int32_t f = state_->raster->face_id[p];
    if (f < 0) {
      residuals[0] = weight_ * (1.0 - Score(img, p, false, 0.0, nullptr));
      if (jacobians) ZeroJacobians(chart_, 1, jacobians);
      return true;
    }
    PoseLinearization local;
    const PoseLinearization* lin = shared_;
    if (!lin || !lin->Matches(chart_, x)) {
      local.Compute(chart_, x);
      lin = &local;
    }
    const auto& F = img.features;
    const float* fv = F.data + p * F.dim;
    Eigen::Vector3d X[3], P[3];
    double g[3];
    for (int j = 0; j < 3; ++j) {
      const std::int32_t vi = nmesh_->mesh.faces(f, j);
      X[j] = nmesh_->mesh.vertices.row(vi).transpose().template cast<double>();
      P[j] = lin->R * X[j] + lin->t;
      g[j] = Dot(fv, nmesh_->vertex_features.row(vi).data(), static_cast<std::ptrdiff_t>(F.dim));
    }
    const int r = pixel_ / F.width, c = pixel_ % F.width;
    double b[3];
    Eigen::Matrix<double, 3, 9> db_dP;
    RayBarycentricsJacobian(PixelRay<double>(camera_, c + 0.5, r + 0.5), P, b, db_dP);
    const double o = b[0] * g[0] + b[1] * g[1] + b[2] * g[2];
    double ds_do = 0.0;
    residuals[0] = weight_ * (1.0 - Score(img, p, true, o, &ds_do));
    if (!jacobians) return true;
    if (ds_do == 0.0) {
      ZeroJacobians(chart_, 1, jacobians);
      return true;
    }
    const Eigen::Matrix<double, 1, 9> do_dP = g[0] * db_dP.row(0) + g[1] * db_dP.row(1) + g[2] * db_dP.row(2);
    Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, 7> dr =
        Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, 7>::Zero(lin->n);
    for (int j = 0; j < 3; ++j) dr += do_dP.segment<3>(3 * j) * lin->PointJacobian(X[j]);
    dr *= -weight_ * ds_do;
    ScatterJacobianRow(chart_, dr.data(), 0, jacobians);
    return true;
  }

  /// s_p and ∂s/∂o (see the file comment).
  static double Score(const LikelihoodImage& img, std::size_t p, bool covered, double o, double* ds_do) {
    const double c = img.clutter[p];
    if (ds_do) *ds_do = 0.0;
    if (img.options.variant == LikelihoodVariant::kNemo) {
      const double oo = covered ? o : 0.0;
      if (oo > c) {
        if (ds_do && covered) *ds_do = 1.0;
        return oo;
      }
      return c;
    }
    const bool in_z = img.HasMask() ? img.fg[p] != 0 : covered;
    if (!in_z) return c;
    if (!covered) return 0.0;
    if (ds_do) *ds_do = 1.0;
    return o;
  }

 private:
  PoseChart chart_;
  const DenseState* state_;
  const NeuralMesh<float, Dim>* nmesh_;
  PinholeCamera<double> camera_;
  int pixel_;
  double weight_;
  const PoseLinearization* shared_;
};

/// Shared state of VertexScoreCost: the level sampled, the geometry and features of the mesh, and
/// the per-vertex √w (0 = not scored). Changed between solves, never during one.
struct VertexScoreState {
  const GainLevel* level = nullptr;
  const VertexGeometry* geometry = nullptr;
  const float* features = nullptr;  ///< N×D row-major vertex features C
  std::vector<double> sqrt_weight;  ///< N
  double offset = 2.0;              ///< K
  /// N: each vertex's memo of pixel gains (GainCorners), written during evaluations; so one state
  /// serves one Problem evaluated on one thread. UpdateWeights clears it, and so does an
  /// evaluation on another `level`; after changing a level's contents in place (the next
  /// image's pyramid), call UpdateWeights before evaluating.
  mutable std::vector<GainCorners> corners;
  mutable const GainLevel* corners_level = nullptr;

  /// √w_i at T_cam_obj on the current level; returns the number of vertices scored.
  int UpdateWeights(const Rigid3d& T_cam_obj) {
    const Eigen::Matrix3d R = T_cam_obj.RotationMatrix();
    const Eigen::Vector3d t = T_cam_obj.translation();
    const auto N = static_cast<std::size_t>(geometry->size());
    sqrt_weight.resize(N);
    ClearCorners();
    int count = 0;
    for (std::size_t i = 0; i < N; ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      const Eigen::Vector3d P = R * geometry->X.row(ii).transpose() + t;
      const double w = VertexWeight(geometry->area(ii), P, R * geometry->n.row(ii).transpose(), level->camera);
      sqrt_weight[i] = std::sqrt(w);
      count += w > 0;
    }
    return count;
  }
  void ClearCorners() const {
    corners.assign(static_cast<std::size_t>(geometry->size()), GainCorners{});
    corners_level = level;
  }
  /// Before the vertices of one evaluation: forgets the memo if the level was swapped.
  void BeginEvaluation() const {
    if (corners_level != level || corners.size() != static_cast<std::size_t>(geometry->size())) ClearCorners();
  }

  /// A scored vertex projected at the pose of one evaluation (VertexScoreFunction's first pass).
  struct Projected {
    Eigen::Index i;
    double x, y, iz, u, v;  ///< camera-frame P.x, P.y; 1/P.z; pixel (u, v) on the level
    double g, du, dv;       ///< the gain there and its derivatives (SampleProjectedVertex)
  };
  mutable std::vector<Projected> projected;  ///< workspace of VertexScoreFunction::Evaluate
};

/// Projects vertex i of the state at the pose (R, t) onto its level. False where the vertex does
/// not score (weight 0, or too near the camera plane).
inline bool ProjectScoredVertex(const VertexScoreState& s, Eigen::Index i, const Eigen::Matrix3d& R,
                                const Eigen::Vector3d& t, VertexScoreState::Projected& p) {
  if (s.sqrt_weight[static_cast<std::size_t>(i)] == 0.0) return false;  // most back-facing vertices
  const Eigen::Vector3d P = R * s.geometry->X.row(i).transpose() + t;
  if (!(P.z() > kVertexScoreMinDepth)) return false;
  const auto& cam = s.level->camera;
  p.i = i;
  p.x = P.x();
  p.y = P.y();
  p.iz = 1.0 / P.z();
  p.u = cam.fx * P.x() * p.iz + cam.cx;
  p.v = cam.fy * P.y() * p.iz + cam.cy;
  return true;
}

/// The gain g of a projected vertex on its level and, with `derivatives`, dg/du and dg/dv
/// (0 otherwise), through the vertex's memo of pixel gains.
inline void SampleProjectedVertex(const VertexScoreState& s, VertexScoreState::Projected& p, bool derivatives) {
  const auto ii = static_cast<std::size_t>(p.i);
  const float* C = s.features + ii * static_cast<std::size_t>(s.level->M.dim());
  p.du = p.dv = 0.0;
  p.g = SampleGain(*s.level, C, p.u, p.v, derivatives ? &p.du : nullptr, derivatives ? &p.dv : nullptr, &s.corners[ii]);
}

/// ∂r/∂P of r = √w (K − g) at the vertex's camera-frame point P, from its sampled dg/du, dg/dv:
/// −√w (du, dv) ∂π/∂P, ∂π/∂P = [fx/z, 0, −fx x/z²; 0, fy/z, −fy y/z²].
inline void ResidualPointJacobian(const PinholeCamera<double>& cam, const VertexScoreState::Projected& p, double sw,
                                  Eigen::RowVector3d& dr_dP) {
  const double a = -sw * cam.fx * p.du * p.iz, b = -sw * cam.fy * p.dv * p.iz;
  dr_dP << a, b, -(a * p.x + b * p.y) * p.iz;
}

/// Vertex i of the state at the pose (R, t): r_i = √w_i (K − g_i) into `r` and, where `dr_dP` is
/// not null, ∂r_i/∂P at its camera-frame point P = R X_i + t. False (r = 0) where the vertex does
/// not score. Call state.BeginEvaluation() once before the vertices of an evaluation.
inline bool VertexScoreResidual(const VertexScoreState& s, Eigen::Index i, const Eigen::Matrix3d& R,
                                const Eigen::Vector3d& t, double& r, Eigen::RowVector3d* dr_dP) {
  r = 0.0;
  VertexScoreState::Projected p;
  if (!ProjectScoredVertex(s, i, R, t, p)) return false;
  SampleProjectedVertex(s, p, dr_dP != nullptr);
  const double sw = s.sqrt_weight[static_cast<std::size_t>(i)];
  r = sw * (s.offset - p.g);
  if (dr_dP) ResidualPointJacobian(s.level->camera, p, sw, *dr_dP);
  return true;
}

class VertexScoreCost final : public ceres::CostFunction {
 public:
  VertexScoreCost(const PoseChart& chart, const VertexScoreState* state) : chart_(chart), state_(state) {
    set_num_residuals(static_cast<int>(state->geometry->size()));
    for (int b = 0; b < chart.NumBlocks(); ++b) mutable_parameter_block_sizes()->push_back(chart.BlockSize(b));
  }

  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const VertexScoreState& s = *state_;
    PoseLinearization lin;
    lin.Compute(chart_, x);
    s.BeginEvaluation();
    Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, 7> dr(lin.n);
    for (Eigen::Index i = 0; i < s.geometry->size(); ++i) {
      Eigen::RowVector3d dr_dP = Eigen::RowVector3d::Zero();
      const bool scored = VertexScoreResidual(s, i, lin.R, lin.t, residuals[i], jacobians ? &dr_dP : nullptr);
      if (!jacobians) continue;
      if (scored)
        dr = dr_dP * lin.PointJacobian(s.geometry->X.row(i).transpose());
      else
        dr.setZero();
      ScatterJacobianRow(chart_, dr.data(), static_cast<int>(i), jacobians);
    }
    return true;
  }

 private:
  PoseChart chart_;
  const VertexScoreState* state_;
};

/// f = ½Σ r_i² of VertexScoreCost and ∂f/∂x as one ceres::FirstOrderFunction, x the blocks of
/// the chart one after the other: what BFGS (ceres::GradientProblemSolver) needs. Through a Problem,
/// Ceres would have the N × n Jacobian written, check every entry and form Jᵀr; here the gradient
/// is summed in (vec R, t), 12 numbers, and mapped through ∂(R, t)/∂x once per evaluation.
class VertexScoreFunction final : public ceres::FirstOrderFunction {
 public:
  VertexScoreFunction(const PoseChart& chart, const VertexScoreState* state) : chart_(chart), state_(state) {}
  [[nodiscard]] int NumParameters() const override { return chart_.NumParams(); }

  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    const VertexScoreState& s = *state_;
    const double* blocks[2] = {x, x + chart_.BlockSize(0)};
    PoseLinearization lin;
    lin.Compute(chart_, blocks);
    s.BeginEvaluation();
    // Three passes with the values of VertexScoreResidual: the projections, whose iterations are
    // independent (so their divisions overlap); the gains, one SampleGain call each; the sums, in
    // vertex order, with no call in the loop to spill the accumulators.
    auto& projected = s.projected;
    projected.resize(static_cast<std::size_t>(s.geometry->size()));
    std::size_t m = 0;
    for (Eigen::Index i = 0; i < s.geometry->size(); ++i) m += ProjectScoredVertex(s, i, lin.R, lin.t, projected[m]);
    for (std::size_t k = 0; k < m; ++k) SampleProjectedVertex(s, projected[k], gradient != nullptr);
    const auto& cam = s.level->camera;
    double f = 0.0;
    // ∂f/∂(vec R, t): rows 3c + r for R(r, c), then t (PoseLinearization's order).
    Eigen::Matrix<double, 12, 1> g = Eigen::Matrix<double, 12, 1>::Zero();
    for (std::size_t k = 0; k < m; ++k) {
      const VertexScoreState::Projected& p = projected[k];
      const double sw = s.sqrt_weight[static_cast<std::size_t>(p.i)];
      const double r = sw * (s.offset - p.g);
      f += r * r;
      if (!gradient) continue;
      Eigen::RowVector3d dr_dP;
      ResidualPointJacobian(cam, p, sw, dr_dP);
      const Eigen::Vector3d rd = r * dr_dP.transpose();  // ∂(½r²)/∂P
      for (int c = 0; c < 3; ++c) g.segment<3>(3 * c) += s.geometry->X(p.i, c) * rd;
      g.tail<3>() += rd;
    }
    *cost = 0.5 * f;
    if (!gradient) return std::isfinite(*cost);
    lin.Pullback(g, gradient);
    return std::isfinite(*cost) && std::all_of(gradient, gradient + lin.n, [](double v) { return std::isfinite(v); });
  }

 private:
  PoseChart chart_;
  const VertexScoreState* state_;
};

}  // namespace dinemo::ceres_pose
