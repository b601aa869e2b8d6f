#pragma once
// A seeded tiny Keras functional CNN written as a TF.js layers model (model.json + one shard), with
// float32, uint8-quantised and float16 tensors, for the reader and graph tests. Layers:
//   input (H×W×3) → pad ZeroPadding2D((0,1),(0,1)) → conv1 Conv2D 3×3/2 valid, 4 filters, no bias
//   → bn1 → relu1 ReLU(6) → dw DepthwiseConv2D 3×3 same → bn2 → relu2 ReLU → pw Conv2D 1×1,
//   4 filters + bias (uint8) → bn3 (gamma float16) → add Add(relu1, bn3) → head Dense (never run)

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

namespace dinemo::test {

struct TinyWeight {
  std::string name;
  std::vector<int> shape;
  std::vector<float> values;  // what the reader must give back
  std::string storage = "float32";  // float32 | uint8 | float16
  double q_min = 0.0, q_scale = 1.0;
  std::vector<std::uint8_t> bytes;  // the shard bytes of this tensor
};

struct TinyModel {
  nlohmann::json topology;
  std::vector<TinyWeight> weights;

  const TinyWeight& W(const std::string& name) const {
    for (const auto& w : weights)
      if (w.name == name) return w;
    throw std::runtime_error("no weight " + name);
  }
  TinyWeight& W(const std::string& name) { return const_cast<TinyWeight&>(std::as_const(*this).W(name)); }

  /// model.json's text and the shard, as TF.js would write them.
  nlohmann::json ModelJson(const std::string& shard = "group1-shard1of1.bin") const {
    nlohmann::json specs = nlohmann::json::array();
    for (const auto& w : weights) {
      nlohmann::json s = {{"name", w.name}, {"shape", w.shape}, {"dtype", "float32"}};
      if (w.storage == "uint8") s["quantization"] = {{"dtype", "uint8"}, {"min", w.q_min}, {"scale", w.q_scale}};
      if (w.storage == "float16") s["quantization"] = {{"dtype", "float16"}};
      specs.push_back(s);
    }
    return {{"format", "layers-model"},
            {"modelTopology", topology},
            {"weightsManifest", nlohmann::json::array({{{"paths", {shard}}, {"weights", specs}}})}};
  }
  std::vector<std::uint8_t> Shard() const {
    std::vector<std::uint8_t> b;
    for (const auto& w : weights) b.insert(b.end(), w.bytes.begin(), w.bytes.end());
    return b;
  }
  /// Writes dir/model.json and dir/group1-shard1of1.bin; returns the model.json path.
  std::string Write(const std::filesystem::path& dir) const {
    std::filesystem::create_directories(dir);
    std::ofstream(dir / "model.json") << ModelJson().dump();
    const auto b = Shard();
    std::ofstream(dir / "group1-shard1of1.bin", std::ios::binary)
        .write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    return (dir / "model.json").string();
  }
};

inline nlohmann::json TinyLayer(const std::string& name, const std::string& cls, nlohmann::json config,
                                std::vector<std::string> inputs) {
  config["name"] = name;
  nlohmann::json node = nlohmann::json::array();
  for (const auto& in : inputs) node.push_back({in, 0, 0, nlohmann::json::object()});
  nlohmann::json inbound = inputs.empty() ? nlohmann::json::array() : nlohmann::json::array({node});
  return {{"name", name}, {"class_name", cls}, {"config", config}, {"inbound_nodes", inbound}};
}

inline TinyModel MakeTinyModel(std::uint32_t seed = 7) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  TinyModel m;
  const auto add_f32 = [&](const std::string& name, std::vector<int> shape, float lo, float hi) {
    TinyWeight w{name, shape, {}, "float32", 0.0, 1.0, {}};
    std::size_t n = 1;
    for (int d : shape) n *= static_cast<std::size_t>(d);
    std::uniform_real_distribution<float> v(lo, hi);
    for (std::size_t i = 0; i < n; ++i) w.values.push_back(v(rng));
    w.bytes.resize(4 * n);
    std::memcpy(w.bytes.data(), w.values.data(), 4 * n);
    m.weights.push_back(w);
  };
  const auto add_bn = [&](const std::string& name, int c) {
    add_f32(name + "/gamma", {c}, 0.5f, 1.5f);
    add_f32(name + "/beta", {c}, -0.5f, 0.5f);
    add_f32(name + "/moving_mean", {c}, -0.5f, 0.5f);
    add_f32(name + "/moving_variance", {c}, 0.2f, 2.0f);
  };
  add_f32("conv1/kernel", {3, 3, 3, 4}, -0.5f, 0.5f);
  add_bn("bn1", 4);
  add_f32("dw/depthwise_kernel", {3, 3, 4, 1}, -0.5f, 0.5f);
  add_bn("bn2", 4);
  {  // pw/kernel as uint8: value = q·scale + min
    TinyWeight w{"pw/kernel", {1, 1, 4, 4}, {}, "uint8", -0.6, 1.2 / 255, {}};
    for (int i = 0; i < 16; ++i) {
      const auto q = static_cast<std::uint8_t>(rng() & 0xff);
      w.bytes.push_back(q);
      w.values.push_back(static_cast<float>(q * w.q_scale + w.q_min));
    }
    m.weights.push_back(w);
  }
  add_f32("pw/bias", {4}, -0.2f, 0.2f);
  {  // bn3/gamma as float16: 1, 0.5, 1.5, 0.75
    TinyWeight w{"bn3/gamma", {4}, {1.0f, 0.5f, 1.5f, 0.75f}, "float16", 0.0, 1.0, {}};
    for (std::uint16_t h : {0x3c00, 0x3800, 0x3e00, 0x3a00}) {
      w.bytes.push_back(static_cast<std::uint8_t>(h & 0xff));
      w.bytes.push_back(static_cast<std::uint8_t>(h >> 8));
    }
    m.weights.push_back(w);
  }
  add_f32("bn3/beta", {4}, -0.5f, 0.5f);
  add_f32("bn3/moving_mean", {4}, -0.5f, 0.5f);
  add_f32("bn3/moving_variance", {4}, 0.2f, 2.0f);
  add_f32("head/kernel", {4, 2}, -1.0f, 1.0f);
  (void)u;

