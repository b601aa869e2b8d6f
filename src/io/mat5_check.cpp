// The structure check of MAT-file level 5 bytes before matio reads them (internal.hpp).
//
// Layout (MathWorks, "MAT-File Format", level 5): a 128-byte header (text, subsystem offset,
// version 0x0100, endian indicator "IM"), then data elements. Each element has an 8-byte tag
// (type, byte count) or a small-element tag (count in the upper 16 bits, up to 4 bytes of data
// in the tag's second word), and its data padded to 8 bytes. miCOMPRESSED holds one zlib stream
// of a further element. An miMATRIX holds sub-elements: array flags (the class in the low byte),
// dimensions, name, then by class: the real (and imaginary) part; for a cell, one miMATRIX per
// element; for a struct, the field-name length, the field names, and one miMATRIX per element
// and field.
//
// matio sizes its allocations from the dimensions and field counts alone (an 8 GiB block for
// a struct whose dims claim 2^30 elements), so every count is checked against the bytes that
// must hold it: n elements of a numeric array need n values in its data, and each struct or
// cell element needs at least an 8-byte tag.
#include <zlib.h>

#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "dinemo/core/error.hpp"
#include "internal.hpp"

namespace dinemo::io::detail {
namespace {

constexpr std::uint32_t kMiInt8 = 1, kMiInt32 = 5, kMiUint32 = 6, kMiMatrix = 14, kMiCompressed = 15, kMiUtf8 = 16,
                        kMiUtf16 = 17, kMiUtf32 = 18;
constexpr int kMaxDepth = 32;
constexpr int kMaxRank = 32;
constexpr std::size_t kMaxFields = 4096;

/// Bytes per value of a numeric data type (0: not a numeric type).
std::size_t TypeSize(std::uint32_t type) {
  switch (type) {
    case 1: case 2: case kMiUtf8: return 1;     // int8, uint8, utf8
    case 3: case 4: case kMiUtf16: return 2;    // int16, uint16, utf16
    case 5: case 6: case 7: case kMiUtf32: return 4;  // int32, uint32, single, utf32
    case 9: case 12: case 13: return 8;         // double, int64, uint64
    default: return 0;
  }
}

struct Element {
  std::uint32_t type = 0;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
};

class Checker {
 public:
  Checker(const std::string& source, bool swap, std::size_t max_inflated)
      : source_(source), swap_(swap), inflate_budget_(max_inflated) {}

