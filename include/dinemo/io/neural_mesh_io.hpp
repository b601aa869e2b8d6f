#pragma once
/// \file
/// Neural meshes (template mesh + per-vertex features + background bank) as glTF 2.0 assets.
/// The layout is documented in docs/formats.md ("Neural mesh glTF layout"); the files pass the
/// Khronos glTF validator with 0 errors and load(save(x)) is bit-exact.

#include <filesystem>

#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/textured_mesh.hpp"

namespace dinemo::io {

struct NeuralMeshWriteOptions {
  /// For .gltf output: true embeds the buffer as a base64 data: URI (one self-contained file);
  /// false writes a side-car `<stem>.bin` next to it. Ignored for .glb.
  bool embed_buffer = true;

  void Check() const {}
};

/// Saves `nm` (which must pass nm.Check()) to `path`: `.gltf` gives glTF JSON (buffer embedded or
/// side-car, see options), any other extension (normally `.glb`) gives binary GLB. Atomic.
void SaveNeuralMesh(const std::filesystem::path& path, const NeuralMesh<float>& nm,
                    const NeuralMeshWriteOptions& options = {});

/// Writes a plain triangle mesh (positions as float, uint32 indices; no features) as glTF 2.0 with
/// the same file rules as SaveNeuralMesh. Atomic.
void WriteGltf(const std::filesystem::path& path, const TriangleMesh<double>& mesh,
               const NeuralMeshWriteOptions& options = {});

/// Writes a mesh with vertex colours (COLOR_0, float) as glTF 2.0, the file rules of
/// SaveNeuralMesh; ReadTexturedGltf reads it back. Materials and textures are refused. Atomic.
void WriteTexturedGltf(const std::filesystem::path& path, const TexturedMesh& mesh,
                       const NeuralMeshWriteOptions& options = {});

/// Loads a neural mesh written by SaveNeuralMesh (.glb or .gltf). Throws dinemo::Error naming the
/// file for anything missing, inconsistent or out of bounds; the result has passed Check().
[[nodiscard]] NeuralMesh<float> LoadNeuralMesh(const std::filesystem::path& path);

}  // namespace dinemo::io
