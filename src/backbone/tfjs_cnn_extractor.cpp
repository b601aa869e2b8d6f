// TfjsCnnExtractor (include/dinemo/backbone/tfjs_cnn_extractor.hpp).
#include "dinemo/backbone/tfjs_cnn_extractor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <set>

#include "dinemo/backbone/cnn_graph.hpp"
#include "dinemo/backbone/tfjs_model.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::backbone {
namespace {

/// Bilinear taps of a pixel-centre-aligned resample: destination index d reads source
/// (d + 0.5) · ratio − 0.5, clamped to [0, n − 1].
struct Tap {
  int i0 = 0, i1 = 0;
  float w1 = 0.0f;  // weight of i1; i0 gets 1 − w1
};
std::vector<Tap> BilinearTaps(int dst, int src, double ratio) {
  std::vector<Tap> taps(static_cast<std::size_t>(dst));
  for (int d = 0; d < dst; ++d) {
    const double s = std::clamp((d + 0.5) * ratio - 0.5, 0.0, static_cast<double>(src - 1));
    Tap& t = taps[static_cast<std::size_t>(d)];
    t.i0 = static_cast<int>(std::floor(s));
    t.i1 = std::min(t.i0 + 1, src - 1);
    t.w1 = static_cast<float>(s - t.i0);
  }
  return taps;
}

}  // namespace

void TfjsCnnOptions::Check() const {
  DINEMO_CHECK(!model_path.empty(), "TfjsCnnOptions.model_path is empty");
  DINEMO_CHECK(!layers.empty(), "TfjsCnnOptions.layers is empty");
  std::set<std::string> seen;
  for (const auto& l : layers) {
    DINEMO_CHECK(!l.empty(), "TfjsCnnOptions.layers has an empty name");
    DINEMO_CHECK(seen.insert(l).second, "TfjsCnnOptions.layers names '", l, "' twice");
  }
  DINEMO_CHECK(input_scale >= 1 && input_scale <= 8, "TfjsCnnOptions.input_scale must be in [1, 8], got ",
               input_scale);
  DINEMO_CHECK(threads >= 0, "TfjsCnnOptions.threads must be >= 0, got ", threads);
  DINEMO_CHECK(input_range == InputRange::kZeroOne || input_range == InputRange::kMinusOneOne,
               "TfjsCnnOptions.input_range is not an InputRange");
}

TfjsCnnExtractor::TfjsCnnExtractor(TfjsCnnOptions options) : options_(std::move(options)) {
  options_.Check();
  const TfjsModel model = ReadTfjsLayersModel(options_.model_path);
  graph_ = std::make_unique<CnnGraph>(model, options_.layers);
  DINEMO_CHECK(graph_->InputChannels() == 3, options_.model_path, ": the model's input has ",
               graph_->InputChannels(), " channels, an RGB extractor needs 3");
  int finest = graph_->OutputStride(0);
  for (std::size_t i = 0; i < graph_->NumOutputs(); ++i) {
    finest = std::min(finest, graph_->OutputStride(i));
    dim_ += graph_->OutputChannels(i);
  }
  DINEMO_CHECK(finest % options_.input_scale == 0, options_.model_path, ": TfjsCnnOptions.input_scale ",
               options_.input_scale, " does not divide the finest requested layer's stride ", finest);
  stride_ = finest / options_.input_scale;
  std::string folder = std::filesystem::path(options_.model_path).parent_path().filename().string();
  if (folder.empty()) folder = "model";
  identity_ = "tfjs:" + folder + "@" + model.sha256.substr(0, 16) + ":layers=";
  for (std::size_t i = 0; i < options_.layers.size(); ++i) identity_ += (i ? "," : "") + options_.layers[i];
  identity_ += ":scale=" + std::to_string(options_.input_scale);
  identity_ += options_.input_range == InputRange::kZeroOne ? ":input=x/255" : ":input=x/127.5-1";
}

TfjsCnnExtractor::~TfjsCnnExtractor() = default;
TfjsCnnExtractor::TfjsCnnExtractor(TfjsCnnExtractor&&) noexcept = default;
TfjsCnnExtractor& TfjsCnnExtractor::operator=(TfjsCnnExtractor&&) noexcept = default;

