#pragma once
/// \file
/// TfjsCnnExtractor: a FeatureExtractor over a CNN read from a TF.js layers model and run natively
/// (cnn_graph.hpp), e.g. nsfwjs' pretrained MobileNetV2 fetched by scripts/fetch_models.
///
/// Extract(image H×W×3) gives an h×w×D map with h = floor(H / s), w = floor(W / s), s = Stride();
/// feature pixel (r, c) covers image pixels [r·s, (r+1)·s) × [c·s, (c+1)·s). The image's last
/// H − h·s rows and W − w·s columns (fewer than s) are dropped; the kept h·s × w·s part is
/// upsampled by `input_scale` (bilinear, pixel centres aligned), scaled to the model's input range
/// and run up to the last requested layer. Each layer's activation is resampled bilinearly onto
/// the grid of the finest requested layer (pixel centres aligned), L2-normalised per pixel, and
/// the parts are concatenated in the order requested; every output pixel is then unit length
/// (all-zero pixels stay zero). docs/backbones.md has the model, its layers and the identity.

#include <memory>
#include <string>
#include <vector>

#include "dinemo/backbone/forward_progress.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/features/feature_extractor.hpp"

namespace dinemo::backbone {

class CnnGraph;

/// How 8-bit RGB becomes the network's input.
enum class InputRange {
  kZeroOne,      ///< x / 255: what nsfwjs feeds its MobileNetV2 (and what its BN statistics fit)
  kMinusOneOne,  ///< x / 127.5 − 1: keras.applications.mobilenet_v2.preprocess_input
};

struct TfjsCnnOptions {
  /// The model.json of a TF.js layers model (scripts/fetch_models writes
  /// build/models/mobilenet_v2/model.json, or under $DINEMO_MODELS_DIR).
  std::string model_path;
  /// Layers whose activations are the features, concatenated in this order. MobileNetV2:
  /// block_5_add (stride 8, 32 channels), block_12_add (16, 96), block_15_add (32, 160), ...
  std::vector<std::string> layers{"block_12_add"};
  /// The image is upsampled by this integer factor before the network, so a layer of network
  /// stride n has stride n / input_scale in image pixels (must divide the finest layer's stride).
  int input_scale = 2;
  InputRange input_range = InputRange::kZeroOne;
  /// Threads of one Extract: 1 = the calling thread, 0 = one per core (cnn_kernels.hpp says what
  /// runs in parallel).
  int threads = 1;
  /// Optional: the progress of every Extract's forward pass, per operation of the compiled
  /// network (ForwardProgress), e.g. a progress bar for a large image. Not part of Identity().
  ForwardProgress on_layer;

  /// Throws dinemo::Error naming the field when an option is out of range.
  void Check() const;
};

class TfjsCnnExtractor {
 public:
  /// Reads the model and compiles the forward up to the last requested layer. Throws
  /// dinemo::Error for invalid options, a malformed model (tfjs_model.hpp), an unknown layer, or
  /// an input_scale that does not divide the finest requested layer's stride.
  explicit TfjsCnnExtractor(TfjsCnnOptions options);
  ~TfjsCnnExtractor();
  TfjsCnnExtractor(TfjsCnnExtractor&&) noexcept;
  TfjsCnnExtractor& operator=(TfjsCnnExtractor&&) noexcept;

  /// image H×W×3 → floor(H/s) × floor(W/s) × Dim() unit vectors, stride s = Stride(). Throws
  /// dinemo::Error when the buffer is not H×W×3 or the image is smaller than s (or than the
  /// coarsest layer needs). The network's buffers are reused from call to call, so one object
  /// serves one thread at a time (copies of the model for several threads: one extractor each).
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewU8& image);

  /// Image pixels per feature pixel.
  [[nodiscard]] int Stride() const { return stride_; }
  /// Feature dimension: the sum of the requested layers' channels.
  [[nodiscard]] int Dim() const { return dim_; }
  /// "tfjs:<model folder>@<first 16 hex digits of the SHA-256 of model.json and its shards>:
  /// layers=<a>,<b>:scale=<input_scale>:input=<x/255 | x/127.5-1>" — what a trained neural mesh
  /// stores so that it is only used with the same features.
  [[nodiscard]] const std::string& Identity() const { return identity_; }
  [[nodiscard]] const TfjsCnnOptions& options() const { return options_; }

  /// The network input Extract builds from `image`: (h·s·input_scale) × (w·s·input_scale) × 3
  /// NHWC, row-major. Exposed for tests against other runtimes.
  [[nodiscard]] std::vector<float> NetworkInput(const ImageViewU8& image, int* height, int* width) const;
  /// The compiled network (its outputs are the raw activations of the last Extract).
  [[nodiscard]] const CnnGraph& graph() const { return *graph_; }

 private:
  TfjsCnnOptions options_;
  std::unique_ptr<CnnGraph> graph_;
  int stride_ = 0;
  int dim_ = 0;
  std::string identity_;
  std::vector<float> input_;
};

static_assert(FeatureExtractor<TfjsCnnExtractor>);

}  // namespace dinemo::backbone
