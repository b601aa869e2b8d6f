#pragma once
// The naive twin of ClassicalExtractor::Extract (tests and bench_train compare them).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string_view>
#include <type_traits>
#include <vector>

#include "dinemo/features/classical_extractor.hpp"

namespace dinemo {

/// Naive reference twin of ClassicalExtractor::Extract: every window of every cell is summed
/// pixel by pixel from the image, in double. Slow (use small images); for tests only.
template <typename Pixel>
[[nodiscard]] FeatureMap<float> ExtractClassicalFeaturesNaive(
    const ImageView<Pixel>& im, const ClassicalFeatureOptions& options = {}) {
  using namespace classical_detail;
  options.Check();
  CheckImage(im, "ExtractClassicalFeaturesNaive");
  const int hc = im.height / kStride, wc = im.width / kStride;
  FeatureMap<float> out(hc, wc, kDim, kStride);
  std::vector<double> d(kDim);
  for (int r = 0; r < hc; ++r) {
    for (int c = 0; c < wc; ++c) {
      std::fill(d.begin(), d.end(), 0.0);
      std::array<double, 4> pixels{};
      for (std::size_t s = 0; s < kRadii.size(); ++s) {
        const int rho = kRadii[s];
        const int y0 = std::max(0, r - rho) * kStride, y1 = (std::min(hc - 1, r + rho) + 1) * kStride;
        const int x0 = std::max(0, c - rho) * kStride, x1 = (std::min(wc - 1, c + rho) + 1) * kStride;
        pixels[s] = static_cast<double>(y1 - y0) * (x1 - x0);
        for (int y = y0; y < y1; ++y) {
          for (int x = x0; x < x1; ++x) {
            float bins[kBinsPerScale] = {};
            float rgb[3];
            Rgb(im, y, x, rgb);
            PixelVotes(Luma(im, y, x + 1) - Luma(im, y, x - 1), Luma(im, y + 1, x) - Luma(im, y - 1, x),
                       rgb, bins);
            for (int b = 0; b < kBinsPerScale; ++b) d[kBinsPerScale * s + b] += bins[b];
          }
        }
      }
      NormalizeDescriptor(d.data(), pixels, options);
      for (int k = 0; k < kDim; ++k) out.At(r, c)(k) = static_cast<float>(d[k]);
    }
  }
  return out;
}

}  // namespace dinemo
