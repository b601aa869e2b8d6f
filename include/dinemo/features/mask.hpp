#pragma once
/// \file
/// Object masks at feature-map resolution.

#include <cstdint>
#include <span>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo {

/// Brings an 8-bit mask (non-zero = object) of `width`×`height` to a feature map of
/// `fw`×`fh`: taken as is when the sizes agree; otherwise the mask must be the image of a
/// stride-s map (fw = ⌊width / s⌋, fh = ⌊height / s⌋ for one integer s), and a feature pixel is
/// object when at least half of its s×s image pixels are.
[[nodiscard]] inline std::vector<std::uint8_t> MaskToFeatureMap(std::span<const std::uint8_t> mask, int width,
                                                                int height, int fw, int fh) {
  DINEMO_CHECK(mask.size() == static_cast<std::size_t>(width) * height, "MaskToFeatureMap: ", mask.size(),
               " values for a ", width, "x", height, " mask");
  DINEMO_CHECK(fw > 0 && fh > 0, "MaskToFeatureMap: feature map size must be positive");
  std::vector<std::uint8_t> out(static_cast<std::size_t>(fw) * fh, 0);
  if (width == fw && height == fh) {
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = mask[i] ? 1 : 0;
    return out;
  }
  const int s = width / fw;
  DINEMO_CHECK(s >= 1 && width / s == fw && height / s == fh, "MaskToFeatureMap: a ", width, "x", height,
               " mask is neither the ", fw, "x", fh, " feature map's size nor that of its image at one stride");
  for (int r = 0; r < fh; ++r) {
    for (int c = 0; c < fw; ++c) {
      int n = 0;
      for (int y = r * s; y < (r + 1) * s; ++y)
        for (int x = c * s; x < (c + 1) * s; ++x) n += mask[static_cast<std::size_t>(y) * width + x] != 0;
      out[static_cast<std::size_t>(r) * fw + c] = 2 * n >= s * s ? 1 : 0;
    }
  }
  return out;
}

}  // namespace dinemo
