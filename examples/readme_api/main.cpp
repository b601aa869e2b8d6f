// The API example of README.md, built and run by the tests.
#include <dinemo/core.hpp>

#include <cmath>
#include <cstdio>

int main() {
  // NeMo's car template, a PASCAL3D+ viewpoint and the camera of a stride-8 feature map.
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);        // 1024 vertices
  const dinemo::Pascal3DViewpointd vp{/*azimuth*/ 0.5, /*elevation*/ 0.2, /*theta*/ 0.0, /*distance*/ 5.0};
  const dinemo::Rigid3d T_cam_obj = dinemo::ViewpointToPose(vp);
  const dinemo::PinholeCamerad crop{3000, 3000, 336, 128, 672, 256};          // NeMo's car crop
  const auto fmap = crop.FeatureMap(8);                                         // focal 375, 84 x 32
  const Eigen::Vector2d uv = fmap.Project(T_cam_obj * mesh.Vertex(0));
  const auto back = dinemo::PoseToViewpoint(T_cam_obj);                        // round trip to 1e-12
  std::printf("vertex 0 at (%.3f, %.3f) in the %dx%d feature map; azimuth back %.12f\n", uv.x(), uv.y(),
              fmap.width, fmap.height, back.azimuth);
  return (mesh.NumVertices() == 1024 && std::abs(back.azimuth - vp.azimuth) < 1e-12) ? 0 : 1;
}
