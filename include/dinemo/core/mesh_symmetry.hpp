#pragma once
/// \file
/// Vertex correspondences of a mesh under a reflection about its bounding-box centre: the
/// left/right mirror and the front/back half turn of a category template (PASCAL3D+ CAD frame,
/// x = width, y = length, z = up).

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

/// The partner of every vertex under the reflection p ↦ c + flip ⊙ (p − c) about the bounding-box
/// centre c (flip = (−1, 1, 1): LR; (−1, −1, 1): FB): the vertex closest to the reflected
/// position; among vertices at that distance (to 1e-9 of the box diagonal: a cuboid's copies of
/// an edge or corner vertex, one per side), the one whose normal best matches the reflected
/// normal up to sign. Position decides first because template files (NeMo's cuboids among them)
/// wind their triangles inconsistently, which leaves their vertex normals meaningless.
/// `max_mismatch` (if given) gets the largest position distance.
template <typename Scalar>
[[nodiscard]] std::vector<std::int32_t> MirrorPartners(const TriangleMesh<Scalar>& mesh, const Eigen::Vector3d& flip,
                                                       double* max_mismatch = nullptr) {
  const Eigen::Index n = mesh.NumVertices();
  const auto [lo, hi] = mesh.BoundingBox();
  const Eigen::Vector3d centre = (0.5 * (lo + hi)).template cast<double>();
  const Eigen::MatrixX3d normals = VertexNormals(mesh).template cast<double>();
  const Eigen::MatrixX3d pos = mesh.vertices.template cast<double>();
  const double tie = 1e-9 * (hi - lo).template cast<double>().norm();
  std::vector<std::int32_t> out(static_cast<std::size_t>(n));
  std::vector<double> dist(static_cast<std::size_t>(n));
  double worst = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = centre + flip.cwiseProduct(pos.row(i).transpose() - centre);
    const Eigen::Vector3d q = flip.cwiseProduct(normals.row(i).transpose());
    double nearest = std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < n; ++j) {
      dist[static_cast<std::size_t>(j)] = (pos.row(j).transpose() - p).norm();
      nearest = std::min(nearest, dist[static_cast<std::size_t>(j)]);
    }
    double best = std::numeric_limits<double>::infinity();
    std::int32_t arg = -1;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (dist[static_cast<std::size_t>(j)] > nearest + tie) continue;
      const Eigen::Vector3d nj = normals.row(j).transpose();
      const double d = std::min((nj - q).squaredNorm(), (nj + q).squaredNorm());
      if (d < best) {
        best = d;
        arg = static_cast<std::int32_t>(j);
      }
    }
    out[static_cast<std::size_t>(i)] = arg;
    worst = std::max(worst, nearest);
  }
  if (max_mismatch) *max_mismatch = worst;
  return out;
}

}  // namespace dinemo
