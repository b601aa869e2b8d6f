#pragma once
/// \file
/// Visibility rasteriser: which face covers each pixel, at what camera depth, with which
/// perspective-correct barycentric weights; and per-vertex visibility.
///
/// Rules (docs/conventions.md, "Rasteriser"):
/// - Pixel (r, c) is sampled at its centre (c + 0.5, r + 0.5) (core/camera.hpp).
/// - Projected vertices are snapped to a fixed-point grid of 1/256 pixel (8 sub-pixel bits, round
///   to nearest even); edge functions are exact 64-bit integers.
/// - Top-left fill rule in image coordinates (y down): a sample exactly on an edge belongs to the
///   triangle when the edge is a left edge or a horizontal top edge. Two triangles sharing an edge
///   never both cover a pixel and never leave a gap between them.
/// - Coverage uses the snapped triangle; depth (1/z, affine in the image) and the perspective-
///   correct barycentrics use the unsnapped projected vertices, as GPUs do.
/// - Depth test "less" on camera-space z (compared as 1/z); ties keep the lower face index (faces
///   are drawn in index order and a tie does not replace).
/// - Triangles are clipped in camera space against z = near and a guard band of ±2^19 pixels (so
///   the fixed-point arithmetic cannot overflow), never dropped. Barycentrics always refer to the
///   face's three original vertices.
/// - Front face: counter-clockwise seen from outside in the object frame, i.e. its camera-frame
///   normal (b − a) × (c − a) points towards the camera. In (u, v) with v down it has a negative
///   signed area (u1 − u0)(v2 − v0) − (v1 − v0)(u2 − u0) < 0. Zero-area triangles cover nothing.
/// - Faces with a non-finite vertex are skipped.
///
/// Rasterize() (binned, multi-threaded, incremental edge functions) and its naive twin in the
/// tests (per triangle, per pixel of its box, direct evaluation) share the triangle setup and the
/// per-sample arithmetic of rasterizer.ipp and give bit-identical face-id, depth and barycentric
/// buffers.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/config.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

struct RasterOptions {
  /// Skip back faces (see the file comment for "front"). Off: both sides are drawn.
  bool cull_backfaces = false;
  /// Camera-space z of the near clipping plane (camera looks along +z); > 0.
  double near = 1e-3;
  /// Worker threads; 0 = hardware concurrency. Results do not depend on it.
  int num_threads = 1;
  /// Images with fewer pixels run on one thread whatever num_threads: waking the pool costs more
  /// than it saves on small frames (docs/benchmarks.md). 0 = always use num_threads.
  int min_parallel_pixels = 32768;
  /// Height in rows of the full-width bands the image is binned into (the unit of parallel work).
  int tile_size = 32;
  /// Resolve the perspective-correct barycentrics (RasterBuffers::bary). Off: only face ids and
  /// depths are resolved and `bary` is left empty, for callers that need coverage, masks or
  /// visibility only (the barycentrics are a large share of a frame's time: docs/benchmarks.md).
  bool barycentrics = true;

  void Check() const {
    DINEMO_CHECK(std::isfinite(near) && near > 0, "RasterOptions.near must be finite and > 0, got ",
                 near);
    DINEMO_CHECK(num_threads >= 0, "RasterOptions.num_threads must be >= 0, got ", num_threads);
    DINEMO_CHECK(min_parallel_pixels >= 0, "RasterOptions.min_parallel_pixels must be >= 0, got ",
                 min_parallel_pixels);
    DINEMO_CHECK(tile_size >= 1 && tile_size <= 4096,
                 "RasterOptions.tile_size must be in [1, 4096], got ", tile_size);
  }
};

namespace detail {

inline constexpr int kSubpixelBits = 8;
inline constexpr std::int64_t kSubpixel = std::int64_t{1} << kSubpixelBits;
/// Guard band (pixels, absolute coordinates): geometry beyond is clipped away in camera space.
inline constexpr double kGuardBand = 524288.0;  // 2^19
inline constexpr int kMaxImageSize = 32768;

/// One camera-space vertex after projection and snapping.
struct ProjectedVertex {
  double x = 0, y = 0, z = 0;    // camera frame
  std::int32_t X = 0, Y = 0;     // snapped image position, 1/256 px
  double inv_z = 0;              // 1 / z
  double u = 0, v = 0;           // unsnapped image position, px
  std::uint8_t simple = 0;       // finite, z >= near, inside the guard band: no clipping needed
  std::uint8_t finite = 0;
};

/// A triangle ready for sampling (a face, or one piece of a clipped face).
struct ScreenTriangle {
  std::int32_t X[3], Y[3];   // snapped vertices, 1/256 px
  double inv_z[3];           // 1 / camera z per vertex
  double u[3], v[3];         // unsnapped image positions, px (depth plane and barycentrics)
  std::int32_t face;         // mesh face index
  std::int32_t clip;         // index into RasterScratch::clip_bary, −1 when not clipped
  std::int32_t c0, c1, r0, r1;  // inclusive pixel box, clamped to the image; empty when c0 > c1
};

/// Barycentrics of a clipped triangle's three corners w.r.t. the original face's vertices.
struct ClipBary {
  double w[3][3];  // w[corner][original vertex]
};

/// Per-call working memory kept in RasterBuffers so repeated calls do not allocate.
struct RasterScratch {
  std::vector<ProjectedVertex> vertices;
  std::vector<ScreenTriangle> triangles;  // slot f for face f; clipped pieces after num_faces
  struct Chunk {
    std::vector<ScreenTriangle> clipped;
    std::vector<ClipBary> clip_bary;
    std::vector<std::vector<std::uint32_t>> bins;  // per band: triangle ids in face order
  };
  std::vector<Chunk> chunks;
  std::vector<ClipBary> clip_bary;
  std::vector<std::size_t> clip_offset;  // per chunk: first global clipped-piece index
};

}  // namespace detail

