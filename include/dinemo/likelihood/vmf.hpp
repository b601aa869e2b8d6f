#pragma once
/// \file
/// von-Mises–Fisher foreground/background likelihood of a feature map given a rendered pose
/// (docs/method.md §1, §5), with values and analytic pose gradients at a fixed face assignment.
///
/// Notation (all features unit vectors, F: H×W×D, C: N×D vertex features, B: K×D background):
///  - object score    o_p(m) = ⟨F_p, F̄_p(m)⟩, F̄_p = Σ_j b_j C_{v_j} the barycentric interpolation
///                     of the features of the face covering pixel p (not re-normalised), 0 off the object;
///  - clutter score   c_p: kNemo ⟨F_p, β⟩ with β the normalised mean of B (NeMo);
///                          kDinemo max_k ⟨F_p, B_k⟩ (DINeMo's background bank).
///  - kNemo loss      L = 1 − (1/HW) Σ_p relu(o_p − c_p)   (per-pixel one-hot Z: a pixel is object
///                     where o_p > c_p). NeMo's code writes 1 − mean max(o, c), which is L − mean(c):
///                     the same minimiser, since c does not depend on the pose.
///  - kDinemo loss    L = −(κ/HW) [Σ_{p∈Z} o_p + Σ_{p∉Z} c_p] with Z the foreground mask fixed
///                     before optimising (the negative log-likelihood −Σ log p per pixel). Each vMF
///                     term has the normaliser −log C_D(κ) = −log(κ^{D/2−1} / ((2π)^{D/2} I_{D/2−1}(κ))),
///                     the same for every pixel and pose, so it is left out: L is the NLL up to the
///                     constant HW·(−log C_D(κ))/HW. Without a mask, Z is the rendered silhouette.
///
/// Gradients are with respect to a left twist ξ = (ρ, φ) ∈ R⁶ of the pose (core/se3.hpp),
/// T_cam_obj ← Exp(ξ) T_cam_obj, so ∂P/∂ξ = [I | −[P]×] for a camera-frame point P. The face
/// of each pixel stays fixed; its barycentrics are recomputed from the geometry
/// (RayBarycentrics), which is the differentiable path. Re-rasterise to move faces.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/dot.hpp"
#include "dinemo/likelihood/options.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/gemm.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/scalar.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

/// What the likelihood reads from a rasterisation: anything with `width`, `height`,
/// `face_id` (H·W int32, −1 empty) and `bary` (H·W·3 float), such as render's RasterBuffers.
template <typename R>
concept FaceAssignment = requires(const R& r) {
  { r.width } -> std::convertible_to<int>;
  { r.height } -> std::convertible_to<int>;
  { r.face_id[0] } -> std::convertible_to<std::int32_t>;
  { r.bary[0] } -> std::convertible_to<float>;
};

// ---------------------------------------------------------------------------------------------
// Clutter scores (pose independent, computed once per image).
// ---------------------------------------------------------------------------------------------

/// c_p for every pixel (H·W) into `out` (resized). K = 0 gives c = 0.
template <int Dim>
void ClutterScores(FeatureMapView<const float> F, const FeatureMatrix<float, Dim>& background,
                   LikelihoodVariant variant, std::vector<float>& out) {
  const auto n = static_cast<Eigen::Index>(F.NumPixels());
  out.assign(static_cast<std::size_t>(n), 0.0f);
  if (background.rows() == 0) return;
  DINEMO_CHECK(background.cols() == F.dim, "ClutterScores: background dimension ",
               background.cols(), " != feature map dimension ", F.dim);
  const auto Fm = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic,
                                                 Eigen::RowMajor>>(F.data, n, F.dim);
  Eigen::Map<Eigen::VectorXf> c(out.data(), n);
  if (variant == LikelihoodVariant::kNemo) {
    Eigen::VectorXf beta = background.colwise().sum().transpose();
    const float norm = beta.norm();
    if (norm > 0) beta /= norm;
    c.noalias() = Fm * beta;
  } else {
    // (HW×D)·(D×K), then a row max: one GEMM, K is small.
    const Eigen::Index K = background.rows();
    Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> s(n, K);
    GemmABt(n, K, F.dim, F.data, F.dim, background.data(), background.cols(), s.data(), K);
    c = s.rowwise().maxCoeff();
  }
}

