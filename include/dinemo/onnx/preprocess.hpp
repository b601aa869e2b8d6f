#pragma once
/// \file
/// Image → network input blob: resize policy, scale, mean/std, channel order. Header-only and
/// OpenCV-free: the options are shared by OnnxExtractor and OnnxSegmenter. The OpenCV fast path
/// (src/onnx/) is tested against naive twins in tests/onnx/preprocess_naive.hpp.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/image.hpp"

namespace dinemo::onnx {

/// How the image is brought to the network's input size.
enum class ResizePolicy {
  kStretch,    ///< bilinear resize to input_height × input_width (aspect ratio not kept)
  kNone,       ///< the image must already be input_height × input_width
  kFitStride,  ///< keep the image size, rounded down to a multiple of `stride` by resizing
               ///< (fully-convolutional networks only; ViT files have a baked resolution)
};

/// Channel order the network expects (dinemo images are RGB).
enum class ChannelOrder { kRGB, kBGR };

struct PreprocessOptions {
  int input_height = 224;  ///< network input rows (kStretch, kNone)
  int input_width = 224;   ///< network input columns (kStretch, kNone)
  ResizePolicy resize = ResizePolicy::kStretch;
  int stride = 14;               ///< size multiple for kFitStride
  float scale = 1.0f / 255.0f;   ///< pixel value → [0, 1] before mean/std
  std::array<float, 3> mean{0.485f, 0.456f, 0.406f};  ///< per channel, in RGB order (ImageNet)
  std::array<float, 3> std{0.229f, 0.224f, 0.225f};   ///< per channel, in RGB order (ImageNet)
  ChannelOrder channels = ChannelOrder::kRGB;

  void Check(const std::string& source = "PreprocessOptions") const {
    if (resize != ResizePolicy::kFitStride) {
      DINEMO_CHECK(input_height > 0 && input_width > 0, source,
                   ": input_height/input_width must be positive, got ", input_height, "x",
                   input_width);
    }
    DINEMO_CHECK(stride > 0, source, ": stride must be positive, got ", stride);
    DINEMO_CHECK(std::isfinite(scale) && scale > 0.0f, source, ": scale must be positive");
    for (int c = 0; c < 3; ++c) {
      DINEMO_CHECK(std::isfinite(mean[c]), source, ": mean[", c, "] is not finite");
      DINEMO_CHECK(std::isfinite(std[c]) && std[c] > 0.0f, source, ": std[", c,
                   "] must be positive, got ", std[c]);
    }
  }

  /// Network input size (rows, cols) for an image of `height` × `width`.
  [[nodiscard]] std::array<int, 2> InputSize(int height, int width) const {
    switch (resize) {
      case ResizePolicy::kFitStride:
        DINEMO_CHECK(height >= stride && width >= stride, "PreprocessOptions: image ", height, "x",
                     width, " is smaller than one stride (", stride, ")");
        return {height / stride * stride, width / stride * stride};
      case ResizePolicy::kNone:
        DINEMO_CHECK(height == input_height && width == input_width,
                     "PreprocessOptions: resize policy kNone needs a ", input_height, "x",
                     input_width, " image, got ", height, "x", width);
        return {input_height, input_width};
      case ResizePolicy::kStretch:
        break;
    }
    return {input_height, input_width};
  }
};

/// A dense float tensor, row-major (C order), as a network returns it.
struct Tensor {
  std::vector<int> shape;
  std::vector<float> data;

  [[nodiscard]] std::size_t NumElements() const {
    std::size_t n = 1;
    for (int s : shape) n *= static_cast<std::size_t>(s);
    return n;
  }
};

/// Throws unless `image` is a non-empty H×W×3 view whose span holds exactly H·W·3 values.
template <typename Pixel>
void CheckImage(const ImageView<Pixel>& image, const std::string& source) {
  DINEMO_CHECK(image.height > 0 && image.width > 0, source, ": expected a non-empty H×W×3 image, got ",
               image.height, "x", image.width);
  const std::size_t want = static_cast<std::size_t>(image.height) * image.width * 3;
  DINEMO_CHECK(image.data.size() == want, source, ": expected an H×W×3 8-bit RGB image (", want,
               " values for ", image.height, "x", image.width, "), got ", image.data.size(),
               " values");
}

}  // namespace dinemo::onnx
