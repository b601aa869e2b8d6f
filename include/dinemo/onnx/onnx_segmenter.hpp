#pragma once
/// \file
/// OnnxSegmenter: an ONNX segmentation model (OpenCV DNN) → foreground probability → mask, behind
/// the Segmenter concept. The probability map is resized back to the image size (bilinear).

#include <memory>
#include <string>
#include <vector>

#include "dinemo/core/image.hpp"
#include "dinemo/onnx/onnx_extractor.hpp"
#include "dinemo/onnx/preprocess.hpp"
#include "dinemo/onnx/segmentation.hpp"

namespace dinemo::onnx {

/// What the selected output channel holds.
enum class ScoreKind {
  kProbability,  ///< already in [0, 1] (a Sigmoid at the end of the graph)
  kLogit,        ///< apply a sigmoid
  kSoftmax,      ///< (1, K, h, w) class scores: softmax over K, take `channel`
};

struct OnnxSegmenterOptions {
  NetOptions net;
  PreprocessOptions preprocess;  ///< e.g. 1024×1024, mean 0.5 / std 1 for ISNet-style models
  ScoreKind kind = ScoreKind::kProbability;
  int channel = 0;         ///< foreground channel of a (1, K, h, w) output
  float threshold = 0.5f;  ///< foreground where probability > threshold

  void Check() const {
    net.Check("OnnxSegmenterOptions.net");
    preprocess.Check("OnnxSegmenterOptions.preprocess");
    DINEMO_CHECK(channel >= 0, "OnnxSegmenterOptions: channel must be >= 0, got ", channel);
    DINEMO_CHECK(threshold > 0.0f && threshold < 1.0f,
                 "OnnxSegmenterOptions: threshold must be in (0, 1), got ", threshold);
  }
};

class OnnxSegmenter {
 public:
  explicit OnnxSegmenter(OnnxSegmenterOptions options);
  ~OnnxSegmenter();
  OnnxSegmenter(OnnxSegmenter&&) noexcept;
  OnnxSegmenter& operator=(OnnxSegmenter&&) noexcept;
  OnnxSegmenter(const OnnxSegmenter&) = delete;
  OnnxSegmenter& operator=(const OnnxSegmenter&) = delete;

  /// image (H, W, 3) → foreground probability (H, W), row-major.
  [[nodiscard]] std::vector<float> Probability(const ImageViewU8& image);
  /// Probability thresholded at options().threshold.
  [[nodiscard]] ForegroundMask Segment(const ImageViewU8& image);
  /// The network-resolution probability (h, w) of a (1, K, h, w) or (1, h, w) output.
  [[nodiscard]] std::vector<float> OutputProbability(const Tensor& output) const;

  [[nodiscard]] const OnnxSegmenterOptions& options() const { return options_; }

 private:
  struct Impl;
  OnnxSegmenterOptions options_;
  std::unique_ptr<Impl> impl_;
};

static_assert(Segmenter<OnnxSegmenter>);

}  // namespace dinemo::onnx
