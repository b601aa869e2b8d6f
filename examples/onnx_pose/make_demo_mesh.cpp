// Writes a demo neural mesh for example_onnx_pose: NeMo's car cuboid with seeded random unit vertex
// and background features of dimension D (a real one comes from training). Used by its ctest.
//   example_onnx_pose_demo_mesh OUT.glb D
#include <cstdio>
#include <exception>
#include <random>
#include <string>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io/neural_mesh_io.hpp"

int main(int argc, char** argv) try {
  if (argc != 3) {
    std::fprintf(stderr, "usage: example_onnx_pose_demo_mesh OUT.glb D\n");
    return 2;
  }
  const int dim = std::stoi(argv[2]);
  dinemo::NeuralMesh<float> nm;
  nm.mesh = dinemo::BuildCuboidTemplate<float>(dinemo::CarBox());
  nm.category = "car";
  std::mt19937 rng(42);
  std::normal_distribution<float> n(0.0f, 1.0f);
  nm.vertex_features.resize(nm.mesh.NumVertices(), dim);
  nm.background_features.resize(8, dim);
  for (Eigen::Index i = 0; i < nm.vertex_features.size(); ++i) nm.vertex_features.data()[i] = n(rng);
  for (Eigen::Index i = 0; i < nm.background_features.size(); ++i) nm.background_features.data()[i] = n(rng);
  nm.Normalize();
  dinemo::io::SaveNeuralMesh(argv[1], nm);
  std::printf("%s: %ld vertices, D = %d\n", argv[1], static_cast<long>(nm.NumVertices()), dim);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "example_onnx_pose_demo_mesh: %s\n", e.what());
  return 1;
}
