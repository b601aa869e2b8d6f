#pragma once
/// \file
/// Neural meshes (template mesh + per-vertex features + background bank) as glTF 2.0 assets.
/// The layout is documented in docs/formats.md ("Neural mesh glTF layout"); the files pass the
/// Khronos glTF validator with 0 errors and load(save(x)) is bit-exact.

#include <filesystem>
#include <optional>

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

/// A mesh file read once, whatever it holds.
struct MeshFile {
  /// The geometry: what ReadMesh returns, or for a neural mesh its template (neural_mesh->mesh).
  TriangleMesh<double> mesh;
  /// Set when the file is a .glb/.gltf whose mesh carries extras.dinemo, as LoadNeuralMesh gives it.
  std::optional<NeuralMesh<float>> neural_mesh;
};

/// Reads any file ReadMesh reads, parsing it once. A glTF that carries extras.dinemo is read as a
/// neural mesh: a defect in it is a dinemo::Error naming the file and the field, as from
/// LoadNeuralMesh, and is never read past as a plain mesh.
[[nodiscard]] MeshFile ReadMeshFile(const std::filesystem::path& path);

}  // namespace dinemo::io
