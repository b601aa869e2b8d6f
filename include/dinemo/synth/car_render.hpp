#pragma once
/// \file
/// Rendering a SynthCars car: vertex colours interpolated by the rasteriser, head-light Lambert
/// shading, gamma-encoded 8-bit output. Also the renderer of template views for pseudo-labelling
/// (the reference car on a plain background stands in for the category's CAD model).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/synth/car_model.hpp"

namespace dinemo::synth {

/// Linear intensity → 8-bit sRGB-like value (gamma 2.2).
[[nodiscard]] inline std::uint8_t EncodeGamma(double linear) {
  const double v = std::pow(std::clamp(linear, 0.0, 1.0), 1.0 / 2.2);
  return static_cast<std::uint8_t>(std::lround(255.0 * v));
}

/// Shades the car into `image` (H·W linear RGB, the background already there): colour ×
/// (ambient + (1 − ambient)·|n·ray|). `raster` receives the car's rasterisation.
inline void ShadeCar(const CarModel& car, const Rigid3d& T_cam_obj, const PinholeCamerad& camera,
                     double ambient, RasterBuffers& raster, std::vector<Eigen::Vector3d>& image) {
  DINEMO_CHECK(image.size() == static_cast<std::size_t>(camera.width) * camera.height,
               "ShadeCar: image has ", image.size(), " pixels for a ", camera.width, "x", camera.height, " camera");
  Rasterize(car.mesh, T_cam_obj, camera, RasterOptions{}, raster);
  const Eigen::Matrix3d R = T_cam_obj.RotationMatrix();
  const auto normals = car.mesh.FaceNormals();
  for (int r = 0; r < camera.height; ++r) {
    for (int c = 0; c < camera.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * camera.width + c;
      const std::int32_t f = raster.face_id[p];
      if (f < 0) continue;
      Eigen::Vector3d col = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k)
        col += raster.bary[3 * p + static_cast<std::size_t>(k)] *
               car.colours.row(car.mesh.faces(f, k)).transpose().cast<double>();
      const Eigen::Vector3d ray = camera.Unproject({c + 0.5, r + 0.5}).normalized();
      const double lambert = std::abs((R * normals.row(f).transpose()).dot(ray));
      image[p] = col * (ambient + (1 - ambient) * lambert);
    }
  }
}

/// TemplateRenderer (train/pseudo_labels.hpp) of a car on a uniform background.
class CarTemplateRenderer {
 public:
  explicit CarTemplateRenderer(const CarModel& car, double ambient = 0.35, double background = 0.35)
      : car_(&car), ambient_(ambient), background_(background) {}

  void operator()(const Rigid3d& T_cam_obj, const PinholeCamerad& camera, std::vector<std::uint8_t>& rgb) {
    image_.assign(static_cast<std::size_t>(camera.width) * camera.height, Eigen::Vector3d::Constant(background_));
    ShadeCar(*car_, T_cam_obj, camera, ambient_, raster_, image_);
    rgb.resize(3 * image_.size());
    for (std::size_t p = 0; p < image_.size(); ++p)
      for (int k = 0; k < 3; ++k) rgb[3 * p + static_cast<std::size_t>(k)] = EncodeGamma(image_[p][k]);
  }

 private:
  const CarModel* car_;
  double ambient_, background_;  ///< background: linear grey level
  RasterBuffers raster_;
  std::vector<Eigen::Vector3d> image_;
};

}  // namespace dinemo::synth
