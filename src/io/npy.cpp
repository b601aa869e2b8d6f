// .npy parsing/serialisation and typed conversions.
#include "dinemo/io/npy.hpp"

#include <bit>
#include <climits>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little,
              "dinemo::io's .npy code assumes a little-endian host");

namespace {

constexpr std::size_t kMaxNdim = 32;

struct Descr {
  char kind = 0;          // 'f', 'i', 'u', 'b', 'U', 'S'
  std::size_t size = 0;   // bytes per item
  std::size_t count = 1;  // for U: characters (size = 4·count)
};

// Parses and normalises a numpy descr: "<f4", "|u1", "<U14", "=i4" (native = little here).
std::optional<std::pair<Descr, std::string>> ParseDescr(std::string_view d) {
  if (d.size() < 2) return std::nullopt;
  char order = d[0];
  std::string_view rest = d.substr(1);
  if (order != '<' && order != '>' && order != '|' && order != '=') {
    order = '=';
    rest = d;
  }
  if (rest.empty()) return std::nullopt;
  Descr out;
  out.kind = rest[0];
  const auto n = detail::ParseInt(rest.substr(1));
  if (!n || *n <= 0 || *n > (1 << 20)) return std::nullopt;
  const auto size = static_cast<std::size_t>(*n);
  switch (out.kind) {
    case 'f':
      if (size != 4 && size != 8) return std::nullopt;
      out.size = size;
      break;
    case 'i':
    case 'u':
      if (size != 1 && size != 2 && size != 4 && size != 8) return std::nullopt;
      out.size = size;
      break;
    case 'b':
      if (size != 1) return std::nullopt;
      out.size = 1;
      break;
    case 'U':
      out.count = size;
      out.size = 4 * size;
      break;
    case 'S':
      out.count = size;
      out.size = size;
      break;
    default: return std::nullopt;
  }
  const bool multibyte = out.kind == 'U' || ((out.kind == 'f' || out.kind == 'i' || out.kind == 'u') && out.size > 1);
  if (order == '>' && multibyte) return std::nullopt;  // big-endian: refused by the caller
  std::string norm;
  norm += multibyte ? '<' : '|';
  norm += out.kind;
  norm += std::to_string(out.kind == 'U' || out.kind == 'S' ? out.count : out.size);
  return std::make_pair(out, norm);
}

// A tiny parser for the header dict numpy writes: {'descr': '<f4', 'fortran_order': False,
// 'shape': (3, 4), }. Whitespace-tolerant; keys in any order; unknown keys refused.
class HeaderParser {
 public:
  HeaderParser(std::string_view s, std::string_view source) : s_(s), source_(source) {}

  void Parse(std::string& descr, bool& fortran, std::vector<std::size_t>& shape) {
    bool have_descr = false, have_fortran = false, have_shape = false;
    Expect('{');
    while (true) {
      Skip();
      if (Peek() == '}') { ++i_; break; }
      const std::string key = String();
      Expect(':');
      if (key == "descr") descr = String(), have_descr = true;
      else if (key == "fortran_order") fortran = Bool(), have_fortran = true;
      else if (key == "shape") shape = Tuple(), have_shape = true;
      else Error("unknown header key '" + key + "'");
      Skip();
      if (Peek() == ',') { ++i_; continue; }
      Expect('}');
      break;
    }
    if (!have_descr || !have_fortran || !have_shape)
      Error("header lacks one of 'descr', 'fortran_order', 'shape'");
  }

