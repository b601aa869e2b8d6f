#include "dinemo/onnx/onnx_extractor.hpp"

#include <utility>

#include "net.hpp"

namespace dinemo::onnx {

struct OnnxExtractor::Impl {
  detail::Net net;
};

OnnxExtractor::OnnxExtractor(OnnxExtractorOptions options) : options_(std::move(options)) {
  options_.Check();
  impl_ = std::make_unique<Impl>(Impl{detail::Net(options_.net, "OnnxExtractor")});
  if (options_.probe) {
    const auto& p = options_.preprocess;
    const int h = p.resize == ResizePolicy::kFitStride ? 16 * p.stride : p.input_height;
    const int w = p.resize == ResizePolicy::kFitStride ? 16 * p.stride : p.input_width;
    const std::vector<float> zeros(static_cast<std::size_t>(3) * h * w, 0.0f);
    (void)ToFeatureMapChecked(Forward(zeros, h, w), h, w);
  }
}

OnnxExtractor::~OnnxExtractor() = default;
OnnxExtractor::OnnxExtractor(OnnxExtractor&&) noexcept = default;
OnnxExtractor& OnnxExtractor::operator=(OnnxExtractor&&) noexcept = default;

std::vector<float> OnnxExtractor::Preprocess(const ImageViewU8& image) const {
  return detail::PreprocessFast(image, options_.preprocess);
}

Tensor OnnxExtractor::Forward(std::span<const float> blob, int height, int width) {
  return impl_->net.Forward(blob, height, width);
}

FeatureMap<float> OnnxExtractor::ToFeatureMapChecked(const Tensor& output, int input_height,
                                                     int input_width) {
  FeatureMap<float> fm = ToFeatureMap(output, input_height, input_width);
  dim_ = fm.dim();
  return fm;
}

FeatureMap<float> OnnxExtractor::ToFeatureMap(const Tensor& output, int input_height,
                                              int input_width) const {
  const std::string& path = options_.net.model_path;
  const int s = Stride();
  const int want_h = input_height / s, want_w = input_width / s;
  DINEMO_CHECK(output.shape.size() == 4 && output.shape[0] == 1, "OnnxExtractor: ", path,
               " output has shape ", detail::ShapeString(output.shape), ", expected rank 4 (1, D, ",
               want_h, ", ", want_w, ") for a ", input_height, "x", input_width, " input at stride ",
               s);
  const int d = output.shape[1], h = output.shape[2], w = output.shape[3];
  DINEMO_CHECK(h == want_h && w == want_w, "OnnxExtractor: ", path, " output has shape ",
               detail::ShapeString(output.shape), ", expected (1, D, ", want_h, ", ", want_w,
               ") for a ", input_height, "x", input_width, " input at stride ", s,
               " (wrong stride, or a file exported for another resolution?)");
  DINEMO_CHECK(options_.expected_dim == 0 || d == options_.expected_dim, "OnnxExtractor: ", path,
               " output has ", d, " channels, expected_dim is ", options_.expected_dim);
  DINEMO_CHECK(dim_ == 0 || d == dim_, "OnnxExtractor: ", path, " output has ", d,
               " channels, earlier outputs had ", dim_);
  DINEMO_CHECK(output.data.size() == output.NumElements(), "OnnxExtractor: output data size mismatch");
  FeatureMap<float> fm = FeatureMap<float>::FromChannelsFirst(d, h, w, output.data, s);
  fm.Check("OnnxExtractor output of " + path);
  if (options_.normalize) fm.Normalize();
  return fm;
}

FeatureMap<float> OnnxExtractor::Extract(const ImageViewU8& image) {
  CheckImage(image, "OnnxExtractor::Extract(" + options_.net.model_path + ")");
  const auto [h, w] = options_.preprocess.InputSize(image.height, image.width);
  return ToFeatureMapChecked(Forward(Preprocess(image), h, w), h, w);
}

}  // namespace dinemo::onnx