  using nlohmann::json;
  json layers = json::array();
  layers.push_back(TinyLayer("input", "InputLayer", {{"batch_input_shape", {nullptr, nullptr, nullptr, 3}}}, {}));
  layers.push_back(TinyLayer("pad", "ZeroPadding2D", {{"padding", {{0, 1}, {0, 1}}}}, {"input"}));
  layers.push_back(TinyLayer("conv1", "Conv2D",
                             {{"filters", 4}, {"kernel_size", {3, 3}}, {"strides", {2, 2}}, {"padding", "valid"},
                              {"use_bias", false}, {"activation", "linear"}},
                             {"pad"}));
  layers.push_back(TinyLayer("bn1", "BatchNormalization", {{"epsilon", 1e-3}}, {"conv1"}));
  layers.push_back(TinyLayer("relu1", "ReLU", {{"max_value", 6.0}}, {"bn1"}));
  layers.push_back(TinyLayer("dw", "DepthwiseConv2D",
                             {{"kernel_size", {3, 3}}, {"strides", {1, 1}}, {"padding", "same"}, {"use_bias", false},
                              {"depth_multiplier", 1}},
                             {"relu1"}));
  layers.push_back(TinyLayer("bn2", "BatchNormalization", {{"epsilon", 1e-3}}, {"dw"}));
  layers.push_back(TinyLayer("relu2", "ReLU", {{"max_value", nullptr}}, {"bn2"}));
  layers.push_back(TinyLayer("pw", "Conv2D",
                             {{"filters", 4}, {"kernel_size", 1}, {"strides", 1}, {"padding", "same"},
                              {"use_bias", true}},
                             {"relu2"}));
  layers.push_back(TinyLayer("bn3", "BatchNormalization", {{"epsilon", 1e-3}}, {"pw"}));
  layers.push_back(TinyLayer("add", "Add", json::object(), {"relu1", "bn3"}));
  layers.push_back(TinyLayer("head", "Dense", {{"units", 2}}, {"add"}));
  m.topology = {{"keras_version", "2.2.4"},
                {"model_config",
                 {{"class_name", "Model"},
                  {"config",
                   {{"name", "tiny"}, {"layers", layers}, {"input_layers", {{"input", 0, 0}}},
                    {"output_layers", {{"head", 0, 0}}}}}}}};
  return m;
}

}  // namespace dinemo::test