 private:
  [[noreturn]] void Error(const std::string& what) const { Fail(source_, ": .npy header: ", what); }
  void Skip() { while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\t')) ++i_; }
  char Peek() { Skip(); return i_ < s_.size() ? s_[i_] : '\0'; }
  void Expect(char c) {
    if (Peek() != c) Error(std::string("expected '") + c + "'");
    ++i_;
  }
  std::string String() {
    const char q = Peek();
    if (q != '\'' && q != '"') Error("expected a quoted string");
    ++i_;
    const std::size_t end = s_.find(q, i_);
    if (end == std::string_view::npos) Error("unterminated string");
    std::string out(s_.substr(i_, end - i_));
    i_ = end + 1;
    return out;
  }
  bool Bool() {
    Skip();
    if (s_.substr(i_, 4) == "True") { i_ += 4; return true; }
    if (s_.substr(i_, 5) == "False") { i_ += 5; return false; }
    Error("fortran_order must be True or False");
  }
  std::vector<std::size_t> Tuple() {
    Expect('(');
    std::vector<std::size_t> dims;
    while (true) {
      if (Peek() == ')') { ++i_; break; }
      std::size_t j = i_;
      while (j < s_.size() && s_[j] >= '0' && s_[j] <= '9') ++j;
      const auto v = detail::ParseInt(s_.substr(i_, j - i_));
      if (!v || *v < 0) Error("shape entries must be non-negative integers");
      dims.push_back(static_cast<std::size_t>(*v));
      if (dims.size() > kMaxNdim) Error("more than 32 dimensions");
      i_ = j;
      if (Peek() == ',') { ++i_; continue; }
      Expect(')');
      break;
    }
    return dims;
  }

  std::string_view s_;
  std::string_view source_;
  std::size_t i_ = 0;
};

std::optional<std::size_t> Product(const std::vector<std::size_t>& shape) {
  std::size_t n = 1;
  for (std::size_t d : shape) {
    const auto m = detail::MulSize(n, d);
    if (!m) return std::nullopt;
    n = *m;
  }
  return n;
}

// C-order index order of a Fortran-order array: out[c_index] = in[f_index].
std::vector<std::size_t> FortranToC(const std::vector<std::size_t>& shape, std::size_t n) {
  std::vector<std::size_t> perm(n);
  const std::size_t nd = shape.size();
  std::vector<std::size_t> idx(nd, 0);
  std::vector<std::size_t> fstride(nd, 1);
  for (std::size_t k = 1; k < nd; ++k) fstride[k] = fstride[k - 1] * shape[k - 1];
  for (std::size_t c = 0; c < n; ++c) {
    std::size_t f = 0;
    for (std::size_t k = 0; k < nd; ++k) f += idx[k] * fstride[k];
    perm[c] = f;
    for (std::size_t k = nd; k-- > 0;) {  // increment the C-order multi-index
      if (++idx[k] < shape[k]) break;
      idx[k] = 0;
    }
  }
  return perm;
}

template <typename S>
S LoadAs(const std::byte* p) {
  S v;
  std::memcpy(&v, p, sizeof(S));
  return v;
}

// Exact conversion of one stored value to T; false when the value has no exact T counterpart
// (float64 -> float32 is the one rounding conversion allowed).
template <typename T>
bool ConvertOne(const Descr& d, const std::byte* p, T& out) {
  if (d.kind == 'f') {
    const double v = d.size == 4 ? static_cast<double>(LoadAs<float>(p)) : LoadAs<double>(p);
    if constexpr (std::is_floating_point_v<T>) {
      if (d.size == 8 && sizeof(T) == 4) {
        out = static_cast<T>(v);  // documented rounding
        return true;
      }
      out = static_cast<T>(v);
      return true;
    } else {
      return false;  // float -> integer is never implied
    }
  }
  if (d.kind == 'b') {
    out = static_cast<T>(LoadAs<std::uint8_t>(p) != 0);
    return true;
  }
  if (d.kind == 'i' || d.kind == 'u') {
    // Go through the widest type of the same signedness, then check the round trip.
    if (d.kind == 'i') {
      std::int64_t v = 0;
      switch (d.size) {
        case 1: v = LoadAs<std::int8_t>(p); break;
        case 2: v = LoadAs<std::int16_t>(p); break;
        case 4: v = LoadAs<std::int32_t>(p); break;
        default: v = LoadAs<std::int64_t>(p); break;
      }
      if constexpr (std::is_integral_v<T>) {
        if (v < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
            (v > 0 && static_cast<std::uint64_t>(v) > static_cast<std::uint64_t>(std::numeric_limits<T>::max())))
          return false;
        out = static_cast<T>(v);
        return true;
      } else {
        out = static_cast<T>(v);
        return std::abs(static_cast<double>(out)) < 9.2e18 && static_cast<std::int64_t>(out) == v;
      }
    } else {
      std::uint64_t v = 0;
      switch (d.size) {
        case 1: v = LoadAs<std::uint8_t>(p); break;
        case 2: v = LoadAs<std::uint16_t>(p); break;
        case 4: v = LoadAs<std::uint32_t>(p); break;
        default: v = LoadAs<std::uint64_t>(p); break;
      }
      if constexpr (std::is_integral_v<T>) {
        if (v > static_cast<std::uint64_t>(std::numeric_limits<T>::max())) return false;
        out = static_cast<T>(v);
        return true;
      } else {
        out = static_cast<T>(v);
        return static_cast<double>(out) < 1.8e19 && static_cast<std::uint64_t>(out) == v;
      }
    }
  }
  return false;
}

}  // namespace

std::size_t NpyArray::NumElements() const { return Product(shape).value_or(0); }

std::size_t NpyArray::ItemSize() const {
  const auto d = ParseDescr(dtype);
  return d ? d->first.size : 0;
}

void NpyArray::Check(std::string_view source) const {
  const auto d = ParseDescr(dtype);
  DINEMO_CHECK(d.has_value(), source, ": unsupported dtype '", dtype, "'");
  const auto n = Product(shape);
  DINEMO_CHECK(n.has_value(), source, ": shape overflows");
  const auto bytes = detail::MulSize(*n, d->first.size);
  DINEMO_CHECK(bytes && *bytes == data.size(), source, ": ", data.size(), " data bytes for ",
               *n, " items of dtype ", dtype);
}

NpyArray ParseNpy(std::span<const std::byte> bytes, std::string_view source) {
  DINEMO_CHECK(bytes.size() >= 10, source, ": too short for a .npy file (", bytes.size(), " bytes)");
  DINEMO_CHECK(std::memcmp(bytes.data(), "\x93NUMPY", 6) == 0, source,
               ": not a .npy file (bad magic)");
  const auto major = static_cast<unsigned>(bytes[6]);
  DINEMO_CHECK(major >= 1 && major <= 3, source, ": unsupported .npy format version ", major, ".",
               static_cast<unsigned>(bytes[7]));
  std::size_t header_len = 0, start = 0;
  if (major == 1) {
    header_len = static_cast<std::size_t>(bytes[8]) | (static_cast<std::size_t>(bytes[9]) << 8);
    start = 10;
  } else {
    DINEMO_CHECK(bytes.size() >= 12, source, ": truncated .npy header");
    std::uint32_t len = 0;
    std::memcpy(&len, bytes.data() + 8, 4);
    header_len = len;
    start = 12;
  }
  DINEMO_CHECK(header_len <= bytes.size() - start, source, ": header of ", header_len,
               " bytes runs past the end of the file (", bytes.size(), " bytes)");
  const std::string_view header(reinterpret_cast<const char*>(bytes.data() + start), header_len);

  NpyArray a;
  HeaderParser(header, source).Parse(a.dtype, a.fortran_order, a.shape);
  const auto d = ParseDescr(a.dtype);
  DINEMO_CHECK(d.has_value(), source, ": unsupported dtype '", a.dtype.substr(0, 32),
               "' (supported: little-endian f4 f8 i1-i8 u1-u8 b1 U S)");
  a.dtype = d->second;
  const auto n = Product(a.shape);
  const auto nbytes = n ? detail::MulSize(*n, d->first.size) : std::nullopt;
  DINEMO_CHECK(nbytes.has_value(), source, ": shape overflows");
  const std::size_t data_at = start + header_len;
  DINEMO_CHECK(*nbytes <= bytes.size() - data_at, source, ": truncated: the shape needs ", *nbytes,
               " data bytes, the file has ", bytes.size() - data_at);
  DINEMO_CHECK(*nbytes == bytes.size() - data_at, source, ": ", bytes.size() - data_at - *nbytes,
               " unexpected bytes after the array data");
  a.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(data_at), bytes.end());
  return a;
}