/// Per-pixel buffers, H×W row-major (pixel (r, c) at r·W + c). Reused across calls: Resize() does
/// not reallocate when the size is unchanged.
struct RasterBuffers {
  int width = 0, height = 0;
  std::vector<std::int32_t> face_id;  ///< H·W, −1 where empty
  std::vector<float> depth;           ///< H·W camera-space z, +inf where empty
  std::vector<float> bary;            ///< H·W·3 perspective-correct barycentrics w.r.t. the
                                      ///< face's three original vertices, 0 where empty;
                                      ///< empty when RasterOptions::barycentrics is off
  detail::RasterScratch scratch;      ///< working memory of Rasterize (not part of the result)

  void Resize(int w, int h, bool with_barycentrics = true) {
    DINEMO_CHECK(w > 0 && h > 0, "RasterBuffers::Resize: size must be positive, got ", w, "x", h);
    width = w;
    height = h;
    const auto n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    face_id.resize(n);
    depth.resize(n);
    if (with_barycentrics) {
      bary.resize(3 * n);
    } else {
      bary.clear();  // so that nothing interpolates with stale weights
    }
  }
  [[nodiscard]] std::size_t NumPixels() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
};


/// Rasterises `mesh` seen by `camera` at pose `T_cam_obj` into `out` (resized to the camera's
/// size). Binned into bands of options.tile_size rows and run on options.num_threads threads;
/// the result is independent of both. Scalar: float or double (instantiated in
/// dinemo::dinemo_static for both).
template <typename Scalar>
void Rasterize(const TriangleMesh<Scalar>& mesh, const Rigid3<Scalar>& T_cam_obj,
               const PinholeCamera<Scalar>& camera, const RasterOptions& options,
               RasterBuffers& out);

/// Rule (a): vertex i is visible when some face containing it wins at least one pixel.
/// `visible` gets N entries (1 visible, 0 not).
template <typename Scalar>
void VisibleVerticesByFaces(const RasterBuffers& raster, const TriangleMesh<Scalar>& mesh,
                            std::vector<std::uint8_t>& visible) {
  visible.assign(static_cast<std::size_t>(mesh.NumVertices()), 0);
  for (const std::int32_t f : raster.face_id) {
    if (f < 0) continue;
    DINEMO_CHECK(f < mesh.NumFaces(), "VisibleVerticesByFaces: raster face id ", f,
                 " is not a face of the mesh (", mesh.NumFaces(), " faces)");
    for (int k = 0; k < 3; ++k) visible[static_cast<std::size_t>(mesh.faces(f, k))] = 1;
  }
}

/// Rule (b): vertex i is visible when it lies in front of the near plane, projects inside the
/// image, and at its pixel (floor of the projection) either nothing was drawn or its camera depth
/// z_i satisfies z_i <= depth · (1 + rel_tol). `visible` gets N entries.
template <typename Scalar>
void VisibleVerticesByDepth(const RasterBuffers& raster, const TriangleMesh<Scalar>& mesh,
                            const Rigid3<Scalar>& T_cam_obj, const PinholeCamera<Scalar>& camera,
                            double rel_tol, std::vector<std::uint8_t>& visible,
                            double near = RasterOptions{}.near) {
  DINEMO_CHECK(raster.width == camera.width && raster.height == camera.height,
               "VisibleVerticesByDepth: raster is ", raster.width, "x", raster.height,
               " but the camera is ", camera.width, "x", camera.height);
  DINEMO_CHECK(std::isfinite(rel_tol) && rel_tol >= 0,
               "VisibleVerticesByDepth: rel_tol must be finite and >= 0, got ", rel_tol);
  visible.assign(static_cast<std::size_t>(mesh.NumVertices()), 0);
  const Eigen::Matrix<Scalar, 3, 3> R = T_cam_obj.RotationMatrix();
  const Eigen::Matrix<Scalar, 3, 1> t = T_cam_obj.translation();
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Matrix<double, 3, 1> p =
        (R * mesh.vertices.row(i).transpose() + t).template cast<double>();
    if (!(p.z() >= near)) continue;
    const double u = static_cast<double>(camera.fx) * p.x() / p.z() + static_cast<double>(camera.cx);
    const double v = static_cast<double>(camera.fy) * p.y() / p.z() + static_cast<double>(camera.cy);
    if (!(u >= 0 && v >= 0 && u < camera.width && v < camera.height)) continue;
    const std::size_t px = static_cast<std::size_t>(static_cast<int>(v)) *
                               static_cast<std::size_t>(camera.width) +
                           static_cast<std::size_t>(static_cast<int>(u));
    const double d = raster.depth[px];
    visible[static_cast<std::size_t>(i)] =
        (raster.face_id[px] < 0 || p.z() <= d * (1.0 + rel_tol)) ? 1 : 0;
  }
}

}  // namespace dinemo

#if defined(DINEMO_STATIC_LIBRARY)
namespace dinemo {
extern template void Rasterize<float>(const TriangleMesh<float>&, const Rigid3<float>&, const PinholeCamera<float>&,
                                      const RasterOptions&, RasterBuffers&);
extern template void Rasterize<double>(const TriangleMesh<double>&, const Rigid3<double>&,
                                       const PinholeCamera<double>&, const RasterOptions&, RasterBuffers&);
}  // namespace dinemo
#else
#include "dinemo/render/rasterizer.ipp"
#endif
