#pragma once
/// \file
/// Vertex features with controlled front/back and left/right ambiguity, for simulated datasets.
///
/// Two symmetries of a car-like template, both about the centre c of its bounding box (CAD frame,
/// x = width, y = length, z = up):
///   front/back  FB: (x, y, z) ↦ (2c_x − x, 2c_y − y, z), the half turn about the vertical axis
///               (what the azimuth + π pose does to the template);
///   left/right  LR: (x, y, z) ↦ (2c_x − x, y, z), the mirror across the mid-plane.
/// SymmetryPartners() matches every vertex i to the vertex whose position *and* normal are closest
/// to the transformed ones (normals separate the duplicated edge vertices of NeMo's cuboid), and
/// checks that both maps are involutions that commute.
///
/// The features (exact, not approximate): with knobs X = front_back and Y = left_right in [0, 1],
///   C_i = √(XY) s_O + √(X(1−Y)) a_{i,FB i} + √(Y(1−X)) b_{i,LR i} + √((1−X)(1−Y)) u_i,
/// where O is i's orbit {i, FB i, LR i, FB LR i}, s is shared by the orbit, a by the FB pair, b by
/// the LR pair, u is i's own, and all vectors of one orbit are orthonormal (Gram–Schmidt). So
///   <C_i, C_FB(i)> = X,   <C_i, C_LR(i)> = Y,   <C_i, C_FB(LR(i))> = X·Y,   |C_i| = 1
/// exactly (up to rounding), and vertices of different orbits are independent. X = 1 makes the
/// azimuth + π pose score exactly as well as the true one; Y = 1 makes the two sides' features
/// identical (a mirrored *pose* still does not fit: it renders the flipped image).
///
/// Smoothness: each vector is √(1−ρ) g + √ρ F(q) before orthogonalisation, with g Gaussian and F
/// a random-Fourier-feature field (RBF kernel of length `length_scale`) evaluated at a position q
/// invariant under the vector's own symmetry, so nearby vertices get similar features as trained
/// ones do.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/mesh_symmetry.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

struct SymmetryPartners {
  std::vector<std::int32_t> front_back;  ///< N: FB partner of each vertex
  std::vector<std::int32_t> left_right;  ///< N: LR partner of each vertex
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double max_mismatch = 0;               ///< largest |p_partner − T p_i| (CAD units)
};

/// FB and LR partners (see the file comment). Throws when a map is not an involution or the two
/// do not commute: the mesh is then not symmetric enough for the construction.
template <typename Scalar>
[[nodiscard]] SymmetryPartners ComputeSymmetryPartners(const TriangleMesh<Scalar>& mesh) {
  mesh.Check("ComputeSymmetryPartners");
  const Eigen::Index n = mesh.NumVertices();
  DINEMO_CHECK(n > 0, "ComputeSymmetryPartners: empty mesh");
  const auto [lo, hi] = mesh.BoundingBox();
  SymmetryPartners sp;
  sp.centre = (0.5 * (lo + hi)).template cast<double>();
  double fb_mismatch = 0.0, lr_mismatch = 0.0;
  sp.front_back = MirrorPartners(mesh, Eigen::Vector3d(-1, -1, 1), &fb_mismatch);
  sp.left_right = MirrorPartners(mesh, Eigen::Vector3d(-1, 1, 1), &lr_mismatch);
  sp.max_mismatch = std::max(fb_mismatch, lr_mismatch);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto u = static_cast<std::size_t>(i);
    DINEMO_CHECK(sp.front_back[static_cast<std::size_t>(sp.front_back[u])] == i &&
                     sp.left_right[static_cast<std::size_t>(sp.left_right[u])] == i,
                 "ComputeSymmetryPartners: vertex ", i,
                 " has no consistent mirror partner; the mesh is not front/back and left/right "
                 "symmetric about its box centre");
    DINEMO_CHECK(sp.front_back[static_cast<std::size_t>(sp.left_right[u])] ==
                     sp.left_right[static_cast<std::size_t>(sp.front_back[u])],
                 "ComputeSymmetryPartners: the front/back and left/right maps do not commute at vertex ", i);
  }
  return sp;
}

