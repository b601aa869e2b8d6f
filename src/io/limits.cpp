#include "dinemo/io/limits.hpp"

#include <array>
#include <mutex>
#include <string>

#include "dinemo/core/error.hpp"

namespace dinemo::io {
namespace {

constexpr std::uint64_t kMaxLimit = std::uint64_t{1} << 62;

constexpr std::array<InputLimitField, 8> kFields{{
    {"image_pixels", "pixels of a PNG/JPEG image", &InputLimits::image_pixels},
    {"gltf_bytes", "bytes of a .gltf/.glb file or one of its buffers", &InputLimits::gltf_bytes},
    {"gltf_node_instances", "node instances of a flattened glTF scene", &InputLimits::gltf_node_instances},
    {"gltf_vertices", "vertices of a flattened glTF scene", &InputLimits::gltf_vertices},
    {"npz_member_bytes", "bytes of one .npz array, inflated", &InputLimits::npz_member_bytes},
    {"jsonl_line_bytes", "bytes of one annotations/predictions .jsonl line", &InputLimits::jsonl_line_bytes},
    {"mat_file_bytes", "bytes of a PASCAL3D+ .mat file", &InputLimits::mat_file_bytes},
    {"mat_inflated_bytes", "bytes of a .mat file's compressed elements, inflated", &InputLimits::mat_inflated_bytes},
}};

struct Registry {
  std::mutex mutex;
  InputLimits limits;
};

Registry& Limits() {
  static Registry r;
  return r;
}

}  // namespace

void InputLimits::Check() const {
  for (const auto& f : kFields)
    DINEMO_CHECK(this->*f.field >= 1 && this->*f.field <= kMaxLimit, "InputLimits.", f.name,
                 " must be in [1, 2^62], got ", this->*f.field);
}

InputLimits CurrentInputLimits() {
  Registry& r = Limits();
  const std::lock_guard<std::mutex> lock(r.mutex);
  return r.limits;
}

void SetInputLimits(const InputLimits& limits) {
  limits.Check();
  Registry& r = Limits();
  const std::lock_guard<std::mutex> lock(r.mutex);
  r.limits = limits;
}

std::span<const InputLimitField> InputLimitFields() { return kFields; }

void SetInputLimit(std::string_view name, std::uint64_t value) {
  for (const auto& f : kFields) {
    if (f.name != name) continue;
    DINEMO_CHECK(value >= 1 && value <= kMaxLimit, "limit ", name, " must be in [1, 2^62], got ", value);
    Registry& r = Limits();
    const std::lock_guard<std::mutex> lock(r.mutex);
    r.limits.*f.field = value;
    return;
  }
  std::string names;
  for (const auto& f : kFields) names += (names.empty() ? "" : ", ") + std::string(f.name);
  Fail("unknown limit '", name, "'; the limits are ", names);
}

}  // namespace dinemo::io
