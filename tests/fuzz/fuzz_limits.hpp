// The checkpoint bounds of the fuzz targets: the defaults, with the byte and element bounds
// lowered so that an accepted allocation stays inside libFuzzer's RSS limit.
#pragma once

#include "dinemo/backbone/checkpoint.hpp"

namespace dinemo::fuzz {
inline backbone::CheckpointLimits FuzzCheckpointLimits() {
  backbone::CheckpointLimits limits;
  limits.max_pickle_bytes = std::size_t{1} << 20;
  limits.max_header_bytes = std::size_t{1} << 20;
  limits.max_tensor_bytes = std::size_t{64} << 20;
  limits.max_elements = std::size_t{16} << 20;
  return limits;
}
}  // namespace dinemo::fuzz
