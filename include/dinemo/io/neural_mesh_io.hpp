#pragma once
/// \file
/// Neural meshes (template mesh + per-vertex features + background bank) as glTF 2.0 assets.
/// The layout is documented in docs/formats.md ("Neural mesh glTF layout"); the files pass the
/// Khronos glTF validator with 0 errors and load(save(x)) is bit-exact.

#include <filesystem>

#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/io/mesh_io.hpp"  // NeuralMeshWriteOptions, WriteGltf

namespace dinemo::io {

/// Saves `nm` (which must pass nm.Check()) to `path`: `.gltf` gives glTF JSON (buffer embedded or
/// side-car, see options), any other extension (normally `.glb`) gives binary GLB. Atomic.
void SaveNeuralMesh(const std::filesystem::path& path, const NeuralMesh<float>& nm,
                    const NeuralMeshWriteOptions& options = {});

/// Loads a neural mesh written by SaveNeuralMesh (.glb or .gltf). Throws dinemo::Error naming the
/// file for anything missing, inconsistent or out of bounds; the result has passed Check().
[[nodiscard]] NeuralMesh<float> LoadNeuralMesh(const std::filesystem::path& path);

}  // namespace dinemo::io