std::string SerializeNpy(const NpyArray& array) {
  array.Check("SerializeNpy");
  std::string dict = "{'descr': '" + array.dtype + "', 'fortran_order': " +
                     (array.fortran_order ? "True" : "False") + ", 'shape': (";
  for (std::size_t k = 0; k < array.shape.size(); ++k) {
    dict += std::to_string(array.shape[k]);
    if (k + 1 < array.shape.size() || array.shape.size() == 1) dict += ",";
    if (k + 1 < array.shape.size()) dict += " ";
  }
  dict += "), }";
  // numpy pads the header with spaces and a final newline so the data start is 64-aligned.
  const bool v2 = dict.size() + 1 + 10 > 65535;
  const std::size_t prefix = v2 ? 12 : 10;
  const std::size_t total = ((prefix + dict.size() + 1 + 63) / 64) * 64;
  dict.append(total - prefix - dict.size() - 1, ' ');
  dict += '\n';
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(v2 ? 2 : 1);
  out += '\0';
  const std::size_t hl = dict.size();
  if (v2) {
    const auto l = static_cast<std::uint32_t>(hl);
    out.append(reinterpret_cast<const char*>(&l), 4);
  } else {
    out += static_cast<char>(hl & 0xff);
    out += static_cast<char>((hl >> 8) & 0xff);
  }
  out += dict;
  out.append(reinterpret_cast<const char*>(array.data.data()), array.data.size());
  return out;
}