// ---------------------------------------------------------------------------------------------
// Geometry of one pixel and a fixed face (Scalar-generic: double, float, ceres::Jet).
// ---------------------------------------------------------------------------------------------

/// The ray through pixel coordinate (u, v) (z = 1), in the camera frame.
template <typename T>
[[nodiscard]] Eigen::Matrix<T, 3, 1> PixelRay(const PinholeCamera<double>& camera, double u,
                                              double v) {
  return {T((u - camera.cx) / camera.fx), T((v - camera.cy) / camera.fy), T(1)};
}

/// Perspective-correct barycentrics of the point where ray d meets the plane of the camera-frame
/// triangle (P0, P1, P2): b_i = [d, P_j, P_k] / Σ, with [a, b, c] = a·(b × c) and (i, j, k)
/// cyclic. Exact for any pose (also outside the triangle, where some b_i < 0).
template <typename T>
void RayBarycentrics(const Eigen::Matrix<T, 3, 1>& d, const Eigen::Matrix<T, 3, 1>& P0,
                     const Eigen::Matrix<T, 3, 1>& P1, const Eigen::Matrix<T, 3, 1>& P2, T b[3]) {
  const T n0 = d.dot(P1.cross(P2));
  const T n1 = d.dot(P2.cross(P0));
  const T n2 = d.dot(P0.cross(P1));
  const T inv = T(1) / (n0 + n1 + n2);
  b[0] = n0 * inv;
  b[1] = n1 * inv;
  b[2] = n2 * inv;
}

/// RayBarycentrics and ∂b/∂P (3 × 9, columns P0 | P1 | P2), double.
inline void RayBarycentricsJacobian(const Eigen::Vector3d& d, const Eigen::Vector3d* P, double b[3],
                                    Eigen::Matrix<double, 3, 9>& db_dP) {
  double n[3];
  Eigen::Matrix<double, 3, 9> dn;
  for (int i = 0; i < 3; ++i) {
    const int j = (i + 1) % 3, k = (i + 2) % 3;
    n[i] = d.dot(P[j].cross(P[k]));
    // n_i = d·(P_j × P_k) = P_j·(P_k × d) = P_k·(d × P_j); it does not depend on P_i.
    dn.block<1, 3>(i, 3 * i).setZero();
    dn.block<1, 3>(i, 3 * j) = P[k].cross(d).transpose();
    dn.block<1, 3>(i, 3 * k) = d.cross(P[j]).transpose();
  }
  const double s = n[0] + n[1] + n[2];
  const Eigen::Matrix<double, 1, 9> ds = dn.colwise().sum();
  for (int i = 0; i < 3; ++i) {
    b[i] = n[i] / s;
    db_dP.row(i) = (dn.row(i) - b[i] * ds) / s;
  }
}

// ---------------------------------------------------------------------------------------------
// The likelihood.
// ---------------------------------------------------------------------------------------------

/// Reusable per-image state: clutter scores and the per-pixel foreground mask (no allocation per
/// evaluation once Prepare has run).
struct LikelihoodImage {
  FeatureMapView<const float> features;
  std::vector<float> clutter;     ///< c_p, H·W
  std::vector<std::uint8_t> fg;   ///< Z for kDinemo with a mask, H·W (empty: no mask)
  LikelihoodOptions options;

