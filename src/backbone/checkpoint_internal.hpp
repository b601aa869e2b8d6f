#pragma once
// Shared by the checkpoint readers (checkpoint_torch.cpp, checkpoint_safetensors.cpp): the stored
// element types, their conversion to float and the checked shape arithmetic.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dinemo/backbone/checkpoint.hpp"

namespace dinemo::backbone::detail {

enum class StoredType { kF32, kF16, kBF16, kF64, kI64, kI32, kI16, kI8, kU8, kBool };

struct StoredTypeInfo {
  StoredType type;
  int bytes;
  const char* name;  ///< CheckpointTensor::dtype
};

[[nodiscard]] const StoredTypeInfo& Info(StoredType t);

/// Elements of `shape` (each ≥ 0, rank ≤ max_rank, product ≤ max_elements), or dinemo::Error
/// naming `where`.
[[nodiscard]] std::size_t CheckedNumel(std::span<const std::int64_t> shape, const CheckpointLimits& limits,
                                       const std::string& where);

/// out[i] = element i of the little-endian array `src` (n elements of `type`), as float.
void ConvertRun(StoredType type, const std::uint8_t* src, std::size_t n, float* out);

/// The elements of the strided view (offset, shape, stride in elements) of `storage` (`numel`
/// elements of `type`), gathered in C order. The caller has checked that the view lies inside.
void GatherStrided(StoredType type, const std::uint8_t* storage, std::int64_t offset,
                   std::span<const std::int64_t> shape, std::span<const std::int64_t> stride, float* out);

}  // namespace dinemo::backbone::detail
