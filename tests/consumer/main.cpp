// Uses the core API the way a downstream project would; exits non-zero on a wrong result.
#include <dinemo/core.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  const dinemo::Pascal3DViewpointd vp{0.5, 0.2, 0.1, 5.0};
  const auto back = dinemo::PoseToViewpoint(dinemo::ViewpointToPose(vp));
  // (1 2; 3 4)·(1 2; 3 4)ᵀ through the GEMM dinemo was configured with (OpenBLAS or Eigen).
  const float a[4] = {1, 2, 3, 4};
  float c[4] = {};
  dinemo::GemmABt(2, 2, 2, a, 2, a, 2, c, 2);
  std::printf("consumer: car cuboid %ld vertices, %ld faces; azimuth round trip %.12f; GEMM (%s) %g %g %g %g\n",
              static_cast<long>(mesh.NumVertices()), static_cast<long>(mesh.NumFaces()), back.azimuth,
              dinemo::kGemmUsesOpenBlas ? "OpenBLAS" : "Eigen", c[0], c[1], c[2], c[3]);
  const bool gemm_ok = c[0] == 5 && c[1] == 11 && c[2] == 11 && c[3] == 25;
  return (mesh.NumVertices() == 1024 && mesh.NumFaces() == 1724 && std::abs(back.azimuth - 0.5) < 1e-12 && gemm_ok)
             ? 0
             : 1;
}