  /// `mask` (H·W, nonzero = object) may be null. kNemo ignores the mask (its Z is per pixel).
  template <int Dim>
  void Prepare(FeatureMapView<const float> F, const FeatureMatrix<float, Dim>& background,
               const LikelihoodOptions& opts, const std::vector<std::uint8_t>* mask) {
    opts.Check();
    features = F;
    options = opts;
    ClutterScores<Dim>(F, background, opts.variant, clutter);
    fg.clear();
    if (mask && opts.variant == LikelihoodVariant::kDinemo) {
      DINEMO_CHECK(mask->size() == F.NumPixels(), "LikelihoodImage: mask has ", mask->size(),
                   " pixels but the feature map has ", F.NumPixels());
      fg.resize(mask->size());
      for (std::size_t i = 0; i < fg.size(); ++i) fg[i] = (*mask)[i] ? 1 : 0;
    }
  }
  [[nodiscard]] bool HasMask() const { return !fg.empty(); }
  [[nodiscard]] int width() const { return features.width; }
  [[nodiscard]] int height() const { return features.height; }

  /// ∂L/∂o_p and the constant part of one pixel, given whether it is covered and its o_p.
  /// Returns the pixel's contribution to Σ (before the 1/HW and sign conventions of Loss).
  [[nodiscard]] double PixelTerm(std::size_t p, bool covered, double o, double* dterm_do) const {
    const double c = clutter[p];
    if (options.variant == LikelihoodVariant::kNemo) {
      // relu(o − c), o = 0 when uncovered.
      const double oo = covered ? o : 0.0;
      const bool active = oo > c;
      if (dterm_do) *dterm_do = (covered && active) ? 1.0 : 0.0;
      return active ? oo - c : 0.0;
    }
    const bool in_z = HasMask() ? fg[p] != 0 : covered;
    if (dterm_do) *dterm_do = (in_z && covered) ? options.kappa : 0.0;
    return options.kappa * (in_z ? (covered ? o : 0.0) : c);
  }
  /// L from Σ of PixelTerm.
  [[nodiscard]] double LossFromSum(double sum) const {
    const double inv = 1.0 / static_cast<double>(features.NumPixels());
    return options.variant == LikelihoodVariant::kNemo ? 1.0 - sum * inv : -sum * inv;
  }
  /// ∂L/∂(Σ PixelTerm).
  [[nodiscard]] double LossScale() const {
    const double inv = 1.0 / static_cast<double>(features.NumPixels());
    return -inv;
  }
};

/// o_p from the rasteriser's own barycentrics (the fast path used to score hypotheses).
template <int Dim>
[[nodiscard]] inline double ObjectScoreFromBary(const float* f, const float* bary, const std::int32_t* face,
                                                const FeatureMatrix<float, Dim>& C) {
  const std::ptrdiff_t D = C.cols();
  return bary[0] * Dot(f, C.row(face[0]).data(), D) + bary[1] * Dot(f, C.row(face[1]).data(), D) +
         bary[2] * Dot(f, C.row(face[2]).data(), D);
}

/// L of a rasterised pose, from the rasteriser's barycentrics. Allocation-free.
template <int Dim, FaceAssignment Raster>
[[nodiscard]] double EvaluateLoss(const LikelihoodImage& image, const Raster& raster,
                                  const NeuralMesh<float, Dim>& nmesh) {
  DINEMO_CHECK(raster.width == image.width() && raster.height == image.height(),
               "EvaluateLoss: raster is ", raster.width, "x", raster.height,
               " but the feature map is ", image.width(), "x", image.height());
  const auto& F = image.features;
  const std::size_t n = F.NumPixels();
  double sum = 0.0;
  for (std::size_t p = 0; p < n; ++p) {
    const std::int32_t f = raster.face_id[p];
    double o = 0.0;
    if (f >= 0) {
      o = ObjectScoreFromBary<Dim>(F.data + p * F.dim, &raster.bary[3 * p],
                                   nmesh.mesh.faces.row(f).data(), nmesh.vertex_features);
    }
    sum += image.PixelTerm(p, f >= 0, o, nullptr);
  }
  return image.LossFromSum(sum);
}

