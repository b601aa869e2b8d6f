#pragma once
// Face-id rendering through Mesa llvmpipe (OSMesa), the independent reference of the rasteriser.
//
// GL 3.3 core context, an FBO with a GL_R32UI colour target (fragment shader writes
// gl_PrimitiveID + 1, so 0 is empty) and GL_DEPTH_COMPONENT32F, depth test LESS, no culling.
// The projection maps the PinholeCamera exactly: window x = u, window y = v (no flip, so read-back
// row r is image row r and llvmpipe's top-left rule is applied in image coordinates).

#include <cstdint>
#include <memory>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo::test {

class MesaRasterizer {
 public:
  MesaRasterizer();
  ~MesaRasterizer();
  MesaRasterizer(const MesaRasterizer&) = delete;
  MesaRasterizer& operator=(const MesaRasterizer&) = delete;

  /// Uploads vertices (as float) and faces once; Render() then only sets the matrix.
  void SetMesh(const TriangleMesh<double>& mesh);

  /// Draws the mesh and reads back face ids (−1 where empty) and, when `depth` is non-null, the
  /// camera-space z recovered from the window depth (+inf where empty). `z_near`/`z_far` bound
  /// the GL depth range (the mesh must lie between them).
  void Render(const Rigid3d& T_cam_obj, const PinholeCamerad& camera, double z_near, double z_far,
              std::vector<std::int32_t>& face_id, std::vector<float>* depth);

  /// GL_RENDERER string (to check that llvmpipe is the one answering).
  [[nodiscard]] const char* Renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dinemo::test