struct SymmetricFeatureOptions {
  int dim = 128;               ///< D; at least 9 (an orbit needs up to 9 orthonormal vectors)
  double front_back = 0.0;     ///< X = <C_i, C_FB(i)>, in [0, 1]
  double left_right = 0.0;     ///< Y = <C_i, C_LR(i)>, in [0, 1]
  double smoothness = 0.5;     ///< ρ in [0, 1]: share of the smooth field in each vector
  double length_scale = 0.08;  ///< RBF length of the smooth field, CAD units
  int num_background = 32;     ///< K background (clutter) features, random unit vectors

  void Check() const {
    DINEMO_CHECK(dim >= 9 && dim <= 65536, "SymmetricFeatureOptions: dim must be in 9..65536, got ", dim);
    DINEMO_CHECK(front_back >= 0 && front_back <= 1, "SymmetricFeatureOptions: front_back must be in [0, 1], got ",
                 front_back);
    DINEMO_CHECK(left_right >= 0 && left_right <= 1, "SymmetricFeatureOptions: left_right must be in [0, 1], got ",
                 left_right);
    DINEMO_CHECK(smoothness >= 0 && smoothness <= 1, "SymmetricFeatureOptions: smoothness must be in [0, 1], got ",
                 smoothness);
    DINEMO_CHECK(std::isfinite(length_scale) && length_scale > 0,
                 "SymmetricFeatureOptions: length_scale must be > 0, got ", length_scale);
    DINEMO_CHECK(num_background >= 0 && num_background <= 1 << 20,
                 "SymmetricFeatureOptions: num_background must be in 0..2^20, got ", num_background);
  }
};

namespace detail {
/// D random Fourier features of an RBF kernel: F(q)_k = √2 cos(w_k·q + φ_k), |F|² ≈ D.
struct FourierField {
  Eigen::MatrixX3d w;
  Eigen::VectorXd phase;
  FourierField(int dim, double length_scale, Rng& rng) : w(dim, 3), phase(dim) {
    for (int k = 0; k < dim; ++k) {
      for (int j = 0; j < 3; ++j) w(k, j) = rng.Normal() / length_scale;
      phase(k) = rng.Uniform(0.0, 2.0 * std::numbers::pi);
    }
  }
  [[nodiscard]] Eigen::VectorXd operator()(const Eigen::Vector3d& q) const {
    return std::sqrt(2.0) * ((w * q + phase).array().cos()).matrix();
  }
};
}  // namespace detail

