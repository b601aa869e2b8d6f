#pragma once
// Test fixtures shared by the pseudo-label and trainer tests: a vertex-colour renderer and
// colour patterns on NeMo's car cuboid.

#include <algorithm>
#include <cmath>
#include <numbers>
#include <cstdint>
#include <vector>

#include "dinemo/core.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo::test {
inline constexpr double kPi = std::numbers::pi;

// Renders a mesh with per-vertex colours (N×3 in [0, 255]) on a grey background by
// barycentric interpolation of the rasterised faces.
struct ColourRenderer {
  const dinemo::TriangleMesh<double>& mesh;
  Eigen::MatrixXd colours;
  void operator()(const dinemo::Rigid3d& T, const dinemo::PinholeCamerad& cam, std::vector<std::uint8_t>& rgb) {
    dinemo::RasterBuffers raster;
    dinemo::Rasterize(mesh, T, cam, dinemo::RasterOptions{}, raster);
    rgb.assign(static_cast<std::size_t>(cam.width) * cam.height * 3, 96);
    for (std::size_t p = 0; p < raster.NumPixels(); ++p) {
      const int f = raster.face_id[p];
      if (f < 0) continue;
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) c += raster.bary[3 * p + k] * colours.row(mesh.faces(f, k)).transpose();
      for (int k = 0; k < 3; ++k) rgb[3 * p + k] = static_cast<std::uint8_t>(std::clamp(c[k], 0.0, 255.0));
    }
  }
};

// A pattern with distinct front/back/top, and a left/right half that is either distinct or a
// mirror copy (`symmetric`): colour as a function of (|x| or x, y, z) with stripes for gradients.
inline Eigen::MatrixXd PatternColours(const dinemo::TriangleMesh<double>& mesh, bool symmetric) {
  Eigen::MatrixXd c(mesh.NumVertices(), 3);
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector3d p = mesh.Vertex(i);
    const double x = symmetric ? std::abs(p.x()) : p.x();
    c(i, 0) = 128 + 120 * std::sin(14 * p.y() + 3 * x);
    c(i, 1) = 128 + 120 * std::cos(9 * p.z() - 11 * x);
    c(i, 2) = 128 + 120 * std::sin(6 * (p.y() + p.z()) + (symmetric ? 0.0 : 8 * p.x()));
  }
  return c;
}

struct Setup {
  dinemo::TriangleMesh<double> mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  dinemo::PinholeCamerad cam{3000.0, 3000.0, 336.0, 128.0, 672, 256};  // NeMo's car crop
};

// A rendering of the colour pattern at T: its features (stride 8) and its silhouette at feature
// resolution as the mask.
struct RenderedView {
  dinemo::FeatureMap<float> features;
  std::vector<std::uint8_t> mask;
};
inline RenderedView RenderView(const Setup& s, ColourRenderer& render, dinemo::ClassicalExtractor& extractor,
                               const dinemo::Rigid3d& T) {
  std::vector<std::uint8_t> rgb;
  render(T, s.cam, rgb);
  RenderedView out{extractor.Extract(dinemo::ImageViewU8{rgb, s.cam.height, s.cam.width}), {}};
  dinemo::RasterBuffers raster;
  dinemo::Rasterize(s.mesh, T, s.cam.FeatureMap(8), dinemo::RasterOptions{}, raster);
  out.mask.resize(raster.NumPixels());
  for (std::size_t p = 0; p < out.mask.size(); ++p) out.mask[p] = raster.face_id[p] >= 0;
  return out;
}

}  // namespace dinemo::test
