#pragma once
// Scene generators shared by the render tests and the conformance test.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <algorithm>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"

namespace dinemo::test {

/// A random rotation (uniform quaternion).
inline Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized();
}

/// Unit icosphere subdivided `levels` times (closed, convex, CCW outward).
inline TriangleMesh<double> Icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0},  {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t},  {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::vector<Eigen::Vector3i> g;
    std::map<std::pair<int, int>, int> mid;
    const auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[static_cast<std::size_t>(a)] + v[static_cast<std::size_t>(b)]).normalized());
      const int id = static_cast<int>(v.size()) - 1;
      mid[key] = id;
      return id;
    };
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = g;
  }
  TriangleMesh<double> m;
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  m.faces.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  for (std::size_t i = 0; i < f.size(); ++i) m.faces.row(static_cast<Eigen::Index>(i)) = f[i].transpose();
  return m;
}

/// A grid of nx × ny cells on z = 0 spanning [x0, x1] × [y0, y1], two triangles per cell with
/// alternating diagonals, welded vertices.
inline TriangleMesh<double> GridPlane(int nx, int ny, double x0, double x1, double y0, double y1) {
  TriangleMesh<double> m;
  m.vertices.resize((nx + 1) * (ny + 1), 3);
  m.faces.resize(2 * nx * ny, 3);
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i)
      m.vertices.row(j * (nx + 1) + i) << x0 + (x1 - x0) * i / nx, y0 + (y1 - y0) * j / ny, 0.0;
  int f = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      if ((i + j) % 2) {
        m.faces.row(f++) << a, b, d;
        m.faces.row(f++) << a, d, c;
      } else {
        m.faces.row(f++) << a, b, c;
        m.faces.row(f++) << b, d, c;
      }
    }
  }
  return m;
}

/// A seeded PASCAL3D+-style viewpoint pose around the object origin: azimuth uniform, elevation in
/// [−20°, 50°], theta in [−20°, 20°], distance in [dmin, dmax].
inline Rigid3d RandomViewpointPose(std::mt19937& rng, double dmin, double dmax) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  constexpr double deg = std::numbers::pi / 180.0;
  Pascal3DViewpointd vp;
  vp.azimuth = 2 * std::numbers::pi * U(rng);
  vp.elevation = (-20.0 + 70.0 * U(rng)) * deg;
  vp.theta = (-20.0 + 40.0 * U(rng)) * deg;
  vp.distance = dmin + (dmax - dmin) * U(rng);
  return ViewpointToPose(vp);
}

}  // namespace dinemo::test
