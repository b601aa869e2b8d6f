#pragma once
// The naive twin of dinemo::Rasterize (tests compare them bit for bit).

#include "dinemo/render/rasterizer.hpp"
#include "dinemo/render/rasterizer.ipp"

namespace dinemo::test {

/// The naive twin of Rasterize: one thread, every triangle in face order, every pixel of its
/// box, edge functions evaluated directly. Same setup and per-sample arithmetic.
template <typename Scalar>
void RasterizeReference(const TriangleMesh<Scalar>& mesh, const Rigid3<Scalar>& T_cam_obj,
                        const PinholeCamera<Scalar>& camera, const RasterOptions& options,
                        RasterBuffers& out) {
  const detail::RasterCamera cam = detail::PrepareRaster(mesh, camera, options, out);
  const Eigen::Matrix<Scalar, 3, 3> R = T_cam_obj.RotationMatrix();
  const Eigen::Matrix<Scalar, 3, 1> t = T_cam_obj.translation();
  std::vector<detail::ProjectedVertex> pv(static_cast<std::size_t>(mesh.NumVertices()));
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i)
    detail::TransformVertex(mesh, R, t, cam, options.near, i, pv[static_cast<std::size_t>(i)]);
  std::vector<detail::ScreenTriangle> tris;
  std::vector<detail::ClipBary> clip_bary;
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    const detail::ProjectedVertex* v[3] = {&pv[static_cast<std::size_t>(mesh.faces(f, 0))],
                                           &pv[static_cast<std::size_t>(mesh.faces(f, 1))],
                                           &pv[static_cast<std::size_t>(mesh.faces(f, 2))]};
    if (v[0]->simple && v[1]->simple && v[2]->simple) {
      detail::ScreenTriangle tri;
      for (int k = 0; k < 3; ++k) {
        tri.X[k] = v[k]->X;
        tri.Y[k] = v[k]->Y;
        tri.inv_z[k] = v[k]->inv_z;
        tri.u[k] = v[k]->u;
        tri.v[k] = v[k]->v;
      }
      tri.face = static_cast<std::int32_t>(f);
      tri.clip = -1;
      if (detail::FinishTriangle(tri, cam, options.cull_backfaces)) tris.push_back(tri);
    } else {
      detail::ClipFace(v, static_cast<std::int32_t>(f), cam, options.near, options.cull_backfaces,
                       [&](detail::ScreenTriangle piece, const detail::ClipBary& cb) {
                         piece.clip = static_cast<std::int32_t>(clip_bary.size());
                         clip_bary.push_back(cb);
                         tris.push_back(piece);
                       });
    }
  }
  const int W = cam.width;
  std::fill(out.face_id.begin(), out.face_id.end(), -1);
  std::fill(out.depth.begin(), out.depth.end(), 0.0f);  // 1/z while sampling; 0 = empty
  for (std::size_t id = 0; id < tris.size(); ++id) {
    const detail::ScreenTriangle& tri = tris[id];
    const detail::EdgeSetup e = detail::SetupEdges(tri);
    const detail::DepthPlane dp = detail::SetupDepthPlane(tri);
    for (int r = tri.r0; r <= tri.r1; ++r) {
      for (int c = tri.c0; c <= tri.c1; ++c) {
        const std::int64_t X = detail::SampleCoord(c), Y = detail::SampleCoord(r);
        const std::int64_t e0 = e.a[0] * X + e.b[0] * Y + e.c[0];
        const std::int64_t e1 = e.a[1] * X + e.b[1] * Y + e.c[1];
        const std::int64_t e2 = e.a[2] * X + e.b[2] * Y + e.c[2];
        if (e0 < 0 || e1 < 0 || e2 < 0) continue;
        const float iz = detail::SampleInvDepth(dp, r, c);
        const std::size_t p = static_cast<std::size_t>(r) * static_cast<std::size_t>(W) +
                              static_cast<std::size_t>(c);
        if (iz > out.depth[p]) {
          out.depth[p] = iz;
          out.face_id[p] = static_cast<std::int32_t>(id);
        }
      }
    }
  }
  detail::ResolveRows(out, tris, clip_bary, 0, 0, cam.height);  // ids index `tris`
}

}  // namespace dinemo::test
