#pragma once
/// \file
/// The sizes dinemo's readers accept from a file, checked before the memory or time they would
/// cost (docs/formats.md, "Limits"). They are process-wide and can be raised or lowered, e.g. by
/// `dinemo --limit NAME=N` on the command line.

#include <cstdint>
#include <span>
#include <string_view>

namespace dinemo::io {

struct InputLimits {
  std::uint64_t image_pixels = std::uint64_t{1} << 26;         ///< PNG/JPEG: width × height
  std::uint64_t gltf_bytes = std::uint64_t{1} << 31;           ///< a .gltf/.glb file or one of its buffers
  std::uint64_t gltf_node_instances = std::uint64_t{1} << 20;  ///< nodes of a flattened scene
  std::uint64_t gltf_vertices = std::uint64_t{1} << 26;        ///< vertices of a flattened scene
  std::uint64_t npz_member_bytes = std::uint64_t{1} << 31;     ///< one array of a .npz, inflated
  std::uint64_t jsonl_line_bytes = std::uint64_t{1} << 20;     ///< a line of annotations/predictions .jsonl
  std::uint64_t mat_file_bytes = std::uint64_t{64} << 20;      ///< a PASCAL3D+ .mat file
  std::uint64_t mat_inflated_bytes = std::uint64_t{256} << 20; ///< its compressed elements, inflated

  /// Every limit is at least 1 and at most 2^62.
  void Check() const;
};

/// The limits in force (a copy; thread-safe).
[[nodiscard]] InputLimits CurrentInputLimits();

/// Makes `limits` the limits of this process, for reads that start afterwards. Checked first.
void SetInputLimits(const InputLimits& limits);

/// One field of InputLimits by name, for command lines and messages.
struct InputLimitField {
  std::string_view name;         ///< e.g. "image_pixels"
  std::string_view description;  ///< what it bounds
  std::uint64_t InputLimits::*field;
};

/// Every field of InputLimits, in declaration order.
[[nodiscard]] std::span<const InputLimitField> InputLimitFields();

/// Sets the limit `name` (an InputLimitFields() name) to `value`; dinemo::Error naming the known
/// names for another name, and the range for a value outside it.
void SetInputLimit(std::string_view name, std::uint64_t value);

}  // namespace dinemo::io
