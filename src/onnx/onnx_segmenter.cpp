#include "dinemo/onnx/onnx_segmenter.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <utility>

#include "net.hpp"

namespace dinemo::onnx {

struct OnnxSegmenter::Impl {
  detail::Net net;
};

OnnxSegmenter::OnnxSegmenter(OnnxSegmenterOptions options) : options_(std::move(options)) {
  options_.Check();
  impl_ = std::make_unique<Impl>(Impl{detail::Net(options_.net, "OnnxSegmenter")});
}

OnnxSegmenter::~OnnxSegmenter() = default;
OnnxSegmenter::OnnxSegmenter(OnnxSegmenter&&) noexcept = default;
OnnxSegmenter& OnnxSegmenter::operator=(OnnxSegmenter&&) noexcept = default;

std::vector<float> OnnxSegmenter::OutputProbability(const Tensor& output) const {
  const std::string& path = options_.net.model_path;
  const auto& sh = output.shape;
  DINEMO_CHECK((sh.size() == 4 || sh.size() == 3) && sh[0] == 1, "OnnxSegmenter: ", path,
               " output has shape ", detail::ShapeString(sh), ", expected (1, K, h, w) or (1, h, w)");
  const int k = sh.size() == 4 ? sh[1] : 1;
  const int h = sh[sh.size() - 2], w = sh[sh.size() - 1];
  DINEMO_CHECK(options_.channel < k, "OnnxSegmenter: ", path, " output has ", k,
               " channels, channel ", options_.channel, " was asked for");
  DINEMO_CHECK(options_.kind != ScoreKind::kSoftmax || k >= 2, "OnnxSegmenter: ", path,
               " softmax scores need K >= 2 channels, output has ", k);
  const std::size_t plane = static_cast<std::size_t>(h) * w;
  std::vector<float> p(plane);
  const float* base = output.data.data();
  for (std::size_t i = 0; i < plane; ++i) {
    const float v = base[options_.channel * plane + i];
    float q = v;
    if (options_.kind == ScoreKind::kLogit) {
      q = 1.0f / (1.0f + std::exp(-v));
    } else if (options_.kind == ScoreKind::kSoftmax) {
      float m = base[i];
      for (int c = 1; c < k; ++c) m = std::max(m, base[c * plane + i]);
      float z = 0.0f;
      for (int c = 0; c < k; ++c) z += std::exp(base[c * plane + i] - m);
      q = std::exp(v - m) / z;
    }
    DINEMO_CHECK(std::isfinite(q), "OnnxSegmenter: ", path, " output value ", i, " is not finite");
    p[i] = q;
  }
  return p;
}

std::vector<float> OnnxSegmenter::Probability(const ImageViewU8& image) {
  CheckImage(image, "OnnxSegmenter::Probability(" + options_.net.model_path + ")");
  const auto [h, w] = options_.preprocess.InputSize(image.height, image.width);
  const Tensor out = impl_->net.Forward(detail::PreprocessFast(image, options_.preprocess), h, w);
  std::vector<float> p = OutputProbability(out);
  const int oh = out.shape[out.shape.size() - 2], ow = out.shape[out.shape.size() - 1];
  if (oh == image.height && ow == image.width) return p;
  cv::Mat src(oh, ow, CV_32F, p.data()), dst;
  cv::resize(src, dst, cv::Size(image.width, image.height), 0.0, 0.0, cv::INTER_LINEAR);
  const float* d = dst.ptr<float>();
  return {d, d + dst.total()};
}

ForegroundMask OnnxSegmenter::Segment(const ImageViewU8& image) {
  return MaskFromProbability(Probability(image), image.height, image.width, options_.threshold);
}

}  // namespace dinemo::onnx
