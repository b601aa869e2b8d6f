#pragma once
// glTF loading shared by ReadGltf and LoadNeuralMesh: URI policy, sandboxed file access, and
// bounds-checked accessor reads. Only io's .cpp files include this (it exposes tinygltf types).

#include <tiny_gltf.h>

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo::io::detail {

struct LoadedGltf {
  tinygltf::Model model;
  nlohmann::json doc;  ///< the glTF JSON itself (for extras, read without tinygltf::Value)
};

/// `uri` with its %XX escapes decoded.
[[nodiscard]] std::string PercentDecode(const std::string& uri);

/// Refuses (dinemo::Error naming `source`) a URI that is absolute, has a scheme other than data:,
/// or whose percent-decoded path leaves the model folder.
void CheckGltfUri(const std::string& uri, const std::string& source, const std::string& what);

/// Loads a .gltf / .glb with every buffer/image URI checked first and all file access confined to
/// the model's folder.
[[nodiscard]] LoadedGltf LoadGltf(const std::filesystem::path& path);

/// The mesh ReadGltf returns, from an asset already loaded from `source`.
[[nodiscard]] TriangleMesh<double> FlattenGltf(const LoadedGltf& gltf, const std::string& source);

/// A bounds-checked view of an accessor's elements.
struct AccessorData {
  const unsigned char* base = nullptr;  ///< first element
  std::size_t count = 0;
  std::size_t stride = 0;          ///< bytes between elements
  std::size_t num_components = 0;  ///< 1 SCALAR, 3 VEC3, ...
  int component_type = 0;          ///< TINYGLTF_COMPONENT_TYPE_*
};

/// Resolves accessor `index` (checked: in range, not sparse, has a bufferView, every byte inside
/// the buffer, type `expected_type`) for error messages naming `what`.
[[nodiscard]] AccessorData ResolveAccessor(const tinygltf::Model& model, int index,
                                           int expected_type, const std::string& source,
                                           const std::string& what);

/// FLOAT components of accessor `index` (of `expected_type`), element-major.
[[nodiscard]] std::vector<float> ReadFloatAccessor(const tinygltf::Model& model, int index,
                                                   int expected_type, const std::string& source,
                                                   const std::string& what);

/// Unsigned SCALAR indices (UNSIGNED_BYTE/SHORT/INT) of accessor `index`.
[[nodiscard]] std::vector<std::uint32_t> ReadIndexAccessor(const tinygltf::Model& model, int index,
                                                           const std::string& source,
                                                           const std::string& what);

}  // namespace dinemo::io::detail
