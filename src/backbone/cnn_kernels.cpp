// Convolution kernels of the native CNN forward (include/dinemo/backbone/cnn_kernels.hpp).
#include "dinemo/backbone/cnn_kernels.hpp"

#include <algorithm>
#include <cstddef>
#include <cstring>

#include "parallel.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/gemm.hpp"

namespace dinemo::backbone {

void ConvGeometry::Check(const char* where) const {
  DINEMO_CHECK(in_h > 0 && in_w > 0 && in_c > 0 && out_h > 0 && out_w > 0 && out_c > 0, where,
               ": convolution sizes must be positive: in ", in_h, "x", in_w, "x", in_c, ", out ", out_h, "x", out_w,
               "x", out_c);
  DINEMO_CHECK(kh > 0 && kw > 0 && stride_h > 0 && stride_w > 0 && dilation_h > 0 && dilation_w > 0 && pad_top >= 0 &&
                   pad_left >= 0,
               where, ": bad kernel/stride/dilation/padding");
}

AxisGeometry ConvAxis(int in, int k, int stride, int dilation, bool same, int extra_before, int extra_after) {
  const long long padded = static_cast<long long>(in) + extra_before + extra_after;
  const long long span = static_cast<long long>(k - 1) * dilation + 1;
  AxisGeometry a;
  if (same) {
    const long long out = (padded + stride - 1) / stride;
    const long long total = std::max<long long>((out - 1) * stride + span - padded, 0);
    a.out = static_cast<int>(out);
    a.pad_before = static_cast<int>(extra_before + total / 2);
  } else {
    a.out = padded < span ? 0 : static_cast<int>((padded - span) / stride + 1);
    a.pad_before = extra_before;
  }
  return a;
}

void Conv2D(const float* in, const ConvGeometry& g, const float* weights, const float* bias, float lo, float hi,
            float* out, std::vector<float>& scratch, int threads) {
  g.Check("Conv2D");
  const int K = g.kh * g.kw * g.in_c;
  const Eigen::Index M = static_cast<Eigen::Index>(g.out_h) * g.out_w;
  const bool direct = g.kh == 1 && g.kw == 1 && g.stride_h == 1 && g.stride_w == 1 && g.pad_top == 0 &&
                      g.pad_left == 0 && g.out_h == g.in_h && g.out_w == g.in_w;
  const float* A = in;
  if (!direct) {
    scratch.resize(static_cast<std::size_t>(M) * K);
    float* cols = scratch.data();
    detail::ForRows(g.out_h, threads, [&](int r0, int r1) {
      for (int r = r0; r < r1; ++r) {
        for (int c = 0; c < g.out_w; ++c) {
          float* dst = cols + (static_cast<std::size_t>(r) * g.out_w + c) * K;
          for (int i = 0; i < g.kh; ++i) {
            const int ir = r * g.stride_h - g.pad_top + i * g.dilation_h;
            for (int j = 0; j < g.kw; ++j, dst += g.in_c) {
              const int ic = c * g.stride_w - g.pad_left + j * g.dilation_w;
              if (ir < 0 || ir >= g.in_h || ic < 0 || ic >= g.in_w) {
                std::fill_n(dst, g.in_c, 0.0f);
              } else {
                std::memcpy(dst, in + (static_cast<std::size_t>(ir) * g.in_w + ic) * g.in_c,
                            sizeof(float) * static_cast<std::size_t>(g.in_c));
              }
            }
          }
        }
      }
    });
    A = cols;
  }
  if (threads <= 1) {
    GemmABt(M, g.out_c, K, A, K, weights, K, out, g.out_c);
  } else {
    // Row blocks on the pool; the serial OpenBLAS runs one block at a time, the other threads
    // take theirs with Eigen (parallel.hpp).
    detail::ForRows(static_cast<int>(M), threads, [&](int p0, int p1) {
      detail::ConcurrentGemmABt(p1 - p0, g.out_c, K, A + static_cast<std::size_t>(p0) * K, K, weights, K,
                                out + static_cast<std::size_t>(p0) * g.out_c, g.out_c);
    });
  }
  detail::ForRows(g.out_h, threads, [&](int r0, int r1) {
    for (std::size_t p = static_cast<std::size_t>(r0) * g.out_w; p < static_cast<std::size_t>(r1) * g.out_w; ++p) {
      float* y = out + p * g.out_c;
      if (bias != nullptr) {
        for (int k = 0; k < g.out_c; ++k) y[k] = std::min(std::max(y[k] + bias[k], lo), hi);
      } else {
        for (int k = 0; k < g.out_c; ++k) y[k] = std::min(std::max(y[k], lo), hi);
      }
    }
  });
}

void DepthwiseConv2D(const float* in, const ConvGeometry& g, const float* weights, const float* bias, float lo,
                     float hi, float* out, int threads) {
  g.Check("DepthwiseConv2D");
  DINEMO_CHECK(g.out_c == g.in_c, "DepthwiseConv2D: out_c ", g.out_c, " != in_c ", g.in_c);
  const int C = g.in_c;
  detail::ForRows(g.out_h, threads, [&](int r0, int r1) {
    for (int r = r0; r < r1; ++r) {
      for (int c = 0; c < g.out_w; ++c) {
        float* __restrict y = out + (static_cast<std::size_t>(r) * g.out_w + c) * C;
        if (bias != nullptr) {
          std::memcpy(y, bias, sizeof(float) * static_cast<std::size_t>(C));
        } else {
          std::fill_n(y, C, 0.0f);
        }
        for (int i = 0; i < g.kh; ++i) {
          const int ir = r * g.stride_h - g.pad_top + i * g.dilation_h;
          if (ir < 0 || ir >= g.in_h) continue;
          for (int j = 0; j < g.kw; ++j) {
            const int ic = c * g.stride_w - g.pad_left + j * g.dilation_w;
            if (ic < 0 || ic >= g.in_w) continue;
            const float* __restrict x = in + (static_cast<std::size_t>(ir) * g.in_w + ic) * C;
            const float* __restrict w = weights + (static_cast<std::size_t>(i) * g.kw + j) * C;
            for (int k = 0; k < C; ++k) y[k] += x[k] * w[k];
          }
        }
        for (int k = 0; k < C; ++k) y[k] = std::min(std::max(y[k], lo), hi);
      }
    }
  });
}

}  // namespace dinemo::backbone
