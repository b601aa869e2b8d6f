#pragma once
/// \file
/// Triangle-mesh readers and writers: OFF (own parser), OBJ (tinyobjloader), glTF 2.0 / GLB
/// (tinygltf). Every loaded mesh has passed TriangleMesh::Check(path). Rules: docs/formats.md.

#include <filesystem>

#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo::io {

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

/// Writes by extension: .off (WriteOff) or .gltf / .glb (WriteGltf: positions and indices only).
void WriteMesh(const std::filesystem::path& path, const TriangleMesh<double>& mesh);

}  // namespace dinemo::io
