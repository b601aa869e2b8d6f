#pragma once
/// \file
/// A native forward of a Keras functional CNN read from a TF.js layers model, restricted to what
/// MobileNet-style networks need: InputLayer, ZeroPadding2D, Conv2D, DepthwiseConv2D (multiplier
/// 1), BatchNormalization, ReLU (max_value, no slope/threshold), Activation (linear, relu, relu6)
/// and Add. It computes only the layers the requested outputs depend on.
///
/// At construction BatchNormalization is folded into the convolution before it, a ReLU into the
/// convolution (or the Add) before it and a ZeroPadding2D into the convolution after it, wherever
/// the intermediate tensor has no other reader and is not requested. Activations live in buffers
/// reused by liveness, so after the first call at a given input size Forward allocates nothing.

#include <array>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "dinemo/backbone/forward_progress.hpp"
#include "dinemo/backbone/tfjs_model.hpp"

namespace dinemo::backbone {

/// A borrowed batch-1 NHWC activation: height × width × channels floats.
struct ActivationView {
  const float* data = nullptr;
  int height = 0;
  int width = 0;
  int channels = 0;
};

class CnnGraph {
 public:
  /// Compiles the part of `model` that `outputs` (layer names) depend on. Throws dinemo::Error
  /// naming the model and the layer for an unknown output, an unsupported class or configuration,
  /// a missing weight or a weight of the wrong shape.
  CnnGraph(const TfjsModel& model, std::vector<std::string> outputs);

  /// Runs the network on `input` (height × width × InputChannels(), NHWC). The outputs stay valid
  /// until the next call. Throws dinemo::Error when the input is too small for a layer.
  /// `progress`, when set, reports each of the NumOps() operations (ForwardProgress); the outputs
  /// of a pass it abandons are not valid.
  void Forward(const float* input, int height, int width, int threads = 1, const ForwardProgress& progress = {});

  [[nodiscard]] std::size_t NumOutputs() const { return outputs_.size(); }
  [[nodiscard]] const std::vector<std::string>& OutputNames() const { return output_names_; }
  /// Output i of the last Forward.
  [[nodiscard]] ActivationView Output(std::size_t i) const;
  /// Input pixels per output pixel of output i (the product of the strides on its path).
  [[nodiscard]] int OutputStride(std::size_t i) const;
  [[nodiscard]] int OutputChannels(std::size_t i) const;
  [[nodiscard]] int InputChannels() const { return input_channels_; }
  /// How many operations run after folding (a smaller count than the layers it covers).
  [[nodiscard]] std::size_t NumOps() const { return ops_.size(); }

  enum class OpKind { kInput, kPad, kConv, kDepthwise, kAffine, kClamp, kAdd };

 private:
  struct Op {
    OpKind kind = OpKind::kInput;
    std::string name;         ///< the last Keras layer folded into it (what callers request)
    std::vector<int> inputs;  ///< op indices
    int channels = 0;         ///< output channels
    int stride = 1;           ///< cumulative stride of the output
    // kConv / kDepthwise / kPad
    int kh = 1, kw = 1, sh = 1, sw = 1, dh = 1, dw = 1;
    bool same = false;
    std::array<int, 4> pad{0, 0, 0, 0};  ///< folded or own ZeroPadding2D (top, bottom, left, right)
    std::vector<float> weights;  ///< conv: out × (kh·kw·in); depthwise: kh·kw·c
    std::vector<float> bias;     ///< conv/depthwise bias, or the affine shift
    std::vector<float> scale;    ///< kAffine
    float lo = -std::numeric_limits<float>::infinity();
    float hi = std::numeric_limits<float>::infinity();
    // run time
    int h = 0, w = 0;
    int slot = -1;
  };

  void Fold();
  void AssignSlots();

  std::string source_;
  std::vector<Op> ops_;
  std::vector<int> outputs_;  ///< op index per requested output
  std::vector<std::string> output_names_;
  int input_channels_ = 3;
  std::vector<std::vector<float>> slots_;
  std::vector<float> scratch_;
  const float* input_ = nullptr;
};

}  // namespace dinemo::backbone
