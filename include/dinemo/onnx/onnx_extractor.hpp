#pragma once
/// \file
/// OnnxExtractor: a FeatureExtractor over an ONNX backbone run by OpenCV DNN (cv::dnn::Net).
///
/// The header is OpenCV-free (the net lives behind a pointer to an implementation in
/// src/onnx/), so consumers only link dinemo::onnx. Export DINOv2 for it with
/// scripts/export_dinov2_onnx.py; docs/backbones.md says what OpenCV 4.6 cannot run.

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "dinemo/core/image.hpp"
#include "dinemo/features/feature_extractor.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/onnx/preprocess.hpp"

namespace dinemo::onnx {

/// Options of an OpenCV DNN session, shared by the extractor and the segmenter.
struct NetOptions {
  std::string model_path;   ///< the .onnx file
  std::string output_name;  ///< which output to take; empty = the graph's (first) output
  int threads = 0;          ///< cv::setNumThreads before each forward (process-wide); 0 = leave as is
  /// OpenCV's layer fusion. On by default (faster); it silently miscomputes MatMul(a, b) followed
  /// by Mul(scalar) in 4.6, which scripts/export_dinov2_onnx.py never emits. Turn it off for
  /// foreign graphs until they are checked against onnxruntime.
  bool enable_fusion = true;

  void Check(const std::string& source) const {
    DINEMO_CHECK(!model_path.empty(), source, ": model_path is empty");
    DINEMO_CHECK(threads >= 0, source, ": threads must be >= 0, got ", threads);
  }
};

struct OnnxExtractorOptions {
  NetOptions net;
  PreprocessOptions preprocess;  ///< its `stride` is also the feature stride (14 for DINOv2)
  bool normalize = true;         ///< L2-normalise every pixel's feature (what the likelihood wants)
  int expected_dim = 0;          ///< feature dimension the output must have; 0 = any
  /// Run one forward on a zero image at construction, so a graph OpenCV imports but cannot
  /// execute, or an output of the wrong rank, fails at load time and Dim() is known.
  bool probe = true;

  void Check() const {
    net.Check("OnnxExtractorOptions.net");
    preprocess.Check("OnnxExtractorOptions.preprocess");
    DINEMO_CHECK(expected_dim >= 0, "OnnxExtractorOptions: expected_dim must be >= 0");
  }
};

/// image (H, W, 3) → (1, 3, H', W') network input blob, with OpenCV (float bilinear resize).
/// The fast path of PreprocessNaive (preprocess.hpp), which the tests compare it with.
[[nodiscard]] std::vector<float> Preprocess(const ImageViewU8& image, const PreprocessOptions& options);

class OnnxExtractor {
 public:
  /// Loads the model; throws dinemo::Error naming the file when it is missing, not ONNX, cannot be
  /// imported by OpenCV, or (with probe) gives an output that is not (1, D, H/stride, W/stride).
  explicit OnnxExtractor(OnnxExtractorOptions options);
  ~OnnxExtractor();
  OnnxExtractor(OnnxExtractor&&) noexcept;
  OnnxExtractor& operator=(OnnxExtractor&&) noexcept;
  OnnxExtractor(const OnnxExtractor&) = delete;
  OnnxExtractor& operator=(const OnnxExtractor&) = delete;

  /// image (H, W, 3) RGB → features (H'/s, W'/s, D), (H', W') the network input size.
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewU8& image);

  /// The network input for `image`: (1, 3, H', W') float blob (OpenCV fast path).
  [[nodiscard]] std::vector<float> Preprocess(const ImageViewU8& image) const;
  /// Runs the network on a (1, 3, H', W') blob; returns the selected output as is.
  [[nodiscard]] Tensor Forward(std::span<const float> blob, int height, int width);
  /// (1, D, h, w) network output → FeatureMap (h, w, D), checking rank and size against the input.
  [[nodiscard]] FeatureMap<float> ToFeatureMap(const Tensor& output, int input_height,
                                               int input_width) const;

  [[nodiscard]] int Stride() const { return options_.preprocess.stride; }
  /// Feature dimension: known after the probe (or the first Extract); 0 before.
  [[nodiscard]] int Dim() const { return dim_; }
  [[nodiscard]] const OnnxExtractorOptions& options() const { return options_; }

 private:
  struct Impl;
  /// ToFeatureMap, then records the dimension.
  FeatureMap<float> ToFeatureMapChecked(const Tensor& output, int input_height, int input_width);

  OnnxExtractorOptions options_;
  int dim_ = 0;
  std::unique_ptr<Impl> impl_;
};

static_assert(FeatureExtractor<OnnxExtractor>);

}  // namespace dinemo::onnx
