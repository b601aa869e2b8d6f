#pragma once
// The CLI's mesh and image reads: dinemo::io's readers under an ActivityLine "reading FILE", since
// one read of a large glTF or PNG is a single call that can take seconds and reports no steps of
// its own.

#include <filesystem>
#include <string>

#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "progress.hpp"

namespace dinemo::cli {

inline TriangleMesh<double> ReadMeshShown(const std::filesystem::path& path) {
  return WithActivity("reading " + path.string(), [&] { return dinemo::io::ReadMesh(path); });
}

inline TexturedMesh ReadTexturedMeshShown(const std::filesystem::path& path) {
  return WithActivity("reading " + path.string(), [&] { return dinemo::io::ReadTexturedMesh(path); });
}

inline io::Image ReadImageShown(const std::filesystem::path& path, int desired_channels) {
  return WithActivity("reading " + path.string(), [&] { return dinemo::io::ReadImage(path, desired_channels); });
}

inline NeuralMesh<float> LoadNeuralMeshShown(const std::filesystem::path& path) {
  return WithActivity("reading " + path.string(), [&] { return dinemo::io::LoadNeuralMesh(path); });
}

inline io::MeshFile ReadMeshFileShown(const std::filesystem::path& path) {
  return WithActivity("reading " + path.string(), [&] { return dinemo::io::ReadMeshFile(path); });
}

}  // namespace dinemo::cli
