#pragma once
/// \file
/// Readers of weight checkpoints: PyTorch `torch.save` files in the zip format (the default since
/// torch 1.6) and `.safetensors` files, each into a name → tensor map of floats.
///
/// A checkpoint is untrusted input. The `.pth` pickle is run by a data-only interpreter that knows
/// the few opcodes and globals a state dict uses (docs/formats.md lists them); any other opcode or
/// global is refused, so nothing in the file can execute code. Sizes, nesting, the memo and the
/// stack are bounded by `CheckpointLimits`, and every tensor's offset, shape and strides are
/// checked against its storage's length before a value is read. Every failure is a
/// `dinemo::Error` naming the file and the opcode, global, entry or tensor.

#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace dinemo::backbone {

/// One tensor, converted to float. `values` holds the elements in C order of `shape` whatever the
/// strides were in the file (a transposed view is gathered).
struct CheckpointTensor {
  std::vector<std::int64_t> shape;
  std::vector<float> values;
  std::string dtype;  ///< the stored type: "float32", "float16", "bfloat16", "float64", "int64", ...

  [[nodiscard]] std::size_t NumElements() const { return values.size(); }
};

/// Tensors by name. Nested dicts of a `.pth` are flattened with '.' ("model" → {"w": t} gives
/// "model.w"); non-tensor leaves (numbers, strings, None) are skipped.
using TensorDict = std::map<std::string, CheckpointTensor>;

/// Bounds on what the readers accept; a file beyond them is refused before allocating for it.
struct CheckpointLimits {
  std::size_t max_pickle_bytes = std::size_t{64} << 20;     ///< the `.pth`'s data.pkl
  std::size_t max_header_bytes = std::size_t{100} << 20;    ///< the `.safetensors` JSON header
  std::size_t max_tensor_bytes = std::size_t{16} << 30;     ///< one storage / one tensor's bytes
  std::size_t max_elements = std::size_t{1} << 32;          ///< elements of one tensor
  std::size_t max_tensors = 100000;
  std::size_t max_memo = std::size_t{1} << 20;   ///< pickle memo entries
  std::size_t max_stack = std::size_t{1} << 20;  ///< pickle stack and mark-stack entries
  int max_depth = 32;  ///< nesting of pickle containers / JSON values
  int max_rank = 8;

  /// Throws dinemo::Error naming the field when a bound is zero.
  void Check() const;
};

/// Reads a `torch.save` zip file (`<archive>/data.pkl` and `<archive>/data/<key>` storages).
/// float32, float16, bfloat16, float64 and integer storages are read (converted to float);
/// contiguous and strided views, and views sharing one storage, are supported. A legacy (non-zip)
/// torch file is refused with a message saying how to re-save it.
[[nodiscard]] TensorDict ReadTorchCheckpoint(const std::string& path, const CheckpointLimits& limits = {});
/// The same from bytes in memory; `name` stands for the file in error messages.
[[nodiscard]] TensorDict ReadTorchCheckpointBytes(std::span<const std::uint8_t> bytes, const std::string& name,
                                                  const CheckpointLimits& limits = {});

/// Reads a `.safetensors` file: an 8-byte little-endian header length, a JSON header
/// {name: {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__": {...}} and the raw
/// little-endian data. Dtypes F32, F16, BF16, F64, I64, I32, I16, I8, U8 and BOOL.
[[nodiscard]] TensorDict ReadSafetensors(const std::string& path, const CheckpointLimits& limits = {});
/// The same from bytes in memory; `name` stands for the file in error messages.
[[nodiscard]] TensorDict ReadSafetensorsBytes(std::span<const std::uint8_t> bytes, const std::string& name,
                                              const CheckpointLimits& limits = {});

/// ReadSafetensors for a file named `*.safetensors`, ReadTorchCheckpoint otherwise.
[[nodiscard]] TensorDict ReadCheckpoint(const std::string& path, const CheckpointLimits& limits = {});

}  // namespace dinemo::backbone
