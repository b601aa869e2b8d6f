#include "net.hpp"

#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace dinemo::onnx::detail {
namespace {

// An ONNX file is a serialised ModelProto; every exporter writes field 1 (ir_version, a varint,
// tag byte 0x08) first. Checking that keeps "not an ONNX file" apart from "OpenCV cannot import".
void CheckLooksLikeOnnx(const std::string& path, const std::string& what) {
  std::error_code ec;
  DINEMO_CHECK(std::filesystem::is_regular_file(path, ec), what, ": model file ", path,
               " does not exist");
  const auto size = std::filesystem::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  char first = 0;
  DINEMO_CHECK(!ec && size >= 16 && in.read(&first, 1), what, ": ", path,
               " is not an ONNX file (expected a serialised onnx.ModelProto, got ", size, " bytes)");
  char first_hex[3] = {};
  std::snprintf(first_hex, sizeof first_hex, "%x", static_cast<unsigned>(static_cast<unsigned char>(first)));
  DINEMO_CHECK(first == 0x08, what, ": ", path,
               " is not an ONNX file (expected a serialised onnx.ModelProto starting with its "
               "ir_version field, first byte is 0x", first_hex, ")");
}

}  // namespace

Net::Net(const NetOptions& options, std::string what) : options_(options), what_(std::move(what)) {
  options_.Check(what_);
  CheckLooksLikeOnnx(options_.model_path, what_);
  try {
    net_ = cv::dnn::readNetFromONNX(options_.model_path);
  } catch (const cv::Exception& e) {
    Fail(what_, ": OpenCV ", CV_VERSION, " cannot import the graph of ", options_.model_path, ": ",
         e.what(), " (docs/backbones.md lists what OpenCV 4.6 cannot run)");
  }
  DINEMO_CHECK(!net_.empty(), what_, ": OpenCV imported an empty network from ", options_.model_path);
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  net_.enableFusion(options_.enable_fusion);
  if (!options_.output_name.empty()) {
    const auto names = net_.getUnconnectedOutLayersNames();
    bool found = net_.getLayerId(options_.output_name) >= 0;
    for (const auto& n : names) found = found || n == options_.output_name;
    if (!found) {
      std::string have;
      for (const auto& n : names) have += (have.empty() ? "" : ", ") + n;
      Fail(what_, ": ", options_.model_path, " has no output named '", options_.output_name,
           "' (graph outputs: ", have, ")");
    }
  }
}

Tensor Net::Forward(std::span<const float> blob, int height, int width) {
  DINEMO_CHECK(height > 0 && width > 0 && blob.size() == static_cast<std::size_t>(3) * height * width,
               what_, ": input blob has ", blob.size(), " values, expected (1, 3, ", height, ", ",
               width, ")");
  if (options_.threads > 0) cv::setNumThreads(options_.threads);
  const int sizes[4] = {1, 3, height, width};
  // OpenCV only reads the input; the const_cast lets it wrap the caller's memory without a copy.
  cv::Mat input(4, sizes, CV_32F, const_cast<float*>(blob.data()));
  cv::Mat out;
  try {
    net_.setInput(input);
    out = options_.output_name.empty() ? net_.forward() : net_.forward(options_.output_name);
  } catch (const cv::Exception& e) {
    Fail(what_, ": OpenCV ", CV_VERSION, " failed to run ", options_.model_path,
         " on a (1, 3, ", height, ", ", width, ") input: ", e.what());
  }
  DINEMO_CHECK(out.type() == CV_32F, what_, ": ", options_.model_path,
               " output is not float32 (OpenCV type ", out.type(), ")");
  if (!out.isContinuous()) out = out.clone();
  Tensor t;
  for (int i = 0; i < out.dims; ++i) t.shape.push_back(out.size[i]);
  const auto* p = out.ptr<float>();
  t.data.assign(p, p + out.total());
  return t;
}

std::vector<float> PreprocessFast(const ImageViewU8& image, const PreprocessOptions& options) {
  CheckImage(image, "Preprocess");
  const auto [out_h, out_w] = options.InputSize(image.height, image.width);
  const cv::Mat u8(image.height, image.width, CV_8UC3, const_cast<std::uint8_t*>(image.data.data()));
  cv::Mat f;
  u8.convertTo(f, CV_32FC3, options.scale);
  if (out_h != image.height || out_w != image.width) {
    cv::Mat r;
    cv::resize(f, r, cv::Size(out_w, out_h), 0.0, 0.0, cv::INTER_LINEAR);
    f = r;
  }
  const std::size_t plane = static_cast<std::size_t>(out_h) * out_w;
  std::vector<float> blob(3 * plane);
  const bool bgr = options.channels == ChannelOrder::kBGR;
  // (x - mean) / std as one multiply-add per value; planes written directly (no cv::split).
  const float a[3] = {1.0f / options.std[0], 1.0f / options.std[1], 1.0f / options.std[2]};
  float* dst[3];
  for (int k = 0; k < 3; ++k) dst[bgr ? 2 - k : k] = blob.data() + static_cast<std::size_t>(k) * plane;
  for (int r = 0; r < out_h; ++r) {
    const float* row = f.ptr<float>(r);
    const std::size_t base = static_cast<std::size_t>(r) * out_w;
    for (int k = 0; k < 3; ++k) {
      float* d = dst[k] + base;
      const float m = options.mean[k], s = a[k];
      for (int c = 0; c < out_w; ++c) d[c] = (row[3 * c + k] - m) * s;
    }
  }
  return blob;
}

}  // namespace dinemo::onnx::detail

namespace dinemo::onnx {
std::vector<float> Preprocess(const ImageViewU8& image, const PreprocessOptions& options) {
  options.Check();
  return detail::PreprocessFast(image, options);
}
}  // namespace dinemo::onnx