/// L at pose T_cam_obj with the faces of `raster` fixed, barycentrics recomputed from the
/// geometry, for any Scalar T (double, or ceres::Jet to check the analytic gradient).
/// `R_cam_obj`, `t_cam_obj` in T; the mesh is converted per face.
template <typename T, int Dim, FaceAssignment Raster>
[[nodiscard]] T EvaluateLossFixedFaces(const LikelihoodImage& image, const Raster& raster,
                                       const NeuralMesh<float, Dim>& nmesh,
                                       const Eigen::Matrix<T, 3, 3>& R_cam_obj,
                                       const Eigen::Matrix<T, 3, 1>& t_cam_obj,
                                       const PinholeCamera<double>& camera) {
  const auto& F = image.features;
  const auto& V = nmesh.mesh.vertices;
  T sum = T(0);
  for (int r = 0; r < F.height; ++r) {
    for (int c = 0; c < F.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * F.width + c;
      const std::int32_t f = raster.face_id[p];
      if (f < 0) {
        sum += T(image.PixelTerm(p, false, 0.0, nullptr));
        continue;
      }
      Eigen::Matrix<T, 3, 1> P[3];
      double g[3];
      const Eigen::Map<const Eigen::VectorXf> fv(F.data + p * F.dim, F.dim);
      for (int j = 0; j < 3; ++j) {
        const std::int32_t vi = nmesh.mesh.faces(f, j);
        P[j] = R_cam_obj * V.row(vi).transpose().template cast<double>().template cast<T>() + t_cam_obj;
        g[j] = fv.dot(nmesh.vertex_features.row(vi).transpose());
      }
      T b[3];
      RayBarycentrics<T>(PixelRay<T>(camera, c + 0.5, r + 0.5), P[0], P[1], P[2], b);
      const T o = b[0] * g[0] + b[1] * g[1] + b[2] * g[2];
      double dterm = 0.0;
      const double term = image.PixelTerm(p, true, ToDouble(o), &dterm);
      // The term is piecewise linear in o: term + dterm · (o − o.a) carries the derivative.
      sum += T(term) + dterm * (o - T(ToDouble(o)));
    }
  }
  const double inv = 1.0 / static_cast<double>(F.NumPixels());
  return image.options.variant == LikelihoodVariant::kNemo ? T(1) - sum * inv : -sum * inv;
}

/// L and ∂L/∂ξ (left twist ξ = (ρ, φ)) at T_cam_obj with the faces of `raster` fixed.
/// Allocation-free. Returns L.
template <int Dim, FaceAssignment Raster>
double EvaluateLossAndGradient(const LikelihoodImage& image, const Raster& raster,
                               const NeuralMesh<float, Dim>& nmesh, const Rigid3d& T_cam_obj,
                               const PinholeCamera<double>& camera,
                               Eigen::Matrix<double, 6, 1>* gradient) {
  const auto& F = image.features;
  const Eigen::Matrix3d R = T_cam_obj.RotationMatrix();
  const Eigen::Vector3d t = T_cam_obj.translation();
  double sum = 0.0;
  Eigen::Matrix<double, 6, 1> dsum = Eigen::Matrix<double, 6, 1>::Zero();
  for (int r = 0; r < F.height; ++r) {
    for (int c = 0; c < F.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * F.width + c;
      const std::int32_t f = raster.face_id[p];
      if (f < 0) {
        sum += image.PixelTerm(p, false, 0.0, nullptr);
        continue;
      }
      Eigen::Vector3d P[3];
      double g[3];
      const float* fv = F.data + p * F.dim;
      for (int j = 0; j < 3; ++j) {
        const std::int32_t vi = nmesh.mesh.faces(f, j);
        P[j] = R * nmesh.mesh.vertices.row(vi).transpose().template cast<double>() + t;
        g[j] = Dot(fv, nmesh.vertex_features.row(vi).data(), static_cast<std::ptrdiff_t>(F.dim));
      }
      double b[3];
      Eigen::Matrix<double, 3, 9> db_dP;
      RayBarycentricsJacobian(PixelRay<double>(camera, c + 0.5, r + 0.5), P, b, db_dP);
      const double o = b[0] * g[0] + b[1] * g[1] + b[2] * g[2];
      double dterm = 0.0;
      sum += image.PixelTerm(p, true, o, &dterm);
      if (gradient && dterm != 0.0) {
        // ∂o/∂P_j = Σ_i g_i ∂b_i/∂P_j;  ∂P_j/∂ξ = [I | −[P_j]×]  ⇒  ∂o/∂φ = Σ_j P_j × ∂o/∂P_j.
        const Eigen::Matrix<double, 1, 9> do_dP = g[0] * db_dP.row(0) + g[1] * db_dP.row(1) +
                                                  g[2] * db_dP.row(2);
        for (int j = 0; j < 3; ++j) {
          const Eigen::Vector3d a = do_dP.segment<3>(3 * j).transpose();
          dsum.head<3>() += dterm * a;
          dsum.tail<3>() += dterm * P[j].cross(a);
        }
      }
    }
  }
  if (gradient) *gradient = image.LossScale() * dsum;
  return image.LossFromSum(sum);
}