NpyArray ReadNpy(const fs::path& path) {
  const auto bytes = ReadFileBytes(path);
  return ParseNpy(bytes, path.string());
}

void WriteNpy(const fs::path& path, const NpyArray& array) {
  array.Check(path.string());
  WriteFileAtomic(path, SerializeNpy(array));
}

template <NpyElement T>
std::vector<T> NpyAs(const NpyArray& array, std::string_view source) {
  array.Check(source);
  const Descr d = ParseDescr(array.dtype)->first;
  DINEMO_CHECK(d.kind != 'U' && d.kind != 'S', source, ": dtype ", array.dtype,
               " is a string, not a number");
  const std::size_t n = array.NumElements();
  std::vector<T> out(n);
  const std::vector<std::size_t> perm =
      array.fortran_order && array.shape.size() > 1 ? FortranToC(array.shape, n) : std::vector<std::size_t>{};
  for (std::size_t c = 0; c < n; ++c) {
    const std::size_t src = perm.empty() ? c : perm[c];
    if (!ConvertOne<T>(d, array.data.data() + src * d.size, out[c]))
      Fail(source, ": item ", c, " of dtype ", array.dtype, " does not convert exactly to ",
           NpyDescr<T>());
  }
  return out;
}

template <NpyElement T>
std::vector<T> ReadNpyAs(const fs::path& path, std::vector<std::size_t>* shape) {
  const NpyArray a = ReadNpy(path);
  if (shape) *shape = a.shape;
  return NpyAs<T>(a, path.string());
}

template <NpyElement T>
void WriteNpy(const fs::path& path, std::span<const T> values, std::vector<std::size_t> shape) {
  const auto n = Product(shape);
  DINEMO_CHECK(n && *n == values.size(), path.string(), ": ", values.size(),
               " values do not fill the shape");
  NpyArray a;
  a.dtype = std::string(NpyDescr<T>());
  a.shape = std::move(shape);
  a.data.resize(values.size_bytes());
  if (!values.empty()) std::memcpy(a.data.data(), values.data(), values.size_bytes());
  WriteNpy(path, a);
}

