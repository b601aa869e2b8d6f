#pragma once
// Test-only helpers for the likelihood and refinement tests: a naive reference rasteriser (the
// slow, obviously-correct twin: every face against every pixel of its box, exact ray-plane
// barycentrics) and a seeded synthetic image rendered from a random neural mesh at a known pose.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/likelihood/vmf.hpp"

namespace dinemo::test {

inline constexpr double kDeg = std::numbers::pi / 180.0;

/// Same fields as render's RasterBuffers.
struct NaiveRaster {
  int width = 0, height = 0;
  std::vector<std::int32_t> face_id;
  std::vector<float> depth;
  std::vector<float> bary;
};

/// Reference rasteriser: a pixel centre is covered by a face when the ray through it hits the
/// face with all barycentrics ≥ 0 in front of the camera; the nearest hit wins.
template <typename MeshScalar>
void NaiveRasterize(const TriangleMesh<MeshScalar>& mesh, const Rigid3d& T_cam_obj,
                    const PinholeCamerad& cam, NaiveRaster& out) {
  out.width = cam.width;
  out.height = cam.height;
  const std::size_t n = static_cast<std::size_t>(cam.width) * cam.height;
  out.face_id.assign(n, -1);
  out.depth.assign(n, std::numeric_limits<float>::infinity());
  out.bary.assign(3 * n, 0.0f);
  std::vector<Eigen::Vector3d> P(static_cast<std::size_t>(mesh.NumVertices()));
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i)
    P[static_cast<std::size_t>(i)] = T_cam_obj * mesh.Vertex(i).template cast<double>();
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d& a = P[static_cast<std::size_t>(mesh.faces(f, 0))];
    const Eigen::Vector3d& b = P[static_cast<std::size_t>(mesh.faces(f, 1))];
    const Eigen::Vector3d& c = P[static_cast<std::size_t>(mesh.faces(f, 2))];
    if (a.z() <= 1e-3 || b.z() <= 1e-3 || c.z() <= 1e-3) continue;
    double umin = 1e30, umax = -1e30, vmin = 1e30, vmax = -1e30;
    for (const Eigen::Vector3d* q : {&a, &b, &c}) {
      const Eigen::Vector2d uv = cam.Project<double>(*q);
      umin = std::min(umin, uv.x()); umax = std::max(umax, uv.x());
      vmin = std::min(vmin, uv.y()); vmax = std::max(vmax, uv.y());
    }
    const int c0 = std::max(0, static_cast<int>(std::floor(umin - 1))),
              c1 = std::min(cam.width - 1, static_cast<int>(std::ceil(umax + 1)));
    const int r0 = std::max(0, static_cast<int>(std::floor(vmin - 1))),
              r1 = std::min(cam.height - 1, static_cast<int>(std::ceil(vmax + 1)));
    for (int r = r0; r <= r1; ++r) {
      for (int col = c0; col <= c1; ++col) {
        double w[3];
        const Eigen::Vector3d d = PixelRay<double>(cam, col + 0.5, r + 0.5);
        RayBarycentrics<double>(d, a, b, c, w);
        if (!(w[0] >= 0 && w[1] >= 0 && w[2] >= 0)) continue;
        const double z = w[0] * a.z() + w[1] * b.z() + w[2] * c.z();
        const std::size_t p = static_cast<std::size_t>(r) * cam.width + col;
        if (z < out.depth[p]) {
          out.depth[p] = static_cast<float>(z);
          out.face_id[p] = static_cast<std::int32_t>(f);
          for (int k = 0; k < 3; ++k) out.bary[3 * p + k] = static_cast<float>(w[k]);
        }
      }
    }
  }
}

/// The car feature-map camera (docs/method.md §2): 32×84 at focal 375, principal point centred,
/// optionally downscaled for quick tests.
inline PinholeCamerad CarFeatureCamera(double scale = 1.0) {
  PinholeCamerad cam{375.0, 375.0, 42.0, 16.0, 84, 32};
  return scale == 1.0 ? cam : cam.Scaled(scale);
}

/// Random neural mesh on the car cuboid: vertex features are random low-frequency functions of
/// the vertex position (normalised), so nearby surface points have similar features and the
/// likelihood has a basin of attraction some tens of degrees wide, as learned features do.
inline NeuralMesh<float> RandomNeuralMesh(int dim, int num_background, std::uint32_t seed,
                                          double frequency = 4.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 2.0 * 3.14159265358979);
  NeuralMesh<float> nm;
  nm.mesh = BuildCuboidTemplate<float>(CarBox());
  const Eigen::Index N = nm.mesh.NumVertices();
  nm.vertex_features.resize(N, dim);
  for (int k = 0; k < dim; ++k) {
    const Eigen::Vector3d w(g(rng) * frequency, g(rng) * frequency, g(rng) * frequency);
    const double phase = uni(rng);
    for (Eigen::Index i = 0; i < N; ++i)
      nm.vertex_features(i, k) =
          static_cast<float>(std::cos(w.dot(nm.mesh.Vertex(i).cast<double>()) + phase));
  }
  nm.background_features.resize(num_background, dim);
  for (int b = 0; b < num_background; ++b)
    for (int k = 0; k < dim; ++k) nm.background_features(b, k) = static_cast<float>(g(rng));
  nm.Normalize();
  nm.category = "car";
  return nm;
}

struct SyntheticImage {
  FeatureMap<float> features;
  std::vector<std::uint8_t> mask;  ///< rendered silhouette at the true pose
  Rigid3d T_cam_obj;
};

/// Renders `nm` at `T_cam_obj`: object pixels get the interpolated vertex feature, background
/// pixels a random background-bank feature, both plus Gaussian noise of std `noise` per channel,
/// then unit-normalised.
inline SyntheticImage RenderSyntheticImage(const NeuralMesh<float>& nm, const Rigid3d& T_cam_obj,
                                           const PinholeCamerad& cam, double noise,
                                           std::uint32_t seed) {
  NaiveRaster raster;
  NaiveRasterize(nm.mesh, T_cam_obj, cam, raster);
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const int D = static_cast<int>(nm.FeatureDim());
  SyntheticImage img{FeatureMap<float>(cam.height, cam.width, D, 8),
                     std::vector<std::uint8_t>(raster.face_id.size(), 0), T_cam_obj};
  const auto K = static_cast<int>(nm.NumBackground());
  std::uniform_int_distribution<int> pick(0, std::max(0, K - 1));
  for (std::size_t p = 0; p < raster.face_id.size(); ++p) {
    auto f = img.features.Matrix().row(static_cast<Eigen::Index>(p));
    const std::int32_t face = raster.face_id[p];
    if (face >= 0) {
      img.mask[p] = 255;
      f.setZero();
      for (int j = 0; j < 3; ++j) f += raster.bary[3 * p + j] * nm.vertex_features.row(nm.mesh.faces(face, j));
    } else if (K > 0) {
      f = nm.background_features.row(pick(rng));
    }
    for (int k = 0; k < D; ++k) f(k) += static_cast<float>(noise) * g(rng);
  }
  img.features.Normalize();
  return img;
}

}  // namespace dinemo::test
