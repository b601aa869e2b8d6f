#pragma once
/// \file
/// Rendering a SynthCars car: its vertex colours as a TexturedMesh, shaded by
/// render/textured_shading.hpp (head-light Lambert, gamma-encoded 8-bit output). The reference car
/// that stands in for a CAD model is written as a glTF file next to a SynthCars dataset and read
/// back like any other category's reference mesh.

#include <Eigen/Core>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/render/textured_shading.hpp"
#include "dinemo/synth/car_model.hpp"
#include "dinemo/synth/part_mesh.hpp"

namespace dinemo::synth {

/// Shades the car into `image` (H·W linear RGB, the background already there): ShadeTexturedMesh
/// of ToTexturedMesh(car). `raster` receives the car's rasterisation.
inline void ShadeCar(const CarModel& car, const Rigid3d& T_cam_obj, const PinholeCamerad& camera,
                     double ambient, RasterBuffers& raster, std::vector<Eigen::Vector3d>& image) {
  const TexturedMesh mesh = ToTexturedMesh(car);
  ShadeTexturedMesh(mesh, SurfaceColourSampler(mesh), T_cam_obj, camera, ambient, raster, image);
}

}  // namespace dinemo::synth