#define DINEMO_NPY_INSTANTIATE(T)                                                              \
  template std::vector<T> NpyAs<T>(const NpyArray&, std::string_view);                          \
  template std::vector<T> ReadNpyAs<T>(const fs::path&, std::vector<std::size_t>*);             \
  template void WriteNpy<T>(const fs::path&, std::span<const T>, std::vector<std::size_t>);
DINEMO_NPY_INSTANTIATE(float)
DINEMO_NPY_INSTANTIATE(double)
DINEMO_NPY_INSTANTIATE(std::int32_t)
DINEMO_NPY_INSTANTIATE(std::uint8_t)
DINEMO_NPY_INSTANTIATE(std::int64_t)
DINEMO_NPY_INSTANTIATE(std::uint16_t)
#undef DINEMO_NPY_INSTANTIATE

FeatureMap<float> ReadFeatureMapNpy(const fs::path& path, bool channels_first) {
  std::vector<std::size_t> shape;
  std::vector<float> v = ReadNpyAs<float>(path, &shape);
  const std::string layout = channels_first ? "(D, H, W) or (1, D, H, W)" : "(H, W, D) or (1, H, W, D)";
  if (shape.size() == 4) {
    DINEMO_CHECK(shape[0] == 1, path.string(), ": a 4-d feature map needs batch size 1, got ", shape[0]);
    shape.erase(shape.begin());
  }
  DINEMO_CHECK(shape.size() == 3, path.string(), ": feature map must be ", layout, ", got ",
               shape.size(), " dimensions");
  for (std::size_t s : shape)
    DINEMO_CHECK(s > 0 && s <= static_cast<std::size_t>(INT32_MAX), path.string(),
                 ": feature map dimensions must be in 1..2^31-1");
  const int a = static_cast<int>(shape[0]), b = static_cast<int>(shape[1]), c = static_cast<int>(shape[2]);
  FeatureMap<float> map = channels_first ? FeatureMap<float>::FromChannelsFirst(a, b, c, v)
                                         : FeatureMap<float>(a, b, c, std::move(v));
  map.Check(path.string());
  return map;
}

void WriteFeatureMapNpy(const fs::path& path, const FeatureMap<float>& map) {
  DINEMO_CHECK(map.NumPixels() > 0, path.string(), ": empty feature map");
  WriteNpy<float>(path, map.values(),
                  {static_cast<std::size_t>(map.height()), static_cast<std::size_t>(map.width()),
                   static_cast<std::size_t>(map.dim())});
}

std::string NpyString(const NpyArray& array, std::string_view source) {
  array.Check(source);
  const Descr d = ParseDescr(array.dtype)->first;
  DINEMO_CHECK(d.kind == 'U' || d.kind == 'S', source, ": dtype ", array.dtype, " is not a string");
  DINEMO_CHECK(array.NumElements() == 1, source, ": expected one string, got ", array.NumElements());
  std::string out;
  if (d.kind == 'S') {
    out.assign(reinterpret_cast<const char*>(array.data.data()), d.count);
  } else {
    for (std::size_t k = 0; k < d.count; ++k) {
      const auto cp = LoadAs<std::uint32_t>(array.data.data() + 4 * k);
      DINEMO_CHECK(cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF), source,
                   ": invalid code point in a string");
      if (cp < 0x80) {
        out += static_cast<char>(cp);
      } else if (cp < 0x800) {
        out += static_cast<char>(0xC0 | (cp >> 6));
        out += static_cast<char>(0x80 | (cp & 0x3F));
      } else if (cp < 0x10000) {
        out += static_cast<char>(0xE0 | (cp >> 12));
        out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
        out += static_cast<char>(0x80 | (cp & 0x3F));
      } else {
        out += static_cast<char>(0xF0 | (cp >> 18));
        out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
        out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
        out += static_cast<char>(0x80 | (cp & 0x3F));
      }
    }
  }
  while (!out.empty() && out.back() == '\0') out.pop_back();
  return out;
}

}  // namespace dinemo::io
