#pragma once
// Helpers shared by the io implementation units (not installed).

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace dinemo::io::detail {

inline std::string LowerExtension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

/// Whole-token number parses (no trailing garbage); nullopt on failure.
inline std::optional<double> ParseDouble(std::string_view s) {
  double v = 0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}
inline std::optional<std::int64_t> ParseInt(std::string_view s) {
  std::int64_t v = 0;
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

/// The shortest decimal text that parses back to exactly `v`.
inline std::string ShortestDouble(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return {buf, r.ptr};
}

/// Refuses MAT-file bytes whose counts matio would trust beyond the bytes that hold them
/// (mat5_check.cpp): every array's dimensions against its data, every struct's and cell's
/// element count against its element's size, nesting, and the inflated size of compressed
/// elements (at most `max_inflated` bytes in all). Only level-5 files (version 0x0100) pass;
/// sparse, object, function and opaque arrays are refused. dinemo::Error naming `source`.
void CheckMat5Structure(const std::vector<std::byte>& bytes, const std::string& source, std::size_t max_inflated);

/// a·b, or nullopt on size_t overflow.
inline std::optional<std::size_t> MulSize(std::size_t a, std::size_t b) {
  if (a != 0 && b > SIZE_MAX / a) return std::nullopt;
  return a * b;
}

/// RFC 4648 base64 (with '=' padding) of `in`.
inline std::string Base64Encode(std::string_view in) {
  static constexpr char kTable[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(in[i]) << 16) |
                       (static_cast<unsigned char>(in[i + 1]) << 8) | static_cast<unsigned char>(in[i + 2]);
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += kTable[(v >> 6) & 63];
    out += kTable[v & 63];
  }
  if (i < in.size()) {
    unsigned v = static_cast<unsigned char>(in[i]) << 16;
    if (i + 1 < in.size()) v |= static_cast<unsigned char>(in[i + 1]) << 8;
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += i + 1 < in.size() ? kTable[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

/// The bytes of canonical base64 text as Base64Encode writes it (length a multiple of 4, '='
/// only as the last one or two characters), or nullopt for anything else.
inline std::optional<std::string> Base64Decode(std::string_view in) {
  if (in.size() % 4 != 0) return std::nullopt;
  const auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::size_t pad = 0;
  if (!in.empty() && in.back() == '=') pad = in.size() >= 2 && in[in.size() - 2] == '=' ? 2 : 1;
  std::string out;
  out.reserve(in.size() / 4 * 3);
  for (std::size_t i = 0; i < in.size(); i += 4) {
    const bool last = i + 4 == in.size();
    unsigned v = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const bool padded = last && k >= 4 - pad;
      const int d = padded ? 0 : value(in[i + k]);
      if (d < 0) return std::nullopt;
      v = (v << 6) | static_cast<unsigned>(d);
    }
    const std::size_t n = last ? 3 - pad : 3;
    for (std::size_t k = 0; k < n; ++k) out += static_cast<char>((v >> (16 - 8 * k)) & 255);
  }
  return out;
}

/// Refuses (dinemo::Error naming `source` and `what`) a file name that is empty, absolute, holds a
/// NUL or leaves the model's folder through "..": the rule for every file a model names
/// (glTF buffers and images, OBJ material libraries and textures).
void CheckRelativeModelPath(const std::string& name, const std::string& source, const std::string& what);

}  // namespace dinemo::io::detail
