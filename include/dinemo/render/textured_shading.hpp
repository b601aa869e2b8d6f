#pragma once
/// \file
/// Rendering a TexturedMesh (core/textured_mesh.hpp) as the template views of pseudo-labelling
/// see it: the glTF base colour of every visible surface point, head-light Lambert shading,
/// gamma-encoded 8-bit RGB on a uniform background. Any category's CAD model renders this way;
/// nothing here knows which category it is.
///
/// Shapes: images are H·W pixels, row-major like RasterBuffers; `rgb` outputs are H·W·3 bytes.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

/// Linear intensity → 8-bit value with gamma 2.2 (what the renderings and SynthCars' images use).
[[nodiscard]] inline std::uint8_t EncodeGamma(double linear) {
  const double v = std::pow(std::clamp(linear, 0.0, 1.0), 1.0 / 2.2);
  return static_cast<std::uint8_t>(std::lround(255.0 * v));
}

/// Evaluates the base colour of a TexturedMesh's surface: material factor × interpolated vertex
/// colour × texture, the texture sampled bilinearly in linear light with glTF's default sampler
/// (repeat wrapping, texel centres at half-integers).
class SurfaceColourSampler {
 public:
  explicit SurfaceColourSampler(const TexturedMesh& mesh) : mesh_(&mesh) {
    mesh.Check("SurfaceColourSampler mesh");
    std::array<float, 256> lut{};
    for (int v = 0; v < 256; ++v) lut[static_cast<std::size_t>(v)] = SrgbToLinear(static_cast<std::uint8_t>(v));
    linear_.resize(mesh.textures.size());
    for (std::size_t t = 0; t < mesh.textures.size(); ++t) {
      linear_[t].resize(mesh.textures[t].rgb.size());
      for (std::size_t i = 0; i < linear_[t].size(); ++i) linear_[t][i] = lut[mesh.textures[t].rgb[i]];
    }
  }

  /// Linear RGB of face `f` at barycentric coordinates `b` (b0 + b1 + b2 = 1).
  [[nodiscard]] Eigen::Vector3d operator()(Eigen::Index f, const std::array<double, 3>& b) const {
    const TexturedMesh& m = *mesh_;
    Eigen::Vector3d colour = Eigen::Vector3d::Ones();
    if (m.vertex_colours.rows() > 0) {
      colour.setZero();
      for (int k = 0; k < 3; ++k)
        colour += b[static_cast<std::size_t>(k)] * m.vertex_colours.row(m.mesh.faces(f, k)).transpose().cast<double>();
    }
    if (m.materials.empty()) return colour;
    const SurfaceMaterial& mat =
        m.materials[m.face_material.empty() ? 0 : static_cast<std::size_t>(m.face_material[static_cast<std::size_t>(f)])];
    colour = colour.cwiseProduct(mat.base_colour.cast<double>());
    if (mat.texture >= 0) {
      double u = 0, v = 0;
      for (int k = 0; k < 3; ++k) {
        u += b[static_cast<std::size_t>(k)] * m.corner_uv(3 * f + k, 0);
        v += b[static_cast<std::size_t>(k)] * m.corner_uv(3 * f + k, 1);
      }
      colour = colour.cwiseProduct(SampleTexture(static_cast<std::size_t>(mat.texture), u, v));
    }
    return colour;
  }

 private:
  [[nodiscard]] Eigen::Vector3d SampleTexture(std::size_t t, double u, double v) const {
    const Texture& tex = mesh_->textures[t];
    const std::vector<float>& px = linear_[t];
    const double x = u * tex.width - 0.5, y = v * tex.height - 0.5;
    const double fx = std::floor(x), fy = std::floor(y);
    const double ax = x - fx, ay = y - fy;
    const auto wrap = [](double i, int n) {
      const auto k = static_cast<long long>(i) % n;
      return static_cast<std::size_t>(k < 0 ? k + n : k);
    };
    const std::size_t x0 = wrap(fx, tex.width), x1 = wrap(fx + 1, tex.width);
    const std::size_t y0 = wrap(fy, tex.height), y1 = wrap(fy + 1, tex.height);
    const auto at = [&](std::size_t r, std::size_t c) {
      const float* p = px.data() + 3 * (r * static_cast<std::size_t>(tex.width) + c);
      return Eigen::Vector3d(p[0], p[1], p[2]);
    };
    return (1 - ay) * ((1 - ax) * at(y0, x0) + ax * at(y0, x1)) + ay * ((1 - ax) * at(y1, x0) + ax * at(y1, x1));
  }

