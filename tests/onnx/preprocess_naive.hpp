#pragma once
// The naive twins of the OpenCV preprocessing of src/onnx/ (tests and bench_onnx compare them).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dinemo/onnx/preprocess.hpp"

namespace dinemo::onnx {

/// Bilinear resize of an H×W×C channel-last float image with OpenCV's INTER_LINEAR convention
/// (pixel centres at +0.5, source coordinates clamped to the border, no antialiasing).
/// Reference twin of cv::resize on CV_32F data.
/// src: (h, w, c) → returns (out_h, out_w, c).
[[nodiscard]] inline std::vector<float> ResizeBilinearNaive(std::span<const float> src, int h, int w,
                                                            int c, int out_h, int out_w) {
  DINEMO_CHECK(src.size() == static_cast<std::size_t>(h) * w * c, "ResizeBilinearNaive: ",
               src.size(), " values for ", h, "x", w, "x", c);
  std::vector<float> out(static_cast<std::size_t>(out_h) * out_w * c);
  const double sy = static_cast<double>(h) / out_h, sx = static_cast<double>(w) / out_w;
  auto coord = [](double dst, double s, int n, int& i0, int& i1, double& t) {
    double x = (dst + 0.5) * s - 0.5;
    int i = static_cast<int>(std::floor(x));
    t = x - i;
    if (i < 0) { i = 0; t = 0.0; }
    if (i >= n - 1) { i = n - 1; t = 0.0; }
    i0 = i;
    i1 = std::min(i + 1, n - 1);
  };
  for (int r = 0; r < out_h; ++r) {
    int y0, y1;
    double ty;
    coord(r, sy, h, y0, y1, ty);
    for (int q = 0; q < out_w; ++q) {
      int x0, x1;
      double tx;
      coord(q, sx, w, x0, x1, tx);
      for (int k = 0; k < c; ++k) {
        auto at = [&](int y, int x) { return static_cast<double>(src[(static_cast<std::size_t>(y) * w + x) * c + k]); };
        const double v = (1 - ty) * ((1 - tx) * at(y0, x0) + tx * at(y0, x1)) +
                         ty * ((1 - tx) * at(y1, x0) + tx * at(y1, x1));
        out[(static_cast<std::size_t>(r) * out_w + q) * c + k] = static_cast<float>(v);
      }
    }
  }
  return out;
}

/// Naive reference of the preprocessing: pixels → ·scale → bilinear resize → (x - mean) / std →
/// channel reorder → (1, 3, H', W') blob. Returns the blob; (H', W') = options.InputSize(h, w).
[[nodiscard]] inline std::vector<float> PreprocessNaive(const ImageViewU8& image,
                                                        const PreprocessOptions& options) {
  CheckImage(image, "PreprocessNaive");
  options.Check();
  const auto [out_h, out_w] = options.InputSize(image.height, image.width);
  std::vector<float> hwc(image.data.size());
  for (std::size_t i = 0; i < hwc.size(); ++i) hwc[i] = static_cast<float>(image.data[i]) * options.scale;
  if (out_h != image.height || out_w != image.width)
    hwc = ResizeBilinearNaive(hwc, image.height, image.width, 3, out_h, out_w);
  const std::size_t plane = static_cast<std::size_t>(out_h) * out_w;
  std::vector<float> blob(3 * plane);
  for (int k = 0; k < 3; ++k) {
    const int dst = options.channels == ChannelOrder::kBGR ? 2 - k : k;
    for (std::size_t p = 0; p < plane; ++p)
      blob[dst * plane + p] = (hwc[p * 3 + k] - options.mean[k]) / options.std[k];
  }
  return blob;
}

}  // namespace dinemo::onnx
