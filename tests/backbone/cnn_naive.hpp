#pragma once
// Naive twins of the backbone's convolution kernels (include/dinemo/backbone/cnn_kernels.hpp):
// direct loops in double over Keras' own kernel layouts, no im2col, no GEMM, no folding.

#include <algorithm>
#include <cmath>
#include <vector>

#include "dinemo/backbone/cnn_kernels.hpp"

namespace dinemo::test {

/// Dense convolution. kernel: Keras layout [kh, kw, in_c, out_c]; bias out_c or empty.
/// Returns out_h × out_w × out_c.
inline std::vector<float> NaiveConv2D(const std::vector<float>& in, const backbone::ConvGeometry& g,
                                      const std::vector<float>& kernel, const std::vector<float>& bias, float lo,
                                      float hi) {
  std::vector<float> out(static_cast<std::size_t>(g.out_h) * g.out_w * g.out_c);
  for (int r = 0; r < g.out_h; ++r)
    for (int c = 0; c < g.out_w; ++c)
      for (int o = 0; o < g.out_c; ++o) {
        double acc = bias.empty() ? 0.0 : bias[o];
        for (int i = 0; i < g.kh; ++i)
          for (int j = 0; j < g.kw; ++j) {
            const int ir = r * g.stride_h - g.pad_top + i * g.dilation_h;
            const int ic = c * g.stride_w - g.pad_left + j * g.dilation_w;
            if (ir < 0 || ir >= g.in_h || ic < 0 || ic >= g.in_w) continue;
            for (int k = 0; k < g.in_c; ++k) {
              acc += static_cast<double>(in[(static_cast<std::size_t>(ir) * g.in_w + ic) * g.in_c + k]) *
                     kernel[((static_cast<std::size_t>(i) * g.kw + j) * g.in_c + k) * g.out_c + o];
            }
          }
        out[(static_cast<std::size_t>(r) * g.out_w + c) * g.out_c + o] =
            std::min(std::max(static_cast<float>(acc), lo), hi);
      }
  return out;
}

/// Depthwise convolution, multiplier 1. kernel: [kh, kw, c] (Keras' [kh, kw, c, 1]).
inline std::vector<float> NaiveDepthwise(const std::vector<float>& in, const backbone::ConvGeometry& g,
                                         const std::vector<float>& kernel, const std::vector<float>& bias, float lo,
                                         float hi) {
  std::vector<float> out(static_cast<std::size_t>(g.out_h) * g.out_w * g.out_c);
  for (int r = 0; r < g.out_h; ++r)
    for (int c = 0; c < g.out_w; ++c)
      for (int k = 0; k < g.in_c; ++k) {
        double acc = bias.empty() ? 0.0 : bias[k];
        for (int i = 0; i < g.kh; ++i)
          for (int j = 0; j < g.kw; ++j) {
            const int ir = r * g.stride_h - g.pad_top + i * g.dilation_h;
            const int ic = c * g.stride_w - g.pad_left + j * g.dilation_w;
            if (ir < 0 || ir >= g.in_h || ic < 0 || ic >= g.in_w) continue;
            acc += static_cast<double>(in[(static_cast<std::size_t>(ir) * g.in_w + ic) * g.in_c + k]) *
                   kernel[(static_cast<std::size_t>(i) * g.kw + j) * g.in_c + k];
          }
        out[(static_cast<std::size_t>(r) * g.out_w + c) * g.out_c + k] =
            std::min(std::max(static_cast<float>(acc), lo), hi);
      }
  return out;
}

/// Keras BatchNormalization at inference, per channel: (x − mean) / sqrt(var + eps) · gamma + beta.
inline void NaiveBatchNorm(std::vector<float>& x, int channels, const std::vector<float>& gamma,
                           const std::vector<float>& beta, const std::vector<float>& mean,
                           const std::vector<float>& var, double eps) {
  for (std::size_t p = 0; p < x.size(); ++p) {
    const std::size_t k = p % static_cast<std::size_t>(channels);
    x[p] = static_cast<float>((x[p] - mean[k]) / std::sqrt(static_cast<double>(var[k]) + eps) * gamma[k] + beta[k]);
  }
}

}  // namespace dinemo::test
