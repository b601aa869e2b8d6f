// .safetensors: an 8-byte little-endian header length, a JSON header and raw little-endian data
// (include/dinemo/backbone/checkpoint.hpp, docs/formats.md).
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "checkpoint_internal.hpp"
#include "dinemo/backbone/checkpoint.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::backbone {
namespace {

using detail::StoredType;
using nlohmann::json;

/// Random access to the file's bytes (a file on disk, or bytes in memory).
class Source {
 public:
  virtual ~Source() = default;
  [[nodiscard]] virtual std::uint64_t Size() const = 0;
  /// Bytes [offset, offset + n), which the caller has checked lie inside Size().
  virtual void Read(std::uint64_t offset, std::size_t n, std::uint8_t* out) = 0;
};

class MemorySource final : public Source {
 public:
  explicit MemorySource(std::span<const std::uint8_t> b) : b_(b) {}
  [[nodiscard]] std::uint64_t Size() const override { return b_.size(); }
  void Read(std::uint64_t offset, std::size_t n, std::uint8_t* out) override {
    if (n > 0) std::memcpy(out, b_.data() + offset, n);
  }

 private:
  std::span<const std::uint8_t> b_;
};

class FileSource final : public Source {
 public:
  explicit FileSource(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    DINEMO_CHECK(in_.good(), path, ": cannot open the checkpoint");
    std::error_code ec;
    size_ = std::filesystem::file_size(path, ec);
    DINEMO_CHECK(!ec, path, ": cannot stat the checkpoint (", ec.message(), ")");
  }
  [[nodiscard]] std::uint64_t Size() const override { return size_; }
  void Read(std::uint64_t offset, std::size_t n, std::uint8_t* out) override {
    in_.seekg(static_cast<std::streamoff>(offset));
    in_.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
    DINEMO_CHECK(in_.gcount() == static_cast<std::streamsize>(n), path_, ": short read at byte ", offset);
  }

 private:
  std::string path_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
};

StoredType DType(const std::string& d, const std::string& where) {
  static const std::pair<const char*, StoredType> kTypes[] = {
      {"F32", StoredType::kF32}, {"F16", StoredType::kF16}, {"BF16", StoredType::kBF16}, {"F64", StoredType::kF64},
      {"I64", StoredType::kI64}, {"I32", StoredType::kI32}, {"I16", StoredType::kI16}, {"I8", StoredType::kI8},
      {"U8", StoredType::kU8},   {"BOOL", StoredType::kBool}};
  for (const auto& [name, type] : kTypes)
    if (d == name) return type;
  Fail(where, ": dtype '", d, "' is not read (F32, F16, BF16, F64, I64, I32, I16, I8, U8, BOOL)");
}

std::uint64_t Unsigned(const json& v, const std::string& where) {
  DINEMO_CHECK(v.is_number_unsigned(), where, " is not a non-negative integer");
  return v.get<std::uint64_t>();
}

TensorDict Read(Source& src, const std::string& file, const CheckpointLimits& limits) {
  limits.Check();
  const std::uint64_t size = src.Size();
  DINEMO_CHECK(size >= 8, file, ": ", size, " bytes, too short for a safetensors header length");
  std::uint8_t len_bytes[8];
  src.Read(0, 8, len_bytes);
  std::uint64_t n = 0;
  for (int k = 7; k >= 0; --k) n = (n << 8) | len_bytes[k];
  DINEMO_CHECK(n >= 2 && n <= limits.max_header_bytes, file, ": header length ", n, " is outside [2, ",
               limits.max_header_bytes, "]");
  DINEMO_CHECK(n <= size - 8, file, ": header length ", n, " runs past the end of the file (", size, " bytes)");
  std::string text(static_cast<std::size_t>(n), '\0');
  src.Read(8, text.size(), reinterpret_cast<std::uint8_t*>(text.data()));
  json header;
  try {
    header = json::parse(text, [&](int depth, json::parse_event_t, json&) {
      DINEMO_CHECK(depth <= limits.max_depth, file, ": header nested deeper than ", limits.max_depth);
      return true;
    });
  } catch (const json::exception& e) {
    Fail(file, ": the header is not valid JSON (", e.what(), ")");
  }
  DINEMO_CHECK(header.is_object(), file, ": the header is not a JSON object");
  const std::uint64_t data_begin = 8 + n;
  const std::uint64_t data_size = size - data_begin;
  TensorDict out;
  std::vector<std::uint8_t> raw;
  for (const auto& [name, entry] : header.items()) {
    const std::string where = file + ": tensor '" + name + "'";
    if (name == "__metadata__") {
      DINEMO_CHECK(entry.is_object(), file, ": __metadata__ is not an object");
      continue;
    }
    DINEMO_CHECK(out.size() < limits.max_tensors, file, ": more than ", limits.max_tensors, " tensors");
    DINEMO_CHECK(entry.is_object(), where, " is not an object");
    const auto dt = entry.find("dtype");
    const auto sh = entry.find("shape");
    const auto off = entry.find("data_offsets");
    DINEMO_CHECK(dt != entry.end() && dt->is_string(), where, ": 'dtype' is missing or not a string");
    DINEMO_CHECK(sh != entry.end() && sh->is_array(), where, ": 'shape' is missing or not an array");
    DINEMO_CHECK(off != entry.end() && off->is_array() && off->size() == 2, where,
                 ": 'data_offsets' is missing or not [begin, end]");
    const StoredType type = DType(dt->get<std::string>(), where);
    DINEMO_CHECK(static_cast<int>(sh->size()) <= limits.max_rank, where, ": rank ", sh->size(), " is more than the limit ",
                 limits.max_rank);
    CheckpointTensor t;
    t.dtype = detail::Info(type).name;
    for (const auto& d : *sh) {
      const std::uint64_t v = Unsigned(d, where + ": a dimension of 'shape'");
      DINEMO_CHECK(v <= limits.max_elements, where, ": dimension ", v, " is more than the limit ", limits.max_elements);
      t.shape.push_back(static_cast<std::int64_t>(v));
    }
    const std::size_t numel = detail::CheckedNumel(t.shape, limits, where);
    const std::uint64_t bytes = std::uint64_t{numel} * static_cast<std::uint64_t>(detail::Info(type).bytes);
    DINEMO_CHECK(bytes <= limits.max_tensor_bytes, where, ": ", bytes, " bytes, more than the limit ",
                 limits.max_tensor_bytes);
    const std::uint64_t begin = Unsigned((*off)[0], where + ": data_offsets[0]");
    const std::uint64_t end = Unsigned((*off)[1], where + ": data_offsets[1]");
    DINEMO_CHECK(begin <= end && end <= data_size, where, ": data_offsets [", begin, ", ", end,
                 "] are outside the data (", data_size, " bytes)");
    DINEMO_CHECK(end - begin == bytes, where, ": data_offsets span ", end - begin, " bytes, the shape and dtype need ",
                 bytes);
    raw.resize(static_cast<std::size_t>(bytes));
    src.Read(data_begin + begin, raw.size(), raw.data());
    t.values.resize(numel);
    detail::ConvertRun(type, raw.data(), numel, t.values.data());
    out.emplace(name, std::move(t));
  }
  return out;
}

}  // namespace

TensorDict ReadSafetensors(const std::string& path, const CheckpointLimits& limits) {
  FileSource src(path);
  return Read(src, path, limits);
}

TensorDict ReadSafetensorsBytes(std::span<const std::uint8_t> bytes, const std::string& name,
                                const CheckpointLimits& limits) {
  MemorySource src(bytes);
  return Read(src, name, limits);
}

}  // namespace dinemo::backbone
