#pragma once
/// \file
/// A dense extractor that needs no model: multi-scale colour and gradient-orientation histograms.
///
/// Output: stride 8, D = 128, one unit vector per 8×8 cell. Cell (r, c) covers image pixels
/// rows [8r, 8r + 8) × columns [8c, 8c + 8); the map is floor(H/8) × floor(W/8) (pixels past the
/// last full cell only serve as gradient neighbours).
///
/// Per pixel (RGB in [0, 1], luma Y = 0.299 R + 0.587 G + 0.114 B, borders clamped):
///   - orientation: g = (Y(x+1) − Y(x−1), Y(y+1) − Y(y−1)), |g| soft-binned (linear, circular)
///     into 16 signed bins, bin k centred at −π + 2πk/16 — signed, so a left-facing edge is not a
///     right-facing one;
///   - colour: 8 bins, the trilinear weights of (R, G, B) on the corners of the RGB cube
///     (index 4i + 2j + k for corner (i, j, k)); they sum to 1 per pixel;
///   - hue: chroma max − min soft-binned (linear, circular) into 8 hue bins at hue 6k/8 (hexcone).
/// Per cell and scale, the 32 bins are summed over a window of (2ρ + 1)² cells centred on the cell,
/// ρ ∈ {0, 1, 2, 4} (8, 24, 40, 72 px), clipped to the map. Each of the 4 × 3 blocks is divided by
/// sqrt(|block|² + (ε · pixels in window)²) (the ε term keeps flat regions from amplifying noise
/// into a direction), weighted, and the 128-vector is L2-normalised.
/// Layout: dims [32 s, 32 s + 16) orientation, [32 s + 16, 32 s + 24) colour, [32 s + 24, 32 s + 32)
/// hue, for scale s = 0..3.
///
/// `ClassicalExtractor::Extract` (cell histograms + separable box sums) and
/// its naive twin in tests/features/classical_naive.hpp (every window summed pixel by pixel)
/// compute the same function; tests compare them.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string_view>
#include <type_traits>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/core/feature_map.hpp"

namespace dinemo {

struct ClassicalFeatureOptions {
  /// Block normaliser floor per pixel of the window (in luma-gradient / chroma units).
  float epsilon = 0.01f;
  /// Weights of the orientation, colour and hue blocks before the final normalisation.
  float orientation_weight = 1.0f;
  float colour_weight = 1.0f;
  float hue_weight = 1.0f;

