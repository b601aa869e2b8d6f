#pragma once
/// \file
/// 8-bit images: PNG / JPEG in, PNG / JPEG out.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/image.hpp"

namespace dinemo::io {

/// An owned 8-bit image, row-major, channels interleaved: pixel (r, c) channel k is at
/// pixels[(r·width + c)·channels + k]. channels: 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA.
struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<std::uint8_t> pixels;

  /// Borrowed RGB view (channels must be 3).
  [[nodiscard]] ImageViewU8 View() const {
    DINEMO_CHECK(channels == 3, "Image::View: needs an RGB image, this one has ", channels,
                 " channels");
    Check("Image::View");
    return {pixels, height, width};
  }
  /// Throws unless sizes are positive, channels in 1..4 and pixels.size() matches.
  void Check(std::string_view source = "image") const {
    DINEMO_CHECK(width > 0 && height > 0, source, ": image size must be positive, got ", width, "x",
                 height);
    DINEMO_CHECK(channels >= 1 && channels <= 4, source, ": channels must be 1..4, got ",
                 channels);
    DINEMO_CHECK(pixels.size() == static_cast<std::size_t>(width) * height * channels, source,
                 ": ", pixels.size(), " bytes for ", width, "x", height, "x", channels);
  }
};

/// Decodes PNG or JPEG via stb_image (other formats are refused). `desired_channels` 0 keeps the
/// file's channels, 1..4 converts. Images over 2^26 pixels (8192 × 8192) are refused from the
/// header, before decoding.
[[nodiscard]] Image ReadImage(const std::filesystem::path& path, int desired_channels = 0);

/// ReadImage of bytes already in memory (an image inside a glTF buffer, say); errors name `source`.
[[nodiscard]] Image DecodeImage(std::span<const std::byte> bytes, int desired_channels, const std::string& source);

/// `image` resampled to width × height (stb_image_resize: Mitchell filter down, cubic up, clamped
/// edges, in sRGB space). Sizes must be in 1..65536.
[[nodiscard]] Image ResizeImage(const Image& image, int width, int height);

/// Lossless PNG, atomically.
void WritePng(const std::filesystem::path& path, const Image& image);

/// Baseline JPEG, quality 1..100, atomically (an alpha channel is dropped: JPEG has none).
void WriteJpeg(const std::filesystem::path& path, const Image& image, int quality = 90);

}  // namespace dinemo::io
