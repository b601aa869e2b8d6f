#pragma once
/// \file
/// Barycentric interpolation of per-vertex attributes into a rasterised image, and its transpose.
///
/// Shapes: attrs N×D (row i belongs to vertex i), out (H·W)×D row-major (pixel (r, c) is row
/// r·W + c), zero rows where the raster is empty. Interpolate is linear in attrs; InterpolateTranspose
/// is its exact adjoint (<Interpolate(A), G> = <A, InterpolateTranspose(G)>), used to scatter a
/// per-pixel gradient back to the vertex attributes with the face assignment held fixed.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <type_traits>

#include "dinemo/core/error.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/core/thread_pool.hpp"

namespace dinemo {

template <typename T>
using RowMajorMatrixX = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Face index matrix, F×3 (the same type as TriangleMesh<S>::Faces for every S).
using FaceMatrix = TriangleMesh<double>::Faces;

namespace detail {
inline void CheckInterpolationShapes(const RasterBuffers& raster, const FaceMatrix& faces,
                                     Eigen::Index n_attr_rows, Eigen::Index n_out_rows,
                                     const char* who) {
  DINEMO_CHECK(!raster.bary.empty() || raster.NumPixels() == 0, who,
               ": the raster has no barycentrics (rasterised with RasterOptions::barycentrics off)");
  DINEMO_CHECK(raster.face_id.size() == raster.NumPixels() &&
                   raster.bary.size() == 3 * raster.NumPixels(),
               who, ": raster buffers are not sized ", raster.width, "x", raster.height);
  DINEMO_CHECK(static_cast<std::size_t>(n_out_rows) == raster.NumPixels(), who,
               ": per-pixel matrix has ", n_out_rows, " rows, expected H*W = ", raster.NumPixels());
  const std::int32_t max_id =
      raster.face_id.empty() ? -1 : *std::max_element(raster.face_id.begin(), raster.face_id.end());
  DINEMO_CHECK(max_id < faces.rows(), who, ": raster face id ", max_id, " is not a face (",
               faces.rows(), " faces)");
  if (faces.size() > 0) {
    DINEMO_CHECK(faces.minCoeff() >= 0 && faces.maxCoeff() < n_attr_rows, who,
                 ": face indices exceed the ", n_attr_rows, " attribute rows");
  }
}
}  // namespace detail

/// out(p, :) = Σ_k bary(p, k) · attrs(faces(f_p, k), :) for covered pixels p, 0 elsewhere.
/// `num_threads` as in RasterOptions (0 = hardware concurrency).
template <class Derived>
void Interpolate(const RasterBuffers& raster, const FaceMatrix& faces,
                 const Eigen::MatrixBase<Derived>& attrs,
                 Eigen::Ref<RowMajorMatrixX<typename Derived::Scalar>> out, int num_threads = 1) {
  using T = typename Derived::Scalar;
  static_assert(std::is_floating_point_v<T>, "Interpolate: attributes must be float or double");
  detail::CheckInterpolationShapes(raster, faces, attrs.rows(), out.rows(), "Interpolate");
  DINEMO_CHECK(out.cols() == attrs.cols(), "Interpolate: output has ", out.cols(),
               " columns, attributes have ", attrs.cols());
  // Row-major contiguous view of the attributes (a copy only when the caller's layout differs).
  const Eigen::Ref<const RowMajorMatrixX<T>> A(attrs.derived());
  const Eigen::Index D = A.cols();
  const auto np = static_cast<Eigen::Index>(raster.NumPixels());
  const int tasks = static_cast<int>(std::min<Eigen::Index>(64, np / 256 + 1));
  detail::ThreadPool::Instance().Run(tasks, num_threads, [&](int task) {
    const Eigen::Index p0 = np * task / tasks, p1 = np * (task + 1) / tasks;
    for (Eigen::Index p = p0; p < p1; ++p) {
      T* o = out.data() + p * out.outerStride();
      const std::int32_t f = raster.face_id[static_cast<std::size_t>(p)];
      if (f < 0) {
        std::fill(o, o + D, T(0));
        continue;
      }
      const float* b = &raster.bary[3 * static_cast<std::size_t>(p)];
      const T b0 = static_cast<T>(b[0]), b1 = static_cast<T>(b[1]), b2 = static_cast<T>(b[2]);
      const T* a0 = A.data() + faces(f, 0) * A.outerStride();
      const T* a1 = A.data() + faces(f, 1) * A.outerStride();
      const T* a2 = A.data() + faces(f, 2) * A.outerStride();
      for (Eigen::Index d = 0; d < D; ++d) o[d] = b0 * a0[d] + b1 * a1[d] + b2 * a2[d];
    }
  });
}

/// grad_attrs(faces(f_p, k), :) += bary(p, k) · grad_out(p, :) over covered pixels p: the
/// transpose of Interpolate. Accumulates (the caller zeroes grad_attrs when it wants a fresh one).
template <class Derived>
void InterpolateTranspose(const RasterBuffers& raster, const FaceMatrix& faces,
                          const Eigen::MatrixBase<Derived>& grad_out,
                          Eigen::Ref<RowMajorMatrixX<typename Derived::Scalar>> grad_attrs) {
  using T = typename Derived::Scalar;
  static_assert(std::is_floating_point_v<T>, "InterpolateTranspose: gradients must be float or double");
  detail::CheckInterpolationShapes(raster, faces, grad_attrs.rows(), grad_out.rows(),
                                   "InterpolateTranspose");
  DINEMO_CHECK(grad_out.cols() == grad_attrs.cols(), "InterpolateTranspose: gradient has ",
               grad_out.cols(), " columns, attribute gradient has ", grad_attrs.cols());
  const Eigen::Ref<const RowMajorMatrixX<T>> G(grad_out.derived());
  const Eigen::Index D = G.cols();
  for (std::size_t p = 0; p < raster.NumPixels(); ++p) {
    const std::int32_t f = raster.face_id[p];
    if (f < 0) continue;
    const T* g = G.data() + static_cast<Eigen::Index>(p) * G.outerStride();
    for (int k = 0; k < 3; ++k) {
      const T w = static_cast<T>(raster.bary[3 * p + static_cast<std::size_t>(k)]);
      T* a = grad_attrs.data() + faces(f, k) * grad_attrs.outerStride();
      for (Eigen::Index d = 0; d < D; ++d) a[d] += w * g[d];
    }
  }
}

}  // namespace dinemo
