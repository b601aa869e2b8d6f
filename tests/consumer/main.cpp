// Uses the core API the way a downstream project would; exits non-zero on a wrong result.
#include <dinemo/core.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  const dinemo::Pascal3DViewpointd vp{0.5, 0.2, 0.1, 5.0};
  const auto back = dinemo::PoseToViewpoint(dinemo::ViewpointToPose(vp));
  std::printf("consumer: car cuboid %ld vertices, %ld faces; azimuth round trip %.12f\n",
              static_cast<long>(mesh.NumVertices()), static_cast<long>(mesh.NumFaces()), back.azimuth);
  return (mesh.NumVertices() == 1024 && mesh.NumFaces() == 1724 && std::abs(back.azimuth - 0.5) < 1e-12)
             ? 0
             : 1;
}