  void Check(std::string_view source = "ClassicalFeatureOptions") const {
    DINEMO_CHECK(std::isfinite(epsilon) && epsilon > 0, source, ".epsilon must be > 0, got ",
                 epsilon);
    for (float w : {orientation_weight, colour_weight, hue_weight}) {
      DINEMO_CHECK(std::isfinite(w) && w >= 0, source, ": block weights must be >= 0, got ", w);
    }
    DINEMO_CHECK(orientation_weight + colour_weight + hue_weight > 0, source,
                 ": at least one block weight must be positive");
  }
};

namespace classical_detail {

inline constexpr int kStride = 8;
inline constexpr int kOrientationBins = 16;
inline constexpr int kColourBins = 8;
inline constexpr int kHueBins = 8;
inline constexpr int kBinsPerScale = kOrientationBins + kColourBins + kHueBins;  // 32
inline constexpr std::array<int, 4> kRadii = {0, 1, 2, 4};                       // in cells
inline constexpr int kDim = kBinsPerScale * static_cast<int>(kRadii.size());      // 128

/// RGB in [0, 1] of a pixel, from uint8 or float storage.
template <typename Pixel>
inline void Rgb(const ImageView<Pixel>& im, int r, int c, float rgb[3]) {
  const Pixel* p = im.At(r, c);
  for (int k = 0; k < 3; ++k) {
    if constexpr (std::is_same_v<Pixel, std::uint8_t>) {
      rgb[k] = static_cast<float>(p[k]) * (1.0f / 255.0f);
    } else {
      rgb[k] = static_cast<float>(p[k]);
    }
  }
}

template <typename Pixel>
inline float Luma(const ImageView<Pixel>& im, int r, int c) {
  float rgb[3];
  Rgb(im, std::clamp(r, 0, im.height - 1), std::clamp(c, 0, im.width - 1), rgb);
  return 0.299f * rgb[0] + 0.587f * rgb[1] + 0.114f * rgb[2];
}

/// Soft (linear, circular) vote of `weight` at position t ∈ [0, n) bins.
inline void CircularVote(float t, float weight, int n, float* bins) {
  const float ft = std::floor(t);
  const float frac = t - ft;
  int b0 = static_cast<int>(ft) % n;
  if (b0 < 0) b0 += n;
  bins[b0] += weight * (1.0f - frac);
  bins[(b0 + 1) % n] += weight * frac;
}

/// Adds the 32 per-pixel bins of pixel (r, c) given its gradient and colour to `bins`.
inline void PixelVotes(float gx, float gy, const float rgb[3], float* bins) {
  const float mag = std::sqrt(gx * gx + gy * gy);
  if (mag > 0.0f) {
    const float a = std::atan2(gy, gx);  // (−π, π]
    const float t = (a + std::numbers::pi_v<float>) * (kOrientationBins / (2.0f * std::numbers::pi_v<float>));
    CircularVote(t, mag, kOrientationBins, bins);
  }
  float* colour = bins + kOrientationBins;
  const float r = rgb[0], g = rgb[1], b = rgb[2];
  const float wr[2] = {1.0f - r, r}, wg[2] = {1.0f - g, g}, wb[2] = {1.0f - b, b};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) colour[4 * i + 2 * j + k] += wr[i] * wg[j] * wb[k];
  const float mx = std::max({r, g, b}), mn = std::min({r, g, b});
  const float chroma = mx - mn;
  if (chroma > 0.0f) {
    float h;  // hexcone hue in [0, 6)
    if (mx == r) {
      h = (g - b) / chroma;
      if (h < 0.0f) h += 6.0f;
    } else if (mx == g) {
      h = (b - r) / chroma + 2.0f;
    } else {
      h = (r - g) / chroma + 4.0f;
    }
    CircularVote(h * (kHueBins / 6.0f), chroma, kHueBins, bins + kOrientationBins + kColourBins);
  }
}

/// Block normalisation and final L2 normalisation of one 128-vector (in place).
/// `pixels[s]` = image pixels in the window of scale s.
template <typename T>
inline void NormalizeDescriptor(T* d, const std::array<double, 4>& pixels,
                                const ClassicalFeatureOptions& o) {
  static constexpr int kOffsets[4] = {0, kOrientationBins, kOrientationBins + kColourBins,
                                      kBinsPerScale};
  const T weights[3] = {T(o.orientation_weight), T(o.colour_weight), T(o.hue_weight)};
  T total = 0;
  for (std::size_t s = 0; s < kRadii.size(); ++s) {
    const T floor = T(o.epsilon) * T(pixels[s]);
    for (int blk = 0; blk < 3; ++blk) {
      T* v = d + kBinsPerScale * s + kOffsets[blk];
      const int n = kOffsets[blk + 1] - kOffsets[blk];
      T sq = 0;
      for (int i = 0; i < n; ++i) sq += v[i] * v[i];
      const T scale = weights[blk] / std::sqrt(sq + floor * floor);
      for (int i = 0; i < n; ++i) {
        v[i] *= scale;
        total += v[i] * v[i];
      }
    }
  }
  if (total > T(0)) {
    const T inv = T(1) / std::sqrt(total);
    for (int i = 0; i < kDim; ++i) d[i] *= inv;
  }
}

template <typename Pixel>
inline void CheckImage(const ImageView<Pixel>& im, std::string_view source) {
  DINEMO_CHECK(im.height >= kStride && im.width >= kStride, source, ": image ", im.height, "x",
               im.width, " is smaller than one ", kStride, "x", kStride, " cell");
  DINEMO_CHECK(im.data.size() == static_cast<std::size_t>(im.height) * im.width * 3, source,
               ": image data has ", im.data.size(), " values, expected H*W*3 = ",
               static_cast<std::size_t>(im.height) * im.width * 3);
}

}  // namespace classical_detail

/// The built-in extractor (see the file comment). Satisfies `FeatureExtractor`; reusable
/// buffers make repeated calls allocation-free apart from the returned map.
class ClassicalExtractor {
 public:
  using Options = ClassicalFeatureOptions;
  static constexpr int kDim = classical_detail::kDim;
  static constexpr int kStride = classical_detail::kStride;

  ClassicalExtractor() = default;
  explicit ClassicalExtractor(const Options& options) : options_(options) { options_.Check(); }

