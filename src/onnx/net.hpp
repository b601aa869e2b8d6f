#pragma once
// Private to dinemo_onnx: the OpenCV DNN session shared by OnnxExtractor and OnnxSegmenter, and the
// OpenCV preprocessing fast path (its naive twin is tests/onnx/preprocess_naive.hpp).

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include <span>
#include <string>
#include <vector>

#include "dinemo/onnx/onnx_extractor.hpp"
#include "dinemo/onnx/preprocess.hpp"

namespace dinemo::onnx::detail {

class Net {
 public:
  /// Loads `options.model_path`; `what` names the caller in error messages.
  Net(const NetOptions& options, std::string what);
  /// blob: (1, 3, height, width) → the selected output.
  Tensor Forward(std::span<const float> blob, int height, int width);
  [[nodiscard]] const std::string& path() const { return options_.model_path; }

 private:
  NetOptions options_;
  std::string what_;
  cv::dnn::Net net_;
};

inline std::string ShapeString(const std::vector<int>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + ")";
}

/// image → (1, 3, H', W') blob with cv::resize (float, INTER_LINEAR).
std::vector<float> PreprocessFast(const ImageViewU8& image, const PreprocessOptions& options);

}  // namespace dinemo::onnx::detail
