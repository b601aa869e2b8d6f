#pragma once
/// \file
/// NeMo's category template: an axis-aligned box whose six faces are independent regular grids.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

/// An axis-aligned box in the CAD frame.
struct Box3 {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();

  [[nodiscard]] Eigen::Vector3d Size() const { return max - min; }
  [[nodiscard]] double SurfaceArea() const {
    const Eigen::Vector3d s = Size();
    return 2.0 * (s.x() * s.y() + s.x() * s.z() + s.y() * s.z());
  }
  void Check(std::string_view source = "box") const {
    DINEMO_CHECK(min.allFinite() && max.allFinite(), source, ": box corners are not finite");
    DINEMO_CHECK((max.array() > min.array()).all(), source,
                 ": box must have positive extent on every axis, got min (", min.transpose(),
                 ") max (", max.transpose(), ")");
  }
};

/// Grid resolution per axis for a target vertex count (docs/method.md §3):
/// edge = sqrt(A / target), n = int(len / edge + 1).
[[nodiscard]] inline Eigen::Vector3i CuboidGridSize(const Box3& box, int target_vertices = 1000) {
  box.Check("CuboidGridSize");
  DINEMO_CHECK(target_vertices > 0, "CuboidGridSize: target vertex count must be positive, got ",
               target_vertices);
  const double area = box.SurfaceArea();
  DINEMO_CHECK(std::isfinite(area), "CuboidGridSize: the box's surface area overflows (size ",
               box.Size().transpose(), ")");
  const double edge = std::sqrt(area / target_vertices);
  // A needle-thin box gets far more vertices than asked (no axis has fewer than 2): bounded, so
  // that a degenerate box is an error rather than an allocation of gigabytes.
  Eigen::Vector3d nd;
  for (int k = 0; k < 3; ++k) nd[k] = std::max(2.0, std::floor(box.Size()[k] / edge + 1.0));
  const double vertices = 2.0 * (nd.x() * nd.y() + nd.x() * nd.z() + nd.y() * nd.z());
  const double max_vertices = 16.0 * target_vertices + 1024.0;
  DINEMO_CHECK(vertices <= max_vertices, "CuboidGridSize: the box (size ", box.Size().transpose(), ") is too thin for ",
               target_vertices, " vertices: its grid would have ", vertices, " vertices, more than ", max_vertices);
  return nd.cast<int>();
}

/// The per-axis box covering `coverage` of all vertex coordinates: the [(1−c)/2, (1+c)/2]
/// quantiles of each coordinate, pooled over all meshes (NeMo's "99% box" for c = 0.99).
/// Quantiles use linear interpolation between order statistics (numpy's default).
template <typename Scalar>
[[nodiscard]] Box3 CoverageBox(const std::vector<TriangleMesh<Scalar>>& meshes,
                               double coverage = 0.99) {
  DINEMO_CHECK(coverage > 0.0 && coverage <= 1.0, "CoverageBox: coverage must be in (0, 1], got ",
               coverage);
  Box3 box;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> c;
    for (const auto& m : meshes)
      for (Eigen::Index i = 0; i < m.NumVertices(); ++i) c.push_back(static_cast<double>(m.vertices(i, k)));
    DINEMO_CHECK(!c.empty(), "CoverageBox: no vertices");
    std::sort(c.begin(), c.end());
    const auto quantile = [&](double q) {
      const double pos = q * static_cast<double>(c.size() - 1);
      const auto lo = static_cast<std::size_t>(std::floor(pos));
      const std::size_t hi = std::min(lo + 1, c.size() - 1);
      return c[lo] + (pos - static_cast<double>(lo)) * (c[hi] - c[lo]);
    };
    box.min[k] = quantile(0.5 * (1.0 - coverage));
    box.max[k] = quantile(0.5 * (1.0 + coverage));
  }
  return box;
}

