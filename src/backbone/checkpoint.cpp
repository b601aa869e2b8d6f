// Checkpoint readers, the parts both formats share (include/dinemo/backbone/checkpoint.hpp).
#include "dinemo/backbone/checkpoint.hpp"

#include <bit>
#include <cstring>
#include <limits>

#include "checkpoint_internal.hpp"
#include "dinemo/backbone/tfjs_model.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::backbone {

static_assert(std::endian::native == std::endian::little, "checkpoints store little-endian data");

void CheckpointLimits::Check() const {
  DINEMO_CHECK(max_pickle_bytes > 0, "CheckpointLimits.max_pickle_bytes must be positive");
  DINEMO_CHECK(max_header_bytes > 0, "CheckpointLimits.max_header_bytes must be positive");
  DINEMO_CHECK(max_tensor_bytes > 0, "CheckpointLimits.max_tensor_bytes must be positive");
  DINEMO_CHECK(max_elements > 0, "CheckpointLimits.max_elements must be positive");
  DINEMO_CHECK(max_tensors > 0, "CheckpointLimits.max_tensors must be positive");
  DINEMO_CHECK(max_memo > 0, "CheckpointLimits.max_memo must be positive");
  DINEMO_CHECK(max_stack > 0, "CheckpointLimits.max_stack must be positive");
  DINEMO_CHECK(max_depth > 0, "CheckpointLimits.max_depth must be positive");
  DINEMO_CHECK(max_rank > 0, "CheckpointLimits.max_rank must be positive");
}

TensorDict ReadCheckpoint(const std::string& path, const CheckpointLimits& limits) {
  if (path.size() >= 12 && path.compare(path.size() - 12, 12, ".safetensors") == 0)
    return ReadSafetensors(path, limits);
  return ReadTorchCheckpoint(path, limits);
}

namespace detail {

const StoredTypeInfo& Info(StoredType t) {
  static const StoredTypeInfo kInfo[] = {
      {StoredType::kF32, 4, "float32"}, {StoredType::kF16, 2, "float16"}, {StoredType::kBF16, 2, "bfloat16"},
      {StoredType::kF64, 8, "float64"}, {StoredType::kI64, 8, "int64"},   {StoredType::kI32, 4, "int32"},
      {StoredType::kI16, 2, "int16"},   {StoredType::kI8, 1, "int8"},     {StoredType::kU8, 1, "uint8"},
      {StoredType::kBool, 1, "bool"}};
  return kInfo[static_cast<int>(t)];
}

std::size_t CheckedNumel(std::span<const std::int64_t> shape, const CheckpointLimits& limits,
                         const std::string& where) {
  DINEMO_CHECK(static_cast<int>(shape.size()) <= limits.max_rank, where, ": rank ", shape.size(),
               " is more than the limit ", limits.max_rank);
  std::size_t n = 1;
  for (const std::int64_t d : shape) {
    DINEMO_CHECK(d >= 0, where, ": negative dimension ", d);
    const auto du = static_cast<std::size_t>(d);
    DINEMO_CHECK(du == 0 || n <= limits.max_elements / du, where, ": more than ", limits.max_elements,
                 " elements (the limit)");
    n *= du;
  }
  DINEMO_CHECK(n <= limits.max_elements, where, ": ", n, " elements, more than the limit ", limits.max_elements);
  return n;
}

namespace {
template <typename T>
T Load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

float Element(StoredType type, const std::uint8_t* p) {
  switch (type) {
    case StoredType::kF32: return Load<float>(p);
    case StoredType::kF16: return HalfToFloat(Load<std::uint16_t>(p));
    case StoredType::kBF16: return std::bit_cast<float>(std::uint32_t{Load<std::uint16_t>(p)} << 16);
    case StoredType::kF64: return static_cast<float>(Load<double>(p));
    case StoredType::kI64: return static_cast<float>(Load<std::int64_t>(p));
    case StoredType::kI32: return static_cast<float>(Load<std::int32_t>(p));
    case StoredType::kI16: return static_cast<float>(Load<std::int16_t>(p));
    case StoredType::kI8: return static_cast<float>(Load<std::int8_t>(p));
    case StoredType::kU8: return static_cast<float>(*p);
    case StoredType::kBool: return *p != 0 ? 1.0f : 0.0f;
  }
  return 0.0f;
}
}  // namespace

void ConvertRun(StoredType type, const std::uint8_t* src, std::size_t n, float* out) {
  if (type == StoredType::kF32) {
    if (n > 0) std::memcpy(out, src, n * sizeof(float));
    return;
  }
  const std::size_t b = static_cast<std::size_t>(Info(type).bytes);
  for (std::size_t i = 0; i < n; ++i) out[i] = Element(type, src + i * b);
}

void GatherStrided(StoredType type, const std::uint8_t* storage, std::int64_t offset,
                   std::span<const std::int64_t> shape, std::span<const std::int64_t> stride, float* out) {
  const std::size_t rank = shape.size();
  std::size_t numel = 1;
  for (const auto d : shape) numel *= static_cast<std::size_t>(d);
  if (numel == 0) return;
  const std::size_t b = static_cast<std::size_t>(Info(type).bytes);
  // Contiguous in C order: one run.
  bool contiguous = true;
  std::int64_t expect = 1;
  for (std::size_t k = rank; k-- > 0;) {
    if (shape[k] != 1 && stride[k] != expect) contiguous = false;
    expect *= shape[k];
  }
  if (contiguous) {
    ConvertRun(type, storage + static_cast<std::size_t>(offset) * b, numel, out);
    return;
  }
  std::vector<std::int64_t> index(rank, 0);
  std::int64_t at = offset;
  for (std::size_t i = 0; i < numel; ++i) {
    out[i] = Element(type, storage + static_cast<std::size_t>(at) * b);
    for (std::size_t k = rank; k-- > 0;) {  // odometer over the C-order index
      at += stride[k];
      if (++index[k] < shape[k]) break;
      at -= stride[k] * shape[k];
      index[k] = 0;
    }
  }
}

}  // namespace detail
}  // namespace dinemo::backbone
