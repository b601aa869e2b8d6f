#pragma once
/// \file
/// NumPy .npy files (format versions 1, 2 and 3; little-endian; C and Fortran order) and .npz
/// archives (zip of .npy, stored or deflated).
///
/// Raw access keeps any fixed-size dtype (`<f4`, `<f8`, `<i4`, `|u1`, `<i8`, `<u2`, `|b1`, `<U14`,
/// ...) as bytes. Typed access converts to one of the NpyElement types: every conversion must be
/// exact for the values in the file (e.g. uint16 -> int32, int64 -> double for |v| <= 2^53),
/// except float64 -> float32, which rounds (the precision every feature map is used at).

#include <complex>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/feature_map.hpp"

namespace dinemo::io {

/// A raw .npy array: dtype is the numpy descr string normalised to explicit byte order for
/// multi-byte types ("<f4", "<f8", "<i4", "|u1", "<U14", ...); `data` holds prod(shape) items in
/// the stored order (`fortran_order` = column-major).
struct NpyArray {
  std::string dtype;
  std::vector<std::size_t> shape;  ///< empty for a 0-d (scalar) array
  bool fortran_order = false;
  std::vector<std::byte> data;

  /// Number of items, prod(shape) (1 for a 0-d array).
  [[nodiscard]] std::size_t NumElements() const;
  /// Bytes per item from the dtype (4 for "<f4", 56 for "<U14").
  [[nodiscard]] std::size_t ItemSize() const;
  /// Throws dinemo::Error (naming `source`) for an unsupported dtype or a data size that does not
  /// match shape × item size.
  void Check(std::string_view source = "npy array") const;
};

/// Element types of the typed helpers.
template <typename T>
concept NpyElement = std::same_as<T, float> || std::same_as<T, double> ||
                     std::same_as<T, std::int32_t> || std::same_as<T, std::uint8_t> ||
                     std::same_as<T, std::int64_t> || std::same_as<T, std::uint16_t>;

/// The numpy descr of T ("<f4", "<f8", "<i4", "|u1", "<i8", "<u2").
template <NpyElement T>
[[nodiscard]] constexpr std::string_view NpyDescr() {
  if constexpr (std::same_as<T, float>) return "<f4";
  else if constexpr (std::same_as<T, double>) return "<f8";
  else if constexpr (std::same_as<T, std::int32_t>) return "<i4";
  else if constexpr (std::same_as<T, std::uint8_t>) return "|u1";
  else if constexpr (std::same_as<T, std::int64_t>) return "<i8";
  else return "<u2";
}

/// Parses a whole .npy file held in memory (`source` names it in errors).
[[nodiscard]] NpyArray ParseNpy(std::span<const std::byte> bytes, std::string_view source);
/// The .npy file bytes of `array` (format 1.0, or 2.0 when the header needs it).
[[nodiscard]] std::string SerializeNpy(const NpyArray& array);

[[nodiscard]] NpyArray ReadNpy(const std::filesystem::path& path);
void WriteNpy(const std::filesystem::path& path, const NpyArray& array);

/// The items of `array` as T in C (row-major) order; Fortran-ordered data is transposed. Throws
/// when the dtype cannot be converted or a value does not convert exactly (see the file comment).
template <NpyElement T>
[[nodiscard]] std::vector<T> NpyAs(const NpyArray& array, std::string_view source = "npy array");

/// ReadNpy + NpyAs; `shape` (if given) receives the array shape.
template <NpyElement T>
[[nodiscard]] std::vector<T> ReadNpyAs(const std::filesystem::path& path,
                                       std::vector<std::size_t>* shape = nullptr);

/// Writes `values` (C order) with `shape` as a .npy of T's dtype; prod(shape) must equal
/// values.size().
template <NpyElement T>
void WriteNpy(const std::filesystem::path& path, std::span<const T> values,
              std::vector<std::size_t> shape);

/// Reads an (H, W, D) or (1, H, W, D) array, or with `channels_first` a (D, H, W) or (1, D, H, W)
/// one (float32, or float64 rounded to float32). Non-finite values are refused.
[[nodiscard]] FeatureMap<float> ReadFeatureMapNpy(const std::filesystem::path& path,
                                                  bool channels_first = false);
/// Writes an (H, W, D) float32 C-order array.
void WriteFeatureMapNpy(const std::filesystem::path& path, const FeatureMap<float>& map);

/// All members of a .npz archive, keyed by name without the ".npy" suffix.
[[nodiscard]] std::map<std::string, NpyArray> ReadNpz(const std::filesystem::path& path);

/// The UTF-8 text of a 0-d or 1-element "<U.." (UTF-32) or "|S.." array (trailing NULs dropped).
[[nodiscard]] std::string NpyString(const NpyArray& array, std::string_view source = "npy array");

}  // namespace dinemo::io