  /// Walks the top-level elements of [p, end).
  void TopLevel(const std::uint8_t* p, const std::uint8_t* end) {
    while (p < end) {
      const Element e = Next(p, end, "a top-level element");
      if (e.type == kMiCompressed) {
        const std::vector<std::uint8_t> inner = Inflate(e);
        const std::uint8_t* q = inner.data();
        const std::uint8_t* inner_end = q + inner.size();
        while (q < inner_end) Variable(Next(q, inner_end, "a compressed element"));
      } else {
        Variable(e);
      }
    }
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const { ::dinemo::Fail(source_, ": not a valid MAT v5 file: ", what); }

  std::uint32_t U32(const std::uint8_t* p) const {
    std::uint32_t v = 0;
    std::memcpy(&v, p, 4);
    return swap_ ? __builtin_bswap32(v) : v;
  }

  /// The element at p (a tag and its data, padded to 8 bytes unless compressed); advances p.
  Element Next(const std::uint8_t*& p, const std::uint8_t* end, const char* what) const {
    const auto left = static_cast<std::size_t>(end - p);
    if (left < 8) Fail(std::string(what) + " is cut short (" + std::to_string(left) + " bytes for its tag)");
    const std::uint32_t first = U32(p);
    Element e;
    if ((first >> 16) != 0) {  // small element: the data sit in the tag's second word
      e.type = first & 0xFFFFu;
      e.size = first >> 16;
      if (e.size > 4) Fail(std::string(what) + " is a small element of " + std::to_string(e.size) + " bytes (at most 4)");
      e.data = p + 4;
      p += 8;
      return e;
    }
    e.type = first;
    e.size = U32(p + 4);
    e.data = p + 8;
    if (e.size > left - 8)
      Fail(std::string(what) + " declares " + std::to_string(e.size) + " bytes, " + std::to_string(left - 8) +
           " remain");
    std::size_t advance = 8 + e.size;
    if (e.type != kMiCompressed) advance = std::min(left, (advance + 7) & ~std::size_t{7});
    p += advance;
    return e;
  }

  std::vector<std::uint8_t> Inflate(const Element& e) {
    std::vector<std::uint8_t> out;
    z_stream z{};
    if (inflateInit(&z) != Z_OK) Fail("zlib could not start");
    z.next_in = const_cast<Bytef*>(e.data);
    z.avail_in = static_cast<uInt>(std::min<std::size_t>(e.size, std::numeric_limits<uInt>::max()));
    std::array<std::uint8_t, 65536> chunk{};
    int rc = Z_OK;
    while (rc != Z_STREAM_END) {
      z.next_out = chunk.data();
      z.avail_out = static_cast<uInt>(chunk.size());
      rc = inflate(&z, Z_NO_FLUSH);
      if (rc != Z_OK && rc != Z_STREAM_END) {
        inflateEnd(&z);
        Fail("a compressed element is not a valid zlib stream");
      }
      const std::size_t got = chunk.size() - z.avail_out;
      if (got > inflate_budget_) {
        inflateEnd(&z);
        Fail("its compressed elements inflate to more than the limit of the reader");
      }
      inflate_budget_ -= got;
      out.insert(out.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(got));
      if (rc == Z_OK && got == 0 && z.avail_in == 0) {
        inflateEnd(&z);
        Fail("a compressed element ends before its zlib stream does");
      }
    }
    inflateEnd(&z);
    return out;
  }

  void Variable(const Element& e) {
    if (e.type != kMiMatrix) return;  // other top-level elements carry no array matio would size
    Matrix(e, 0);
  }

  /// Checks one miMATRIX element (an array of any class) and, recursively, what it holds.
  void Matrix(const Element& m, int depth) {
    if (depth > kMaxDepth) Fail("arrays nested deeper than " + std::to_string(kMaxDepth));
    if (m.size == 0) return;  // an empty array (a struct field left empty)
    const std::uint8_t* p = m.data;
    const std::uint8_t* end = m.data + m.size;
    const Element flags = Next(p, end, "an array's flags");
    if (flags.type != kMiUint32 || flags.size < 4) Fail("an array's flags are not uint32");
    const std::uint32_t klass = U32(flags.data) & 0xFFu;
    const bool complex = (U32(flags.data) & 0x800u) != 0;
    const Element dims = Next(p, end, "an array's dimensions");
    if (dims.type != kMiInt32 || dims.size % 4 != 0) Fail("an array's dimensions are not int32");
    const std::size_t rank = dims.size / 4;
    if (rank < 2 || rank > kMaxRank) Fail("an array of rank " + std::to_string(rank));
    std::size_t count = 1;
    for (std::size_t d = 0; d < rank; ++d) {
      const auto dim = static_cast<std::int32_t>(U32(dims.data + 4 * d));
      if (dim < 0) Fail("an array with a negative dimension");
      const auto product = MulSize(count, static_cast<std::size_t>(dim));
      if (!product) Fail("an array whose dimensions overflow");
      count = *product;
    }
    const Element name = Next(p, end, "an array's name");
    if (name.type != kMiInt8) Fail("an array's name is not int8");
    const std::string array_name(reinterpret_cast<const char*>(name.data), name.size);
    const std::string label = array_name.empty() ? std::string("an array") : "array '" + array_name + "'";
    const auto remaining = [&] { return static_cast<std::size_t>(end - p); };
    const auto claims = [&](std::size_t n, const char* unit, std::size_t room) {
      Fail(label + " claims " + std::to_string(n) + " " + unit + "; its element holds room for " +
           std::to_string(room));
    };

    switch (klass) {
      case 1: {  // cell: one miMATRIX per element
        if (count > remaining() / 8) claims(count, "cells", remaining() / 8);
        for (std::size_t i = 0; i < count; ++i) {
          const Element c = Next(p, end, "a cell");
          if (c.type != kMiMatrix) Fail(label + " holds a cell that is not an array");
          Matrix(c, depth + 1);
        }
        return;
      }
      case 2: {  // struct: field-name length, names, then element × field arrays
        const Element len = Next(p, end, "a struct's field-name length");
        if (len.type != kMiInt32 || len.size != 4) Fail(label + ": its field-name length is not one int32");
        const auto name_len = static_cast<std::int32_t>(U32(len.data));
        const Element names = Next(p, end, "a struct's field names");
        if (names.type != kMiInt8) Fail(label + ": its field names are not int8");
        if (names.size == 0) return;
        if (name_len <= 0 || names.size % static_cast<std::size_t>(name_len) != 0)
          Fail(label + ": field names of " + std::to_string(names.size) + " bytes do not split into names of " +
               std::to_string(name_len));
        const std::size_t fields = names.size / static_cast<std::size_t>(name_len);
        if (fields > kMaxFields) Fail(label + " has " + std::to_string(fields) + " fields (at most 4096)");
        const auto slots = MulSize(count, fields);
        if (!slots || *slots > remaining() / 8) claims(count, "elements", fields == 0 ? 0 : remaining() / 8 / fields);
        for (std::size_t i = 0; i < *slots; ++i) {
          const Element f = Next(p, end, "a struct field");
          if (f.type != kMiMatrix) Fail(label + " holds a field that is not an array");
          Matrix(f, depth + 1);
        }
        return;
      }
      case 4: case 6: case 7: case 8: case 9: case 10: case 11: case 12: case 13: case 14: case 15: {
        // char and the numeric classes: the real part, then the imaginary part if complex
        for (int part = 0; part < (complex ? 2 : 1); ++part) {
          if (count == 0 && p == end) return;
          const Element data = Next(p, end, "an array's data");
          const std::size_t size = TypeSize(data.type);
          if (size == 0) Fail(label + "'s data have type " + std::to_string(data.type) + ", not a numeric type");
          // UTF-8 text takes at least one byte per character.
          if (count > data.size / size) claims(count, "values", data.size / size);
        }
        return;
      }
      default:
        Fail(label + " is of class " + std::to_string(klass) +
             " (sparse, object, function or opaque), which this reader does not take");
    }
  }

  const std::string& source_;
  bool swap_;
  std::size_t inflate_budget_;
};

}  // namespace

void CheckMat5Structure(const std::vector<std::byte>& bytes, const std::string& source, std::size_t max_inflated) {
  if (bytes.size() < 128) ::dinemo::Fail(source, ": not a MAT v5 file (", bytes.size(), " bytes, less than its header)");
  const auto* b = reinterpret_cast<const std::uint8_t*>(bytes.data());
  bool swap = false;
  if (b[126] == 'I' && b[127] == 'M') {
    swap = std::endian::native != std::endian::little;
  } else if (b[126] == 'M' && b[127] == 'I') {
    swap = std::endian::native == std::endian::little;
  } else {
    ::dinemo::Fail(source, ": not a MAT v5 file (no endian indicator; MAT v4 and v7.3 (HDF5) files are not read)");
  }
  std::uint16_t version = 0;
  std::memcpy(&version, b + 124, 2);
  if (swap) version = __builtin_bswap16(version);
  if (version != 0x0100)
    ::dinemo::Fail(source, ": MAT file version ", version, " is not read (only level 5, version 256; v7.3 files are HDF5)");
  Checker(source, swap, max_inflated).TopLevel(b + 128, b + bytes.size());
}

}  // namespace dinemo::io::detail
