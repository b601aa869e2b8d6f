#pragma once
/// \file
/// Reader of TensorFlow.js *layers* models: `model.json` (a Keras functional or sequential
/// topology plus a weights manifest) and its binary weight shards.
///
/// The file is untrusted input. Every failure is a `dinemo::Error` naming the file and the JSON
/// field (or the shard and the tensor); sizes are bounded by `TfjsReadLimits` before anything is
/// allocated, every tensor's bytes must lie inside its group's shards and the shards must hold
/// exactly the bytes the manifest describes. Weights are dequantised to float32 per the TF.js
/// manifest spec: `float32` raw; `quantization: {dtype: uint8|uint16, scale, min}` as
/// q·scale + min; `quantization: {dtype: float16}` as IEEE half floats.
///
/// Only the configuration the native forward (cnn_graph.hpp) uses is parsed, and only for the
/// layer classes it knows; other layers keep their class name and inbound layers, so a model with
/// a classifier head still loads and the forward rejects an unknown class only if it is needed.

#include <array>
#include <cstddef>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace dinemo::backbone {

/// One weight tensor, dequantised. `values` are in C order of `shape` (Keras: a Conv2D kernel is
/// [kh, kw, c_in, c_out], a depthwise kernel [kh, kw, c_in, multiplier]).
struct TfjsTensor {
  std::vector<int> shape;
  std::vector<float> values;
};

/// One Keras layer: its name, class, the layers it reads (in order) and the parsed configuration
/// of the classes the native forward runs. Fields of other classes keep their defaults.
struct TfjsLayer {
  std::string name;
  std::string class_name;
  std::vector<std::string> inputs;  ///< inbound layer names (node 0; tensor index 0 only)

  // Conv2D, DepthwiseConv2D
  int filters = 0;                   ///< Conv2D output channels
  int depth_multiplier = 1;          ///< DepthwiseConv2D
  std::array<int, 2> kernel{1, 1};   ///< (kh, kw)
  std::array<int, 2> strides{1, 1};  ///< (sh, sw)
  std::array<int, 2> dilation{1, 1};
  bool same_padding = false;         ///< "same" (TF's asymmetric rule) vs "valid"
  bool use_bias = false;
  std::string activation = "linear";  ///< "linear", "relu" or "relu6" are runnable

  // ZeroPadding2D: (top, bottom, left, right)
  std::array<int, 4> padding{0, 0, 0, 0};

  // BatchNormalization
  double epsilon = 1e-3;
  bool center = true;
  bool scale = true;

  // ReLU: y = x < threshold ? negative_slope·(x − threshold) : min(x, max_value)
  double max_value = std::numeric_limits<double>::infinity();
  double negative_slope = 0.0;
  double threshold = 0.0;

  // InputLayer: (H, W, C); 0 where the file says null.
  std::array<int, 3> input_shape{0, 0, 0};
};

/// Bounds on what the reader accepts; a file beyond them is rejected before allocating.
struct TfjsReadLimits {
  std::size_t max_json_bytes = std::size_t{64} << 20;     ///< model.json
  std::size_t max_weight_bytes = std::size_t{1} << 30;    ///< all shards together
  std::size_t max_layers = 10000;
  std::size_t max_tensors = 100000;
  int max_rank = 8;
};

/// A TF.js layers model in memory.
struct TfjsModel {
  std::string path;                          ///< the model.json it was read from
  std::string topology_class;                ///< "Model", "Functional" or "Sequential"
  std::vector<TfjsLayer> layers;             ///< file order
  std::map<std::string, TfjsTensor> weights; ///< by manifest name, e.g. "Conv1/kernel"
  std::string sha256;  ///< hex SHA-256 of model.json's bytes followed by every shard's, in manifest order

  /// The layer named `name`, or nullptr.
  [[nodiscard]] const TfjsLayer* FindLayer(const std::string& name) const;
  /// The weight `layer/what` (e.g. "Conv1/kernel"); throws dinemo::Error naming the model, the
  /// layer and the weight when it is missing.
  [[nodiscard]] const TfjsTensor& Weight(const std::string& layer, const std::string& what) const;
};

/// Reads `model_json_path` and the shards its manifest names (paths relative to its folder; an
/// absolute path or a `..` component is rejected). Throws dinemo::Error on any malformed input.
[[nodiscard]] TfjsModel ReadTfjsLayersModel(const std::string& model_json_path,
                                            const TfjsReadLimits& limits = {});

/// IEEE 754 binary16 → float (subnormals, infinities and NaN included).
[[nodiscard]] float HalfToFloat(unsigned short h);

}  // namespace dinemo::backbone