/// The neural mesh of `mesh` with symmetric features (file comment) and a random background bank.
/// Deterministic in `rng`'s state.
template <typename Scalar = float>
[[nodiscard]] NeuralMesh<Scalar> MakeSymmetricNeuralMesh(const TriangleMesh<double>& mesh,
                                                         const SymmetricFeatureOptions& o, Rng& rng) {
  o.Check();
  const SymmetryPartners sp = ComputeSymmetryPartners(mesh);
  const int d = o.dim;
  const Eigen::Index n = mesh.NumVertices();
  // Four independent fields: s, a, b, u.
  detail::FourierField fs(d, o.length_scale, rng), fa(d, o.length_scale, rng),
      fb(d, o.length_scale, rng), fu(d, o.length_scale, rng);
  const double rho = o.smoothness;
  const auto raw = [&](const detail::FourierField& field, const Eigen::Vector3d& q) {
    Eigen::VectorXd g(d);
    for (int k = 0; k < d; ++k) g(k) = rng.Normal();
    return Eigen::VectorXd(std::sqrt(1.0 - rho) * g + std::sqrt(rho) * field(q));
  };
  const double X = o.front_back, Y = o.left_right;
  const double ws = std::sqrt(X * Y), wa = std::sqrt(X * (1 - Y)), wb = std::sqrt(Y * (1 - X)),
               wu = std::sqrt((1 - X) * (1 - Y));
  Eigen::MatrixXd C(n, d);
  std::vector<std::uint8_t> done(static_cast<std::size_t>(n), 0);
  const auto FB = [&](Eigen::Index i) { return static_cast<Eigen::Index>(sp.front_back[static_cast<std::size_t>(i)]); };
  const auto LR = [&](Eigen::Index i) { return static_cast<Eigen::Index>(sp.left_right[static_cast<std::size_t>(i)]); };
  for (Eigen::Index i0 = 0; i0 < n; ++i0) {
    if (done[static_cast<std::size_t>(i0)]) continue;
    std::vector<Eigen::Index> orbit{i0, FB(i0), LR(i0), FB(LR(i0))};
    std::sort(orbit.begin(), orbit.end());
    orbit.erase(std::unique(orbit.begin(), orbit.end()), orbit.end());
    const auto local = [&](Eigen::Index i) {
      return Eigen::Vector3d(mesh.vertices.row(i).transpose() - sp.centre);
    };
    // Keys in a fixed order: s, then a per FB pair, b per LR pair, u per vertex (pairs keyed by
    // their smaller index, so both members find the same vector).
    std::vector<Eigen::VectorXd> basis;
    const auto orthonormal = [&](Eigen::VectorXd v) {
      for (const auto& b : basis) v -= b.dot(v) * b;
      const double len = v.norm();
      DINEMO_CHECK(len > 1e-9, "MakeSymmetricNeuralMesh: degenerate Gram–Schmidt step");
      v /= len;
      basis.push_back(v);
      return v;
    };
    const Eigen::Vector3d q0 = local(i0);
    const Eigen::VectorXd s = orthonormal(raw(fs, {std::abs(q0.x()), std::abs(q0.y()), q0.z()}));
    std::vector<std::pair<Eigen::Index, Eigen::VectorXd>> a, b;
    for (Eigen::Index i : orbit) {
      const Eigen::Index key = std::min(i, FB(i));
      if (std::none_of(a.begin(), a.end(), [&](const auto& e) { return e.first == key; })) {
        const Eigen::Vector3d q = local(key);
        const double sg = q.y() != 0 ? (q.y() > 0 ? 1.0 : -1.0) : (q.x() >= 0 ? 1.0 : -1.0);
        a.emplace_back(key, orthonormal(raw(fa, {sg * q.x(), sg * q.y(), q.z()})));
      }
    }
    for (Eigen::Index i : orbit) {
      const Eigen::Index key = std::min(i, LR(i));
      if (std::none_of(b.begin(), b.end(), [&](const auto& e) { return e.first == key; })) {
        const Eigen::Vector3d q = local(key);
        b.emplace_back(key, orthonormal(raw(fb, {std::abs(q.x()), q.y(), q.z()})));
      }
    }
    const auto find = [](const auto& list, Eigen::Index key) -> const Eigen::VectorXd& {
      for (const auto& e : list)
        if (e.first == key) return e.second;
      Fail("MakeSymmetricNeuralMesh: internal key lookup failed");
    };
    for (Eigen::Index i : orbit) {
      const Eigen::VectorXd u = orthonormal(raw(fu, local(i)));
      C.row(i) = (ws * s + wa * find(a, std::min(i, FB(i))) + wb * find(b, std::min(i, LR(i))) + wu * u)
                     .transpose();
      done[static_cast<std::size_t>(i)] = 1;
    }
  }
  NeuralMesh<Scalar> nm;
  nm.mesh = mesh.template Cast<Scalar>();
  nm.category = "car";
  nm.vertex_features = C.cast<Scalar>();
  nm.background_features.resize(o.num_background, d);
  for (int k = 0; k < o.num_background; ++k) {
    Eigen::VectorXd g(d);
    for (int j = 0; j < d; ++j) g(j) = rng.Normal();
    nm.background_features.row(k) = (g / g.norm()).cast<Scalar>().transpose();
  }
  nm.Normalize();  // removes the float rounding of the exact unit rows
  return nm;
}

}  // namespace dinemo::synth