  const TexturedMesh* mesh_;
  std::vector<std::vector<float>> linear_;  ///< per texture, H·W·3 linear values
};

/// Shades `mesh` into `image` (H·W linear RGB, the background already there): base colour ×
/// (ambient + (1 − ambient)·|n·ray|), n the face normal (two-sided: CAD winding is often
/// inconsistent). `raster` receives the mesh's rasterisation.
inline void ShadeTexturedMesh(const TexturedMesh& mesh, const SurfaceColourSampler& colour,
                              const Rigid3d& T_cam_obj, const PinholeCamerad& camera, double ambient,
                              RasterBuffers& raster, std::vector<Eigen::Vector3d>& image) {
  DINEMO_CHECK(image.size() == static_cast<std::size_t>(camera.width) * camera.height, "ShadeTexturedMesh: image has ",
               image.size(), " pixels for a ", camera.width, "x", camera.height, " camera");
  DINEMO_CHECK(std::isfinite(ambient) && ambient >= 0 && ambient <= 1,
               "ShadeTexturedMesh: ambient must be in [0, 1], got ", ambient);
  Rasterize(mesh.mesh, T_cam_obj, camera, RasterOptions{}, raster);
  const Eigen::Matrix3d R = T_cam_obj.RotationMatrix();
  const auto normals = mesh.mesh.FaceNormals();
  for (int r = 0; r < camera.height; ++r) {
    for (int c = 0; c < camera.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * camera.width + c;
      const std::int32_t f = raster.face_id[p];
      if (f < 0) continue;
      const Eigen::Vector3d col = colour(f, {raster.bary[3 * p], raster.bary[3 * p + 1], raster.bary[3 * p + 2]});
      const Eigen::Vector3d ray = camera.Unproject({c + 0.5, r + 0.5}).normalized();
      const double lambert = std::abs((R * normals.row(f).transpose()).dot(ray));
      image[p] = col * (ambient + (1 - ambient) * lambert);
    }
  }
}

struct TexturedRenderOptions {
  double ambient = 0.35;     ///< shading: ambient + (1 − ambient)·|n·ray|
  double background = 0.35;  ///< linear grey level of the empty pixels

  void Check() const {
    DINEMO_CHECK(std::isfinite(ambient) && ambient >= 0 && ambient <= 1,
                 "TexturedRenderOptions.ambient must be in [0, 1], got ", ambient);
    DINEMO_CHECK(std::isfinite(background) && background >= 0 && background <= 1,
                 "TexturedRenderOptions.background must be in [0, 1], got ", background);
  }
};

/// Renders one reference mesh of the category on a uniform background: a TemplateRenderer
/// (train/pseudo_labels.hpp). The mesh must outlive the renderer.
class TexturedMeshRenderer {
 public:
  explicit TexturedMeshRenderer(const TexturedMesh& mesh, TexturedRenderOptions options = {})
      : mesh_(&mesh), colour_(mesh), options_(options) {
    options_.Check();
  }

  /// `rgb` receives camera.height·camera.width·3 gamma-encoded bytes.
  void operator()(const Rigid3d& T_cam_obj, const PinholeCamerad& camera, std::vector<std::uint8_t>& rgb) {
    image_.assign(static_cast<std::size_t>(camera.width) * camera.height, Eigen::Vector3d::Constant(options_.background));
    ShadeTexturedMesh(*mesh_, colour_, T_cam_obj, camera, options_.ambient, raster_, image_);
    rgb.resize(3 * image_.size());
    for (std::size_t p = 0; p < image_.size(); ++p)
      for (int k = 0; k < 3; ++k) rgb[3 * p + static_cast<std::size_t>(k)] = EncodeGamma(image_[p][k]);
  }

 private:
  const TexturedMesh* mesh_;
  SurfaceColourSampler colour_;
  TexturedRenderOptions options_;
  RasterBuffers raster_;
  std::vector<Eigen::Vector3d> image_;
};

}  // namespace dinemo
