#pragma once
/// \file
/// The FeatureExtractor concept: how users bring their backbone.
///
/// An extractor maps an RGB image to a dense FeatureMap with a known stride. The library is
/// generic over it (PoseEstimator, pseudo-labelling, correspondence); backbones behind ONNX,
/// PyTorch-exported .npy files and the built-in classical extractor all satisfy it.

#include <concepts>

#include "dinemo/core/image.hpp"
#include "dinemo/core/feature_map.hpp"

namespace dinemo {


/// A feature extractor: `Extract(image)` returns a FeatureMap<float> whose stride() is the
/// extractor's `Stride()` and whose dim() is `Dim()` (fixed or known after construction).
template <typename E>
concept FeatureExtractor = requires(E& e, const E& ce, const ImageViewU8& image) {
  { e.Extract(image) } -> std::same_as<FeatureMap<float>>;
  { ce.Stride() } -> std::convertible_to<int>;
  { ce.Dim() } -> std::convertible_to<int>;
};

}  // namespace dinemo
