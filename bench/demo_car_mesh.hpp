#pragma once
// NeMo's car cuboid with seeded random unit vertex and background features of dimension D: the
// neural mesh of the per-image benchmarks (a real one comes from training; the pose pipeline's
// cost does not depend on the values).
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/neural_mesh.hpp"

namespace dinemo::bench {

inline NeuralMesh<float> DemoCarMesh(int dim, std::mt19937& rng) {
  NeuralMesh<float> nm;
  nm.mesh = BuildCuboidTemplate<float>(CarBox());
  std::normal_distribution<float> n(0.0f, 1.0f);
  nm.vertex_features.resize(nm.mesh.NumVertices(), dim);
  nm.background_features.resize(8, dim);
  for (Eigen::Index i = 0; i < nm.vertex_features.size(); ++i) nm.vertex_features.data()[i] = n(rng);
  for (Eigen::Index i = 0; i < nm.background_features.size(); ++i) nm.background_features.data()[i] = n(rng);
  nm.Normalize();
  return nm;
}

}  // namespace dinemo::bench
