#pragma once
/// \file
/// The convolution kernels of the native CNN forward, on batch-1 NHWC float tensors (element
/// (r, c, k) of an H×W×C tensor at data[(r·W + c)·C + k]).
///
/// Padding is explicit zero padding of `pad_top`/`pad_left` before the first row/column (the
/// bottom/right padding follows from the output size), which covers Keras' "valid", "same" (TF's
/// rule: the odd pixel goes to the bottom/right) and a folded ZeroPadding2D. Every kernel ends
/// with the fused epilogue y = clamp(y + bias, lo, hi). The naive twins are in
/// tests/backbone/cnn_naive.hpp.

#include <vector>

namespace dinemo::backbone {

/// Geometry of one 2-D convolution. Output pixel (r, c) reads input rows
/// r·stride_h − pad_top + i·dilation_h for i in [0, kh) (columns likewise); rows outside
/// [0, in_h) read zeros.
struct ConvGeometry {
  int in_h = 0, in_w = 0, in_c = 0;
  int out_h = 0, out_w = 0, out_c = 0;
  int kh = 1, kw = 1;
  int stride_h = 1, stride_w = 1;
  int dilation_h = 1, dilation_w = 1;
  int pad_top = 0, pad_left = 0;

  /// Throws dinemo::Error naming `where` when a size is not positive or the kernel reads no
  /// input pixel at all.
  void Check(const char* where) const;
};

/// Output size of a convolution along one axis, Keras' rule: "same": ceil(in / s) with
/// pad_before = floor(total / 2); "valid": floor((in + pads − ((k−1)·d + 1)) / s) + 1.
/// `extra_before`/`extra_after` are a folded ZeroPadding2D's. Returns (out, pad_before).
struct AxisGeometry {
  int out = 0;
  int pad_before = 0;
};
[[nodiscard]] AxisGeometry ConvAxis(int in, int k, int stride, int dilation, bool same, int extra_before,
                                    int extra_after);

/// Dense convolution, out_c filters over all in_c channels.
/// @param[in] in       in_h × in_w × in_c
/// @param[in] weights  out_c × (kh·kw·in_c), row o = filter o in (i, j, channel) order
/// @param[in] bias     out_c values, or nullptr for zeros
/// @param[out] out     out_h × out_w × out_c
/// @param scratch      grown as needed for the im2col matrix (untouched for an unpadded 1×1 stride-1
///                     convolution, which is one GEMM on the input itself)
/// @param threads      1 = the calling thread only (one GEMM, backbone/gemm.hpp). More: im2col,
///                     GEMM and epilogue in row blocks on the thread pool; every block runs on the
///                     AVX-512 kernel where the CPU has it, else OpenBLAS takes one block at a time
///                     (the serial build is not safe to call concurrently) and Eigen the others.
void Conv2D(const float* in, const ConvGeometry& g, const float* weights, const float* bias, float lo, float hi,
            float* out, std::vector<float>& scratch, int threads);

/// Depthwise convolution with multiplier 1 (out_c == in_c): channel k of the output filters
/// channel k of the input. Direct loops, channels innermost (contiguous in NHWC).
/// @param[in] weights  kh × kw × in_c (Keras' depthwise_kernel without its multiplier axis)
void DepthwiseConv2D(const float* in, const ConvGeometry& g, const float* weights, const float* bias, float lo,
                     float hi, float* out, int threads);

}  // namespace dinemo::backbone
