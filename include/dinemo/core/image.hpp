#pragma once
/// \file
/// Borrowed RGB image views (no ownership; the pixels stay with the caller).

#include <cstddef>
#include <cstdint>
#include <span>

namespace dinemo {

/// Borrowed H×W×3 RGB image, row-major, channels interleaved (what stb and OpenCV give after
/// BGR→RGB). `Pixel` is std::uint8_t (0..255) or float (0..1).
template <typename Pixel>
struct ImageView {
  std::span<const Pixel> data;  ///< H·W·3 values
  int height = 0;
  int width = 0;

  [[nodiscard]] const Pixel* At(int r, int c) const {
    return data.data() + (static_cast<std::size_t>(r) * width + c) * 3;
  }
};

using ImageViewU8 = ImageView<std::uint8_t>;
using ImageViewF = ImageView<float>;

}  // namespace dinemo