// ---------------------------------------------------------------------------------------------
// The silhouette term: what L gains or loses as the silhouette moves across pixel centres.
// ---------------------------------------------------------------------------------------------

/// The edges of a mesh, each with its two faces (f[1] = −1 where the edge has one face, or where
/// more than two faces meet). Vertices at the same position count as one (the cuboid template
/// repeats the vertices along the box's edges on each side), and an edge names the first of them.
struct MeshEdges {
  struct Edge {
    std::int32_t v[2];
    std::int32_t f[2];
  };
  std::vector<Edge> edges;

  template <typename S>
  void Build(const TriangleMesh<S>& mesh) {
    struct Half {
      std::int64_t key;
      std::int32_t face;
    };
    const std::int64_t n = mesh.NumVertices();
    std::vector<std::int32_t> order(static_cast<std::size_t>(n)), weld(static_cast<std::size_t>(n));
    for (std::int32_t i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
    const auto less = [&](std::int32_t a, std::int32_t b) {
      for (int k = 0; k < 3; ++k)
        if (mesh.vertices(a, k) != mesh.vertices(b, k)) return mesh.vertices(a, k) < mesh.vertices(b, k);
      return a < b;
    };
    std::sort(order.begin(), order.end(), less);
    for (std::size_t i = 0; i < order.size(); ++i) {
      const bool same = i > 0 && mesh.vertices.row(order[i]) == mesh.vertices.row(order[i - 1]);
      weld[static_cast<std::size_t>(order[i])] = same ? weld[static_cast<std::size_t>(order[i - 1])] : order[i];
    }
    std::vector<Half> halves;
    halves.reserve(static_cast<std::size_t>(3 * mesh.NumFaces()));
    for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f)
      for (int j = 0; j < 3; ++j) {
        const std::int64_t a = weld[static_cast<std::size_t>(mesh.faces(f, j))];
        const std::int64_t b = weld[static_cast<std::size_t>(mesh.faces(f, (j + 1) % 3))];
        halves.push_back({std::min(a, b) * n + std::max(a, b), static_cast<std::int32_t>(f)});
      }
    std::sort(halves.begin(), halves.end(),
              [](const Half& x, const Half& y) { return x.key < y.key || (x.key == y.key && x.face < y.face); });
    edges.clear();
    for (std::size_t i = 0; i < halves.size();) {
      std::size_t j = i;
      while (j < halves.size() && halves[j].key == halves[i].key) ++j;
      const auto v0 = static_cast<std::int32_t>(halves[i].key / n), v1 = static_cast<std::int32_t>(halves[i].key % n);
      if (j - i == 2) {
        edges.push_back({{v0, v1}, {halves[i].face, halves[i + 1].face}});
      } else {
        for (std::size_t k = i; k < j; ++k) edges.push_back({{v0, v1}, {halves[k].face, -1}});
      }
      i = j;
    }
  }
};