/// Builds the cuboid: six independent regular grids (edge vertices duplicated, not welded),
/// two triangles per cell, V = 2(nx ny + nx nz + ny nz), F = 4[(nx−1)(ny−1) + (nx−1)(nz−1) + (ny−1)(nz−1)].
///
/// Vertex order is NeMo's: faces z = min, z = max (x fastest, then y), y = min, y = max (x, then z),
/// x = min, x = max (y, then z). Unlike NeMo's files, every triangle is counter-clockwise seen
/// from outside the box, so back-face culling and outward normals work.
template <typename Scalar = double>
[[nodiscard]] TriangleMesh<Scalar> BuildCuboidTemplate(const Box3& box, const Eigen::Vector3i& n) {
  box.Check("BuildCuboidTemplate");
  DINEMO_CHECK((n.array() >= 2).all(), "BuildCuboidTemplate: need at least 2 grid points per axis");
  TriangleMesh<Scalar> mesh;
  const Eigen::Index nv = 2 * (n.x() * n.y() + n.x() * n.z() + n.y() * n.z());
  const Eigen::Index nf =
      4 * ((n.x() - 1) * (n.y() - 1) + (n.x() - 1) * (n.z() - 1) + (n.y() - 1) * (n.z() - 1));
  mesh.vertices.resize(nv, 3);
  mesh.faces.resize(nf, 3);
  Eigen::Index v = 0, f = 0;
  const auto lin = [&](int axis, int i) {
    return box.min[axis] + (box.max[axis] - box.min[axis]) * i / (n[axis] - 1);
  };
  // One face: grid over axes (a fastest, b slow) at axis c fixed to min (side 0) or max (side 1).
  const auto add_face = [&](int a, int b, int c, int side) {
    const auto base = static_cast<std::int32_t>(v);
    for (int j = 0; j < n[b]; ++j) {
      for (int i = 0; i < n[a]; ++i, ++v) {
        Eigen::Vector3d p;
        p[a] = lin(a, i);
        p[b] = lin(b, j);
        p[c] = side ? box.max[c] : box.min[c];
        mesh.vertices.row(v) = p.cast<Scalar>().transpose();
      }
    }
    // (e_a × e_b) points along +c when (a, b, c) is a cyclic permutation of (x, y, z).
    const bool cyclic = (b == (a + 1) % 3);
    const bool flip = (cyclic == (side == 0));  // outward is −c on the min side
    for (int j = 0; j + 1 < n[b]; ++j) {
      for (int i = 0; i + 1 < n[a]; ++i) {
        const std::int32_t p00 = base + j * n[a] + i, p10 = p00 + 1, p01 = p00 + n[a],
                           p11 = p01 + 1;
        if (!flip) {
          mesh.faces.row(f++) << p00, p10, p11;
          mesh.faces.row(f++) << p00, p11, p01;
        } else {
          mesh.faces.row(f++) << p00, p11, p10;
          mesh.faces.row(f++) << p00, p01, p11;
        }
      }
    }
  };
  add_face(0, 1, 2, 0);
  add_face(0, 1, 2, 1);
  add_face(0, 2, 1, 0);
  add_face(0, 2, 1, 1);
  add_face(1, 2, 0, 0);
  add_face(1, 2, 0, 1);
  return mesh;
}

/// The cuboid for a target vertex count (default NeMo's 1000).
template <typename Scalar = double>
[[nodiscard]] TriangleMesh<Scalar> BuildCuboidTemplate(const Box3& box, int target_vertices = 1000) {
  return BuildCuboidTemplate<Scalar>(box, CuboidGridSize(box, target_vertices));
}

/// NeMo's car box (docs/method.md §3; the car cuboid of tests/data/nemo-cuboids), CAD frame:
/// x = width, y = length, z = up.
[[nodiscard]] inline Box3 CarBox() {
  return {Eigen::Vector3d(-0.18409, -0.4408, -0.16812), Eigen::Vector3d(0.18409, 0.43363, 0.12016)};
}

}  // namespace dinemo
