#pragma once
/// \file
/// Shading outputs for template views: silhouette mask, normal map, Lambertian shading with a
/// head light. (Per-vertex colours: Interpolate() in render/interpolate.hpp with an N×3 matrix.)
///
/// Shapes: per-pixel outputs are H·W (mask, shading) or H·W×3 (normals), row-major like
/// RasterBuffers; empty pixels get 0.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/render/interpolate.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

/// 255 where a face won the pixel, 0 elsewhere (H·W).
inline void SilhouetteMask(const RasterBuffers& raster, std::vector<std::uint8_t>& mask) {
  mask.resize(raster.NumPixels());
  for (std::size_t p = 0; p < raster.NumPixels(); ++p) mask[p] = raster.face_id[p] >= 0 ? 255 : 0;
}

struct ShadingOptions {
  /// Interpolate vertex normals (smooth) instead of using the face normal (flat).
  bool smooth = false;
  /// Two-sided lighting |n·l| (CAD meshes often have inconsistent winding); otherwise max(0, n·l).
  bool two_sided = true;
  /// Ambient term: intensity = ambient + (1 − ambient) · lambert.
  double ambient = 0.1;

  void Check() const {
    DINEMO_CHECK(std::isfinite(ambient) && ambient >= 0 && ambient <= 1,
                 "ShadingOptions.ambient must be in [0, 1], got ", ambient);
  }
};

/// Camera-frame unit normals per pixel, (H·W)×3 (flat face normals or smooth vertex normals).
template <typename Scalar>
void NormalMap(const RasterBuffers& raster, const TriangleMesh<Scalar>& mesh,
               const Rigid3<Scalar>& T_cam_obj, const ShadingOptions& options,
               RowMajorMatrixX<float>& normals) {
  options.Check();
  const Eigen::Matrix3d R = T_cam_obj.RotationMatrix().template cast<double>();
  const auto np = static_cast<Eigen::Index>(raster.NumPixels());
  normals.resize(np, 3);
  if (options.smooth) {
    const RowMajorMatrixX<double> vn = VertexNormals(mesh).template cast<double>() * R.transpose();
    RowMajorMatrixX<double> interp(np, 3);
    Interpolate(raster, mesh.faces, vn, interp);
    for (Eigen::Index p = 0; p < np; ++p) {
      const double len = interp.row(p).norm();
      if (len > 0) {
        normals.row(p) = (interp.row(p) / len).cast<float>();
      } else {
        normals.row(p).setZero();
      }
    }
    return;
  }
  const auto fn = mesh.FaceNormals();
  for (Eigen::Index p = 0; p < np; ++p) {
    const std::int32_t f = raster.face_id[static_cast<std::size_t>(p)];
    if (f < 0) {
      normals.row(p).setZero();
      continue;
    }
    DINEMO_CHECK(f < mesh.NumFaces(), "NormalMap: raster face id ", f, " is not a face");
    normals.row(p) = (R * fn.row(f).transpose().template cast<double>()).transpose().template cast<float>();
  }
}

/// Lambertian shading with a head light (a light at the camera centre): intensity per pixel in
/// [0, 1], ambient + (1 − ambient)·(n·l) with l the unit direction from the surface to the camera.
template <typename Scalar>
void LambertianHeadlight(const RasterBuffers& raster, const TriangleMesh<Scalar>& mesh,
                         const Rigid3<Scalar>& T_cam_obj, const PinholeCamera<Scalar>& camera,
                         const ShadingOptions& options, std::vector<float>& intensity) {
  RowMajorMatrixX<float> normals;
  NormalMap(raster, mesh, T_cam_obj, options, normals);
  DINEMO_CHECK(raster.width == camera.width && raster.height == camera.height,
               "LambertianHeadlight: raster and camera sizes differ");
  intensity.assign(raster.NumPixels(), 0.0f);
  for (int r = 0; r < raster.height; ++r) {
    for (int c = 0; c < raster.width; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * static_cast<std::size_t>(raster.width) +
                            static_cast<std::size_t>(c);
      if (raster.face_id[p] < 0) continue;
      const Eigen::Vector3d to_camera =
          -Eigen::Vector3d((c + 0.5 - static_cast<double>(camera.cx)) / static_cast<double>(camera.fx),
                           (r + 0.5 - static_cast<double>(camera.cy)) / static_cast<double>(camera.fy), 1.0)
               .normalized();
      const double nl = normals.row(static_cast<Eigen::Index>(p)).template cast<double>().dot(to_camera.transpose());
      const double lambert = options.two_sided ? std::abs(nl) : std::max(0.0, nl);
      intensity[p] = static_cast<float>(options.ambient + (1.0 - options.ambient) * lambert);
    }
  }
}

}  // namespace dinemo