  [[nodiscard]] static constexpr int Stride() { return kStride; }
  [[nodiscard]] static constexpr int Dim() { return kDim; }
  [[nodiscard]] const Options& options() const { return options_; }

  /// image H×W×3 → map floor(H/8)×floor(W/8)×128, stride 8, unit rows.
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewU8& image) { return Run(image); }
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewF& image) { return Run(image); }

 private:
  template <typename Pixel>
  FeatureMap<float> Run(const ImageView<Pixel>& im) {
    using namespace classical_detail;
    CheckImage(im, "ClassicalExtractor::Extract");
    const int hc = im.height / kStride, wc = im.width / kStride;
    const int gh = hc * kStride, gw = wc * kStride;
    const std::size_t ncell = static_cast<std::size_t>(hc) * wc;

    // Luma of the grid rows plus one neighbour row/column each side (clamped), so the gradient
    // reads no image pixel twice.
    const int lw = gw + 2, lh = gh + 2;
    luma_.resize(static_cast<std::size_t>(lw) * lh);
    for (int r = -1; r <= gh; ++r)
      for (int c = -1; c <= gw; ++c)
        luma_[static_cast<std::size_t>(r + 1) * lw + (c + 1)] = Luma(im, r, c);

    // Cell histograms: hc×wc×32.
    cells_.assign(ncell * kBinsPerScale, 0.0f);
    for (int r = 0; r < gh; ++r) {
      const float* up = &luma_[static_cast<std::size_t>(r) * lw + 1];
      const float* mid = up + lw;
      const float* down = mid + lw;
      float* row_cells = &cells_[static_cast<std::size_t>(r / kStride) * wc * kBinsPerScale];
      for (int c = 0; c < gw; ++c) {
        float rgb[3];
        Rgb(im, r, c, rgb);
        PixelVotes(mid[c + 1] - mid[c - 1], down[c] - up[c], rgb,
                   row_cells + static_cast<std::size_t>(c / kStride) * kBinsPerScale);
      }
    }

    // Separable box sums per scale (direct sums, no prefix-sum cancellation), written into the
    // output map, then normalised.
    FeatureMap<float> out(hc, wc, kDim, kStride);
    float* o = out.data();
    rows_.resize(ncell * kBinsPerScale);
    for (std::size_t s = 0; s < kRadii.size(); ++s) {
      const int rho = kRadii[s];
      for (int r = 0; r < hc; ++r) {
        for (int c = 0; c < wc; ++c) {
          float* dst = &rows_[(static_cast<std::size_t>(r) * wc + c) * kBinsPerScale];
          std::fill(dst, dst + kBinsPerScale, 0.0f);
          for (int cc = std::max(0, c - rho); cc <= std::min(wc - 1, c + rho); ++cc) {
            const float* src = &cells_[(static_cast<std::size_t>(r) * wc + cc) * kBinsPerScale];
            for (int b = 0; b < kBinsPerScale; ++b) dst[b] += src[b];
          }
        }
      }
      for (int r = 0; r < hc; ++r) {
        for (int c = 0; c < wc; ++c) {
          float* dst = o + (static_cast<std::size_t>(r) * wc + c) * kDim + kBinsPerScale * s;
          for (int rr = std::max(0, r - rho); rr <= std::min(hc - 1, r + rho); ++rr) {
            const float* src = &rows_[(static_cast<std::size_t>(rr) * wc + c) * kBinsPerScale];
            for (int b = 0; b < kBinsPerScale; ++b) dst[b] += src[b];
          }
        }
      }
    }
    for (int r = 0; r < hc; ++r) {
      for (int c = 0; c < wc; ++c) {
        std::array<double, 4> pixels{};
        for (std::size_t s = 0; s < kRadii.size(); ++s) {
          const int rho = kRadii[s];
          const int nr = std::min(hc - 1, r + rho) - std::max(0, r - rho) + 1;
          const int nc = std::min(wc - 1, c + rho) - std::max(0, c - rho) + 1;
          pixels[s] = static_cast<double>(nr) * nc * kStride * kStride;
        }
        NormalizeDescriptor(o + (static_cast<std::size_t>(r) * wc + c) * kDim, pixels, options_);
      }
    }
    return out;
  }

  Options options_{};
  std::vector<float> luma_, cells_, rows_;
};

}  // namespace dinemo
