#pragma once
/// \file
/// Declares NeuralMesh (core/neural_mesh.hpp) without defining it, for headers that only pass
/// one by reference. core/neural_mesh.hpp is among the most included headers; units that never
/// look inside a neural mesh then do not depend on it.

#include <Eigen/Core>

namespace dinemo {

template <typename Scalar, int Dim = Eigen::Dynamic>
struct NeuralMesh;

}  // namespace dinemo
