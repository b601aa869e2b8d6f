#pragma once
/// \file
/// Drawing on RGB images for reports: lines, dots, projected mesh wireframes and object axes.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

using Colour = std::array<std::uint8_t, 3>;

/// An H×W×3 RGB image to draw on (row-major, interleaved).
struct Canvas {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;

  Canvas(int w, int h, std::vector<std::uint8_t> pixels) : width(w), height(h), rgb(std::move(pixels)) {
    DINEMO_CHECK(rgb.size() == static_cast<std::size_t>(w) * h * 3, "Canvas: ", rgb.size(), " bytes for ", w, "x",
                 h, " RGB");
  }
  void Set(int x, int y, const Colour& c, float alpha = 1.0f) {
    if (x < 0 || y < 0 || x >= width || y >= height) return;
    std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * width + x) * 3];
    for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::lround(alpha * c[k] + (1 - alpha) * p[k]));
  }
  /// Line between continuous pixel coordinates (pixel centres at +0.5), DDA sampling.
  void Line(Eigen::Vector2d a, Eigen::Vector2d b, const Colour& c, float alpha = 1.0f) {
    if (!a.allFinite() || !b.allFinite()) return;
    // Clip to a generous box so far-away endpoints cannot make the loop huge.
    const double lim = 4.0 * std::max(width, height);
    if ((a.cwiseAbs().array() > lim).any() || (b.cwiseAbs().array() > lim).any()) return;
    const int n = static_cast<int>(std::ceil((b - a).cwiseAbs().maxCoeff())) + 1;
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(i) / n);
      Set(static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())), c, alpha);
    }
  }
  void Dot(Eigen::Vector2d p, int radius, const Colour& c) {
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dx = -radius; dx <= radius; ++dx)
        if (dx * dx + dy * dy <= radius * radius)
          Set(static_cast<int>(std::floor(p.x())) + dx, static_cast<int>(std::floor(p.y())) + dy, c);
  }
};

/// Draws the edges of the faces of `mesh` at T_cam_obj whose three vertices are in front of the
/// camera; `face_visible` (F entries, optional) limits it to the faces that won pixels.
inline void DrawWireframe(Canvas& canvas, const TriangleMesh<double>& mesh, const Rigid3d& T_cam_obj,
                          const PinholeCamerad& camera, const Colour& colour, float alpha = 0.6f,
                          const std::vector<std::uint8_t>* face_visible = nullptr) {
  std::vector<Eigen::Vector2d> uv(static_cast<std::size_t>(mesh.NumVertices()));
  std::vector<std::uint8_t> front(uv.size());
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector3d p = T_cam_obj * mesh.Vertex(i);
    front[static_cast<std::size_t>(i)] = p.z() > 1e-3;
    uv[static_cast<std::size_t>(i)] = camera.Project(p);
  }
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    if (face_visible && !(*face_visible)[static_cast<std::size_t>(f)]) continue;
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(mesh.faces(f, k)), b = static_cast<std::size_t>(mesh.faces(f, (k + 1) % 3));
      if (front[a] && front[b]) canvas.Line(uv[a], uv[b], colour, alpha);
    }
  }
}

/// Draws the object frame's axes (x red, y green, z blue, length `length` in object units) from
/// the object origin; `dim` < 1 darkens the colours (e.g. for the true pose next to an estimate).
inline void DrawAxes(Canvas& canvas, const Rigid3d& T_cam_obj, const PinholeCamerad& camera, double length,
                     double dim = 1.0) {
  const Eigen::Vector3d o = T_cam_obj * Eigen::Vector3d::Zero();
  if (o.z() <= 1e-3) return;
  const std::array<Colour, 3> colours{Colour{230, 40, 40}, Colour{40, 200, 40}, Colour{60, 90, 250}};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d e = T_cam_obj * (length * Eigen::Vector3d::Unit(k));
    if (e.z() <= 1e-3) continue;
    Colour c = colours[static_cast<std::size_t>(k)];
    for (auto& v : c) v = static_cast<std::uint8_t>(v * dim);
    const Eigen::Vector2d a = camera.Project(o), b = camera.Project(e);
    for (int t = -1; t <= 1; ++t) canvas.Line(a + Eigen::Vector2d(t * 0.5, 0), b + Eigen::Vector2d(t * 0.5, 0), c);
  }
}

}  // namespace dinemo