namespace {

/// Fills `out` with the network input of `image` (see NetworkInput).
void BuildInput(const ImageViewU8& image, int stride, int scale, InputRange range, std::vector<float>& out,
                int* height, int* width) {
  DINEMO_CHECK(image.height > 0 && image.width > 0 &&
                   image.data.size() == static_cast<std::size_t>(image.height) * image.width * 3,
               "TfjsCnnExtractor: the image buffer holds ", image.data.size(), " values, not ", image.height, "x",
               image.width, "x3");
  const int h = image.height / stride, w = image.width / stride;
  DINEMO_CHECK(h >= 1 && w >= 1, "TfjsCnnExtractor: a ", image.height, "x", image.width,
               " image is smaller than the stride ", stride);
  const int hc = h * stride, wc = w * stride;  // the kept part
  const int hn = hc * scale, wn = wc * scale;
  const float a = range == InputRange::kZeroOne ? 1.0f / 255.0f : 1.0f / 127.5f;
  const float b = range == InputRange::kZeroOne ? 0.0f : -1.0f;
  out.resize(static_cast<std::size_t>(hn) * wn * 3);
  const auto rows = BilinearTaps(hn, hc, 1.0 / scale);
  const auto cols = BilinearTaps(wn, wc, 1.0 / scale);
  for (int y = 0; y < hn; ++y) {
    const Tap& ty = rows[static_cast<std::size_t>(y)];
    for (int x = 0; x < wn; ++x) {
      const Tap& tx = cols[static_cast<std::size_t>(x)];
      const std::uint8_t* p00 = image.At(ty.i0, tx.i0);
      const std::uint8_t* p01 = image.At(ty.i0, tx.i1);
      const std::uint8_t* p10 = image.At(ty.i1, tx.i0);
      const std::uint8_t* p11 = image.At(ty.i1, tx.i1);
      float* dst = out.data() + (static_cast<std::size_t>(y) * wn + x) * 3;
      for (int k = 0; k < 3; ++k) {
        const float top = p00[k] + tx.w1 * (static_cast<float>(p01[k]) - p00[k]);
        const float bot = p10[k] + tx.w1 * (static_cast<float>(p11[k]) - p10[k]);
        dst[k] = (top + ty.w1 * (bot - top)) * a + b;
      }
    }
  }
  *height = hn;
  *width = wn;
}

}  // namespace

std::vector<float> TfjsCnnExtractor::NetworkInput(const ImageViewU8& image, int* height, int* width) const {
  std::vector<float> out;
  BuildInput(image, stride_, options_.input_scale, options_.input_range, out, height, width);
  return out;
}

FeatureMap<float> TfjsCnnExtractor::Extract(const ImageViewU8& image) {
  int hn = 0, wn = 0;
  BuildInput(image, stride_, options_.input_scale, options_.input_range, input_, &hn, &wn);
  graph_->Forward(input_.data(), hn, wn, options_.threads, options_.on_layer);
  const int h = image.height / stride_, w = image.width / stride_;
  const int finest = stride_ * options_.input_scale;
  FeatureMap<float> fm(h, w, dim_, stride_);
  float* data = fm.data();
  int offset = 0;
  for (std::size_t i = 0; i < graph_->NumOutputs(); ++i) {
    const ActivationView a = graph_->Output(i);
    const int s = graph_->OutputStride(i);
    const int C = a.channels;
    if (s == finest) {
      DINEMO_CHECK(a.height == h && a.width == w, options_.model_path, ": layer '", options_.layers[i], "' gave ",
                   a.height, "x", a.width, ", expected ", h, "x", w, " for a ", hn, "x", wn, " network input");
    }
    const double ratio = static_cast<double>(finest) / s;
    const auto rows = BilinearTaps(h, a.height, ratio);
    const auto cols = BilinearTaps(w, a.width, ratio);
    for (int r = 0; r < h; ++r) {
      const Tap& ty = rows[static_cast<std::size_t>(r)];
      for (int c = 0; c < w; ++c) {
        const Tap& tx = cols[static_cast<std::size_t>(c)];
        const float* p00 = a.data + (static_cast<std::size_t>(ty.i0) * a.width + tx.i0) * C;
        const float* p01 = a.data + (static_cast<std::size_t>(ty.i0) * a.width + tx.i1) * C;
        const float* p10 = a.data + (static_cast<std::size_t>(ty.i1) * a.width + tx.i0) * C;
        const float* p11 = a.data + (static_cast<std::size_t>(ty.i1) * a.width + tx.i1) * C;
        float* dst = data + (static_cast<std::size_t>(r) * w + c) * dim_ + offset;
        double norm2 = 0.0;
        for (int k = 0; k < C; ++k) {
          const float top = p00[k] + tx.w1 * (p01[k] - p00[k]);
          const float bot = p10[k] + tx.w1 * (p11[k] - p10[k]);
          dst[k] = top + ty.w1 * (bot - top);
          norm2 += static_cast<double>(dst[k]) * dst[k];
        }
        if (norm2 > 0.0) {
          const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
          for (int k = 0; k < C; ++k) dst[k] *= inv;
        }
      }
    }
    offset += C;
  }
  fm.Normalize();
  return fm;
}

}  // namespace dinemo::backbone
