#pragma once
/// \file
/// Foreground masks: DINeMo fixes the foreground from a segmentation mask before optimising.
/// Masks come from any tool as a PNG (read with dinemo::io, turned into a mask by MaskFromImage and
/// served by FixedMask) or from an ONNX segmentation model (OnnxSegmenter). Both satisfy the
/// Segmenter concept, the same adapter pattern as FeatureExtractor. Header-only, OpenCV-free.

#include <algorithm>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/image.hpp"

namespace dinemo::onnx {

/// H×W binary mask, row-major; 1 = object (foreground), 0 = background.
struct ForegroundMask {
  int height = 0;
  int width = 0;
  std::vector<std::uint8_t> data;  ///< H·W values in {0, 1}

  [[nodiscard]] bool At(int r, int c) const {
    return data[static_cast<std::size_t>(r) * width + c] != 0;
  }
  [[nodiscard]] double ForegroundFraction() const {
    if (data.empty()) return 0.0;
    return static_cast<double>(std::count(data.begin(), data.end(), std::uint8_t{1})) /
           static_cast<double>(data.size());
  }
  void Check(const std::string& source = "ForegroundMask") const {
    DINEMO_CHECK(height > 0 && width > 0, source, ": shape must be positive, got ", height, "x",
                 width);
    DINEMO_CHECK(data.size() == static_cast<std::size_t>(height) * width, source, ": ",
                 data.size(), " values for ", height, "x", width);
  }

  /// The mask on a feature grid of `stride` (grid = floor(H/stride) × floor(W/stride)): a cell is
  /// foreground when at least `min_fraction` of the image pixels it covers are.
  [[nodiscard]] ForegroundMask OnGrid(int stride, double min_fraction = 0.5) const {
    Check();
    DINEMO_CHECK(stride > 0 && height >= stride && width >= stride, "ForegroundMask::OnGrid: stride ",
                 stride, " does not fit a ", height, "x", width, " mask");
    ForegroundMask g{height / stride, width / stride, {}};
    g.data.assign(static_cast<std::size_t>(g.height) * g.width, 0);
    for (int r = 0; r < g.height; ++r)
      for (int c = 0; c < g.width; ++c) {
        int n = 0;
        for (int y = r * stride; y < (r + 1) * stride; ++y)
          for (int x = c * stride; x < (c + 1) * stride; ++x) n += At(y, x) ? 1 : 0;
        g.data[static_cast<std::size_t>(r) * g.width + c] =
            n >= min_fraction * stride * stride ? 1 : 0;
      }
    return g;
  }
};

/// A mask from an image written by any tool (a PNG read with dinemo::io::ReadImage): a pixel is
/// foreground when its brightest channel is ≥ `threshold` (so white-on-black and coloured masks work).
[[nodiscard]] inline ForegroundMask MaskFromImage(const ImageViewU8& image, int threshold = 128) {
  DINEMO_CHECK(image.height > 0 && image.width > 0 &&
                   image.data.size() == static_cast<std::size_t>(image.height) * image.width * 3,
               "MaskFromImage: expected an H×W×3 8-bit image, got ", image.height, "x", image.width,
               " with ", image.data.size(), " values");
  DINEMO_CHECK(threshold >= 1 && threshold <= 255, "MaskFromImage: threshold must be in 1..255, got ",
               threshold);
  ForegroundMask m{image.height, image.width, {}};
  m.data.resize(static_cast<std::size_t>(image.height) * image.width);
  for (std::size_t p = 0; p < m.data.size(); ++p) {
    const std::uint8_t v = std::max({image.data[3 * p], image.data[3 * p + 1], image.data[3 * p + 2]});
    m.data[p] = v >= threshold ? 1 : 0;
  }
  return m;
}

/// A mask from an H×W foreground-probability map: foreground where p > threshold.
[[nodiscard]] inline ForegroundMask MaskFromProbability(std::span<const float> probability, int height,
                                                        int width, float threshold = 0.5f) {
  DINEMO_CHECK(height > 0 && width > 0 &&
                   probability.size() == static_cast<std::size_t>(height) * width,
               "MaskFromProbability: ", probability.size(), " values for ", height, "x", width);
  ForegroundMask m{height, width, {}};
  m.data.resize(probability.size());
  for (std::size_t p = 0; p < probability.size(); ++p) m.data[p] = probability[p] > threshold ? 1 : 0;
  return m;
}

/// A segmenter maps an RGB image to a foreground mask of the same size.
template <typename S>
concept Segmenter = requires(S& s, const ImageViewU8& image) {
  { s.Segment(image) } -> std::same_as<ForegroundMask>;
};

/// A precomputed mask (e.g. a PNG from SAM2 or an annotation tool) behind the Segmenter interface.
class FixedMask {
 public:
  explicit FixedMask(ForegroundMask mask) : mask_(std::move(mask)) { mask_.Check("FixedMask"); }
  [[nodiscard]] ForegroundMask Segment(const ImageViewU8& image) const {
    DINEMO_CHECK(image.height == mask_.height && image.width == mask_.width, "FixedMask: the mask is ",
                 mask_.height, "x", mask_.width, " but the image is ", image.height, "x", image.width);
    return mask_;
  }

 private:
  ForegroundMask mask_;
};

static_assert(Segmenter<FixedMask>);

}  // namespace dinemo::onnx
