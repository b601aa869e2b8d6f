#pragma once
// Helpers shared by the io implementation units (not installed).

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>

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

/// a·b, or nullopt on size_t overflow.
inline std::optional<std::size_t> MulSize(std::size_t a, std::size_t b) {
  if (a != 0 && b > SIZE_MAX / a) return std::nullopt;
  return a * b;
}

/// Refuses (dinemo::Error naming `source` and `what`) a file name that is empty, absolute, holds a
/// NUL or leaves the model's folder through "..": the rule for every file a model names
/// (glTF buffers and images, OBJ material libraries and textures).
void CheckRelativeModelPath(const std::string& name, const std::string& source, const std::string& what);

}  // namespace dinemo::io::detail
