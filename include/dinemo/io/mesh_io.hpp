#pragma once
/// \file
/// Triangle-mesh readers and writers: OFF (own parser), OBJ (tinyobjloader), glTF 2.0 / GLB
/// (tinygltf). Every loaded mesh has passed TriangleMesh::Check(path). Rules: docs/formats.md.

#include <filesystem>

#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo::io {

/// glTF output (WriteGltf, WriteTexturedGltf, and SaveNeuralMesh in io/neural_mesh_io.hpp).
struct NeuralMeshWriteOptions {
  /// For .gltf output: true embeds the buffer as a base64 data: URI (one self-contained file);
  /// false writes a side-car `<stem>.bin` next to it. Ignored for .glb.
  bool embed_buffer = true;

  void Check() const {}
};

/// Writes a plain triangle mesh (positions as float, uint32 indices; no features) as glTF 2.0 with
/// the file rules of SaveNeuralMesh (io/neural_mesh_io.hpp). Atomic.
void WriteGltf(const std::filesystem::path& path, const TriangleMesh<double>& mesh,
               const NeuralMeshWriteOptions& options = {});

/// Writes a mesh with vertex colours (COLOR_0, float) as glTF 2.0, the file rules of
/// SaveNeuralMesh; ReadTexturedGltf reads it back. Materials and textures are refused. Atomic.
void WriteTexturedGltf(const std::filesystem::path& path, const TexturedMesh& mesh,
                       const NeuralMeshWriteOptions& options = {});

/// Reads an ASCII OFF file (also COFF/NOFF/STOFF variants; their extra vertex columns and the
/// optional face colour columns are ignored). Polygons are triangulated as fans (0, k, k+1).
/// Comments (#) and blank lines are skipped. Errors name the file and the line.
[[nodiscard]] TriangleMesh<double> ReadOff(const std::filesystem::path& path);

/// Writes an ASCII OFF file (shortest round-trip decimal form of each coordinate, so
/// ReadOff(WriteOff(m)) == m exactly), atomically.
void WriteOff(const std::filesystem::path& path, const TriangleMesh<double>& mesh);

/// Reads a Wavefront OBJ file (tinyobjloader, polygons triangulated; all shapes merged into one
/// mesh; normals, texture coordinates and materials ignored).
[[nodiscard]] TriangleMesh<double> ReadObj(const std::filesystem::path& path);

/// Reads a glTF 2.0 asset (.gltf with data: URIs or relative side-car files, or .glb): every
/// TRIANGLES primitive of the default scene (scene 0 if none is marked), positions transformed by
/// the node's world transform (matrix, or T·R·S). Other primitive modes, sparse or non-float
/// positions, and buffer/image URIs that are absolute, have a scheme or leave the model's folder
/// are refused with dinemo::Error.
[[nodiscard]] TriangleMesh<double> ReadGltf(const std::filesystem::path& path);

/// Dispatches on the extension (case-insensitive): .off, .obj, .gltf, .glb.
[[nodiscard]] TriangleMesh<double> ReadMesh(const std::filesystem::path& path);

/// Mesh and appearance of a CAD model (core/textured_mesh.hpp), by extension:
/// - .off: COFF vertex colours (integer columns 0..255, otherwise 0..1; sRGB display values,
///   converted to linear); face colours are ignored.
/// - .obj: materials from the `mtllib` files (Kd as the linear base colour, map_Kd as its
///   texture), texture coordinates (v flipped to glTF's top-down convention); faces without
///   `usemtl` get a white material. Material libraries and textures must lie in the OBJ's folder.
/// - .gltf / .glb: COLOR_0 (FLOAT or normalised UNSIGNED_BYTE/SHORT, VEC3/VEC4), the
///   pbrMetallicRoughness base colour factor and base colour texture (TEXCOORD_0; images from
///   buffer views, data: URIs or files inside the model's folder; PNG or JPEG).
/// A mesh without any of these is returned with no appearance (it renders shaded white).
[[nodiscard]] TexturedMesh ReadTexturedMesh(const std::filesystem::path& path);
[[nodiscard]] TexturedMesh ReadTexturedOff(const std::filesystem::path& path);
[[nodiscard]] TexturedMesh ReadTexturedObj(const std::filesystem::path& path);
[[nodiscard]] TexturedMesh ReadTexturedGltf(const std::filesystem::path& path);

/// Writes by extension: .off (WriteOff) or .gltf / .glb (WriteGltf: positions and indices only).
void WriteMesh(const std::filesystem::path& path, const TriangleMesh<double>& mesh);

}  // namespace dinemo::io