/// Reusable storage of SilhouetteSum (camera-frame vertices and the faces' facing).
struct SilhouetteScratch {
  std::vector<Eigen::Vector3d> P;
  std::vector<std::uint8_t> front;
};

/// The silhouette term S of L at T_cam_obj and the faces of `raster`, in the units of Σ PixelTerm
/// (L + LossScale()·S is the silhouette-smoothed loss), and ∂S/∂ξ (left twist) into `gradient`
/// when it is not null. Allocation-free once `scratch` has grown.
///
/// Silhouette edges are the mesh edges between a front and a back face (or the edge of a single
/// front face). Where one crosses the segment between the centres of a covered pixel p and an
/// uncovered neighbour q, at a distance s ∈ [0, 1] pixels from p's centre, the discrete L counts p
/// as covered whatever s; S adds (s − ½)·Δ, with Δ the pixel term covered minus uncovered at q
/// where s > ½ and at p otherwise, so that L + S changes continuously as the edge passes a pixel
/// centre, as coverage of a pixel-wide box would (antialiasing in the manner of nvdiffrast,
/// Laine et al. 2020). The covered score is the edge's own, ⟨F_x, (1 − λ) C_a + λ C_b⟩ at the
/// crossing's parameter λ along the edge a → b. An edge more vertical than horizontal in the image
/// is crossed by horizontal pixel pairs, otherwise by vertical ones, so each unit of the
/// silhouette's displacement counts once.
template <int Dim, FaceAssignment Raster>
double SilhouetteSum(const LikelihoodImage& image, const Raster& raster, const NeuralMesh<float, Dim>& nmesh,
                     const MeshEdges& edges, const Rigid3d& T_cam_obj, const PinholeCamera<double>& camera,
                     SilhouetteScratch& scratch, Eigen::Matrix<double, 6, 1>* gradient) {
  const auto& F = image.features;
  const auto& mesh = nmesh.mesh;
  const Eigen::Matrix3d R = T_cam_obj.RotationMatrix();
  const Eigen::Vector3d t = T_cam_obj.translation();
  scratch.P.resize(static_cast<std::size_t>(mesh.NumVertices()));
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i)
    scratch.P[static_cast<std::size_t>(i)] = R * mesh.vertices.row(i).transpose().template cast<double>() + t;
  scratch.front.resize(static_cast<std::size_t>(mesh.NumFaces()));
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d& a = scratch.P[static_cast<std::size_t>(mesh.faces(f, 0))];
    const Eigen::Vector3d& b = scratch.P[static_cast<std::size_t>(mesh.faces(f, 1))];
    const Eigen::Vector3d& c = scratch.P[static_cast<std::size_t>(mesh.faces(f, 2))];
    scratch.front[static_cast<std::size_t>(f)] = (b - a).cross(c - a).dot(a) < 0 ? 1 : 0;
  }
  const double focal[2] = {camera.fx, camera.fy}, centre[2] = {camera.cx, camera.cy};
  const int size[2] = {F.width, F.height};
  double sum = 0.0;
  Eigen::Matrix<double, 6, 1> dsum = Eigen::Matrix<double, 6, 1>::Zero();
  for (const MeshEdges::Edge& e : edges.edges) {
    const bool front0 = scratch.front[static_cast<std::size_t>(e.f[0])] != 0;
    const bool silhouette = e.f[1] < 0 ? front0 : front0 != (scratch.front[static_cast<std::size_t>(e.f[1])] != 0);
    if (!silhouette) continue;
    const Eigen::Vector3d& A = scratch.P[static_cast<std::size_t>(e.v[0])];
    const Eigen::Vector3d& B = scratch.P[static_cast<std::size_t>(e.v[1])];
    if (!(A.z() > 1e-3 && B.z() > 1e-3)) continue;
    const double qa[2] = {focal[0] * A.x() / A.z() + centre[0], focal[1] * A.y() / A.z() + centre[1]};
    const double qb[2] = {focal[0] * B.x() / B.z() + centre[0], focal[1] * B.y() / B.z() + centre[1]};
    // k: the axis of the pixel lines crossed (1: rows, for an edge more vertical); m: the other.
    const int k = std::abs(qb[1] - qa[1]) >= std::abs(qb[0] - qa[0]) ? 1 : 0, m = 1 - k;
    const double lo = std::min(qa[k], qb[k]), hi = std::max(qa[k], qb[k]);
    if (!(hi > lo)) continue;
    const double dk = qb[k] - qa[k];
    for (int line = std::max(0, static_cast<int>(std::ceil(lo - 0.5))); line < size[k] && line + 0.5 < hi; ++line) {
      const double fixed = line + 0.5;
      if (fixed < lo) continue;
      const double lambda = (fixed - qa[k]) / dk;
      const double cross = qa[m] + lambda * (qb[m] - qa[m]);
      const int c0 = static_cast<int>(std::floor(cross - 0.5));
      if (c0 < 0 || c0 + 1 >= size[m]) continue;
      const auto pixel = [&](int along) {
        return k == 1 ? static_cast<std::size_t>(line) * F.width + along
                      : static_cast<std::size_t>(along) * F.width + line;
      };
      const std::size_t p0 = pixel(c0), p1 = pixel(c0 + 1);
      const bool cov0 = raster.face_id[p0] >= 0, cov1 = raster.face_id[p1] >= 0;
      if (cov0 == cov1) continue;
      // s from the covered pixel's centre towards the uncovered one.
      const double sigma = cov0 ? 1.0 : -1.0;
      const double s = cov0 ? cross - (c0 + 0.5) : (c0 + 1.5) - cross;
      const std::size_t x = s > 0.5 ? (cov0 ? p1 : p0) : (cov0 ? p0 : p1);
      const float* fx = F.data + x * F.dim;
      const auto D = static_cast<std::ptrdiff_t>(F.dim);
      const double ga = Dot(fx, nmesh.vertex_features.row(e.v[0]).data(), D);
      const double gb = Dot(fx, nmesh.vertex_features.row(e.v[1]).data(), D);
      const double o = (1 - lambda) * ga + lambda * gb;
      double dterm = 0.0;
      const double delta = image.PixelTerm(x, true, o, &dterm) - image.PixelTerm(x, false, 0.0, nullptr);
      sum += (s - 0.5) * delta;
      if (!gradient) continue;
      // d[(s − ½)Δ] = Δ σ dcross + (s − ½) dterm (gb − ga) dλ, with
      // dcross = (1 − λ) dq_a[m] + λ dq_b[m] + (q_b[m] − q_a[m]) dλ and
      // dλ = −((1 − λ) dq_a[k] + λ dq_b[k]) / dk.
      const double w_cross = delta * sigma;
      const double w_lambda = w_cross * (qb[m] - qa[m]) + (s - 0.5) * dterm * (gb - ga);
      const auto add = [&](const Eigen::Vector3d& P, double weight_m, double weight_k) {
        // ∂q[i]/∂P = f_i (e_i / z − P_i e_z / z²).
        const double iz = 1.0 / P.z();
        Eigen::Vector3d dm = Eigen::Vector3d::Zero(), dkv = Eigen::Vector3d::Zero();
        dm[m] = focal[m] * iz;
        dm[2] = -focal[m] * P[m] * iz * iz;
        dkv[k] = focal[k] * iz;
        dkv[2] = -focal[k] * P[k] * iz * iz;
        const Eigen::Vector3d a = weight_m * dm + weight_k * dkv;
        dsum.head<3>() += a;
        dsum.tail<3>() += P.cross(a);
      };
      add(A, w_cross * (1 - lambda), -w_lambda * (1 - lambda) / dk);
      add(B, w_cross * lambda, -w_lambda * lambda / dk);
    }
  }
  if (gradient) *gradient = dsum;
  return sum;
}

}  // namespace dinemo
