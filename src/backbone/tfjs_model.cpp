// TF.js layers model reader (include/dinemo/backbone/tfjs_model.hpp).
#include "dinemo/backbone/tfjs_model.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "dinemo/backbone/sha256.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::backbone {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, "the TF.js shards are little-endian");

/// The whole file, refusing one larger than `max_bytes` before reading it.
std::vector<std::uint8_t> ReadBounded(const fs::path& path, std::size_t max_bytes, const std::string& what) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  DINEMO_CHECK(!ec, path.string(), ": cannot open ", what, " (", ec.message(), ")");
  DINEMO_CHECK(size <= max_bytes, path.string(), ": ", what, " has ", size, " bytes, more than the limit ", max_bytes);
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good(), path.string(), ": cannot open ", what);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  DINEMO_CHECK(in.gcount() == static_cast<std::streamsize>(bytes.size()), path.string(), ": short read of ", what);
  return bytes;
}

/// Field access that names the file and the JSON path on failure.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  const json& Get(const json& obj, const std::string& key, const std::string& where) const {
    DINEMO_CHECK(obj.is_object(), file_, ": ", where, " is not an object");
    const auto it = obj.find(key);
    DINEMO_CHECK(it != obj.end(), file_, ": ", where, ".", key, " is missing");
    return *it;
  }
  const json* Find(const json& obj, const std::string& key) const {
    if (!obj.is_object()) return nullptr;
    const auto it = obj.find(key);
    return it == obj.end() || it->is_null() ? nullptr : &*it;
  }
  std::string String(const json& obj, const std::string& key, const std::string& where) const {
    const json& v = Get(obj, key, where);
    DINEMO_CHECK(v.is_string(), file_, ": ", where, ".", key, " is not a string");
    return v.get<std::string>();
  }
  const json& Array(const json& obj, const std::string& key, const std::string& where) const {
    const json& v = Get(obj, key, where);
    DINEMO_CHECK(v.is_array(), file_, ": ", where, ".", key, " is not an array");
    return v;
  }
  int Int(const json& v, const std::string& where, int lo, int hi) const {
    DINEMO_CHECK(v.is_number_integer() || (v.is_number_float() && std::floor(v.get<double>()) == v.get<double>()),
                 file_, ": ", where, " is not an integer");
    const double d = v.get<double>();
    DINEMO_CHECK(d >= lo && d <= hi, file_, ": ", where, " = ", d, " is outside [", lo, ", ", hi, "]");
    return static_cast<int>(d);
  }
  double Number(const json& v, const std::string& where) const {
    DINEMO_CHECK(v.is_number(), file_, ": ", where, " is not a number");
    const double d = v.get<double>();
    DINEMO_CHECK(std::isfinite(d), file_, ": ", where, " is not finite");
    return d;
  }
  bool Bool(const json& obj, const std::string& key, const std::string& where, bool fallback) const {
    const json* v = Find(obj, key);
    if (v == nullptr) return fallback;
    DINEMO_CHECK(v->is_boolean(), file_, ": ", where, ".", key, " is not a boolean");
    return v->get<bool>();
  }
  /// An int or a list of two ints (kernel_size, strides, dilation_rate).
  std::array<int, 2> Pair(const json& obj, const std::string& key, const std::string& where,
                          std::array<int, 2> fallback, int lo, int hi) const {
    const json* v = Find(obj, key);
    if (v == nullptr) return fallback;
    const std::string w = where + "." + key;
    if (!v->is_array()) {
      const int x = Int(*v, w, lo, hi);
      return {x, x};
    }
    DINEMO_CHECK(v->size() == 2, file_, ": ", w, " has ", v->size(), " entries, expected 2");
    return {Int((*v)[0], w + "[0]", lo, hi), Int((*v)[1], w + "[1]", lo, hi)};
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

constexpr int kMaxKernel = 64;
constexpr int kMaxChannels = 1 << 16;

void ParseConfig(const Reader& rd, const json& cfg, const std::string& where, TfjsLayer& L) {
  const auto& c = L.class_name;
  if (const json* df = rd.Find(cfg, "data_format")) {
    DINEMO_CHECK(df->is_string() && df->get<std::string>() == "channels_last", rd.file(), ": ", where,
                 ".data_format must be \"channels_last\"");
  }
  if (c == "InputLayer") {
    const json* s = rd.Find(cfg, "batch_input_shape");
    if (s == nullptr) s = rd.Find(cfg, "batch_shape");
    if (s != nullptr) {
      DINEMO_CHECK(s->is_array() && s->size() == 4, rd.file(), ": ", where,
                   ".batch_input_shape must be [batch, height, width, channels]");
      for (int i = 0; i < 3; ++i) {
        const json& d = (*s)[static_cast<std::size_t>(i + 1)];
        L.input_shape[i] = d.is_null() ? 0 : rd.Int(d, where + ".batch_input_shape", 1, 1 << 20);
      }
    }
  } else if (c == "Conv2D" || c == "DepthwiseConv2D") {
    L.kernel = rd.Pair(cfg, "kernel_size", where, {1, 1}, 1, kMaxKernel);
    L.strides = rd.Pair(cfg, "strides", where, {1, 1}, 1, kMaxKernel);
    L.dilation = rd.Pair(cfg, "dilation_rate", where, {1, 1}, 1, kMaxKernel);
    const std::string pad = rd.String(cfg, "padding", where);
    DINEMO_CHECK(pad == "same" || pad == "valid", rd.file(), ": ", where, ".padding is \"", pad,
                 "\", expected \"same\" or \"valid\"");
    L.same_padding = pad == "same";
    L.use_bias = rd.Bool(cfg, "use_bias", where, true);
    if (const json* a = rd.Find(cfg, "activation")) {
      DINEMO_CHECK(a->is_string(), rd.file(), ": ", where, ".activation is not a string");
      L.activation = a->get<std::string>();
    }
    if (c == "Conv2D") {
      L.filters = rd.Int(rd.Get(cfg, "filters", where), where + ".filters", 1, kMaxChannels);
      if (const json* g = rd.Find(cfg, "groups")) {
        DINEMO_CHECK(rd.Int(*g, where + ".groups", 1, kMaxChannels) == 1, rd.file(), ": ", where,
                     ".groups must be 1 (grouped convolutions are not supported)");
      }
    } else {
      const json* m = rd.Find(cfg, "depth_multiplier");
      L.depth_multiplier = m == nullptr ? 1 : rd.Int(*m, where + ".depth_multiplier", 1, kMaxChannels);
    }
  } else if (c == "ZeroPadding2D") {
    const json& p = rd.Get(cfg, "padding", where);
    const std::string w = where + ".padding";
    constexpr int kMaxPad = 1 << 10;
    if (!p.is_array()) {
      const int x = rd.Int(p, w, 0, kMaxPad);
      L.padding = {x, x, x, x};
    } else {
      DINEMO_CHECK(p.size() == 2, rd.file(), ": ", w, " has ", p.size(), " entries, expected 2");
      for (int axis = 0; axis < 2; ++axis) {
        const json& e = p[static_cast<std::size_t>(axis)];
        if (e.is_array()) {
          DINEMO_CHECK(e.size() == 2, rd.file(), ": ", w, "[", axis, "] has ", e.size(), " entries, expected 2");
          L.padding[2 * axis] = rd.Int(e[0], w, 0, kMaxPad);
          L.padding[2 * axis + 1] = rd.Int(e[1], w, 0, kMaxPad);
        } else {
          L.padding[2 * axis] = L.padding[2 * axis + 1] = rd.Int(e, w, 0, kMaxPad);
        }
      }
    }
  } else if (c == "BatchNormalization") {
    if (const json* e = rd.Find(cfg, "epsilon")) L.epsilon = rd.Number(*e, where + ".epsilon");
    DINEMO_CHECK(L.epsilon >= 0, rd.file(), ": ", where, ".epsilon is negative");
    L.center = rd.Bool(cfg, "center", where, true);
    L.scale = rd.Bool(cfg, "scale", where, true);
    if (const json* a = rd.Find(cfg, "axis")) {
      const json& ax = a->is_array() && a->size() == 1 ? (*a)[0] : *a;
      const int v = rd.Int(ax, where + ".axis", -1, 3);
      DINEMO_CHECK(v == -1 || v == 3, rd.file(), ": ", where, ".axis is ", v,
                   ", only the channel axis (-1, 3) is supported");
    }
  } else if (c == "ReLU") {
    if (const json* m = rd.Find(cfg, "max_value")) L.max_value = rd.Number(*m, where + ".max_value");
    if (const json* s = rd.Find(cfg, "negative_slope")) L.negative_slope = rd.Number(*s, where + ".negative_slope");
    if (const json* t = rd.Find(cfg, "threshold")) L.threshold = rd.Number(*t, where + ".threshold");
  } else if (c == "Activation") {
    L.activation = rd.String(cfg, "activation", where);
  }
}

/// Inbound layer names of a Keras 2 functional layer: [[["name", node, tensor, {kwargs}], ...]].
std::vector<std::string> ParseInbound(const Reader& rd, const json& nodes, const std::string& where) {
  std::vector<std::string> names;
  DINEMO_CHECK(nodes.is_array(), rd.file(), ": ", where, ".inbound_nodes is not an array");
  if (nodes.empty()) return names;
  DINEMO_CHECK(nodes.size() == 1, rd.file(), ": ", where, ".inbound_nodes has ", nodes.size(),
               " nodes (a shared layer), only one is supported");
  const json& node = nodes[0];
  DINEMO_CHECK(node.is_array(), rd.file(), ": ", where,
               ".inbound_nodes[0] is not a list of [layer, node, tensor, kwargs] (Keras 3 files are not supported)");
  for (std::size_t i = 0; i < node.size(); ++i) {
    const json& e = node[i];
    const std::string w = where + ".inbound_nodes[0][" + std::to_string(i) + "]";
    DINEMO_CHECK(e.is_array() && e.size() >= 3 && e[0].is_string(), rd.file(), ": ", w,
                 " is not [layer, node, tensor, ...]");
    DINEMO_CHECK(rd.Int(e[2], w + "[2]", 0, 1 << 20) == 0, rd.file(), ": ", w,
                 " reads output tensor ", e[2].dump(), " of a layer, only tensor 0 is supported");
    names.push_back(e[0].get<std::string>());
  }
  return names;
}

std::vector<TfjsLayer> ParseTopology(const Reader& rd, const json& root, const TfjsReadLimits& limits,
                                     std::string* topology_class) {
  const json* topo = &rd.Get(root, "modelTopology", "model.json");
  std::string where = "modelTopology";
  if (const json* mc = rd.Find(*topo, "model_config")) {
    topo = mc;
    where += ".model_config";
  }
  *topology_class = rd.String(*topo, "class_name", where);
  const json& config = rd.Get(*topo, "config", where);
  where += ".config";
  const bool sequential = *topology_class == "Sequential";
  DINEMO_CHECK(sequential || *topology_class == "Model" || *topology_class == "Functional", rd.file(), ": ",
               where, " class_name is \"", *topology_class, "\", expected Model, Functional or Sequential");
  const json& layers = sequential && config.is_array() ? config : rd.Array(config, "layers", where);
  DINEMO_CHECK(layers.size() <= limits.max_layers, rd.file(), ": ", where, ".layers has ", layers.size(),
               " entries, more than the limit ", limits.max_layers);
  std::vector<TfjsLayer> out;
  out.reserve(layers.size() + 1);
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const std::string w = where + ".layers[" + std::to_string(i) + "]";
    const json& l = layers[i];
    TfjsLayer L;
    L.class_name = rd.String(l, "class_name", w);
    const json& cfg = rd.Get(l, "config", w);
    L.name = rd.Find(l, "name") != nullptr ? rd.String(l, "name", w) : rd.String(cfg, "name", w + ".config");
    DINEMO_CHECK(!L.name.empty(), rd.file(), ": ", w, ".name is empty");
    const std::string lw = w + " (" + L.name + ")";
    ParseConfig(rd, cfg, lw + ".config", L);
    if (sequential) {
      if (out.empty() && L.class_name != "InputLayer") {  // Keras puts the input shape on the first layer
        TfjsLayer in;
        in.name = "input";
        in.class_name = "InputLayer";
        ParseConfig(rd, cfg, lw + ".config", in);
        in.class_name = "InputLayer";
        out.push_back(in);
      }
      if (!out.empty()) L.inputs = {out.back().name};
    } else {
      L.inputs = ParseInbound(rd, rd.Get(l, "inbound_nodes", lw), lw);
    }
    out.push_back(std::move(L));
  }
  return out;
}

std::size_t ElementBytes(const std::string& dtype) {
  if (dtype == "float32" || dtype == "int32") return 4;
  if (dtype == "uint16" || dtype == "float16") return 2;
  if (dtype == "uint8") return 1;
  return 0;
}

}  // namespace

float HalfToFloat(unsigned short h) {
  const std::uint32_t sign = (std::uint32_t{h} & 0x8000u) << 16;
  const std::uint32_t exp = (h >> 10) & 0x1f;
  std::uint32_t mant = h & 0x3ffu;
  std::uint32_t bits;
  if (exp == 0) {
    if (mant == 0) {
      bits = sign;
    } else {  // subnormal: normalise
      int e = -1;
      do {
        ++e;
        mant <<= 1;
      } while ((mant & 0x400u) == 0);
      bits = sign | (static_cast<std::uint32_t>(127 - 15 - e) << 23) | ((mant & 0x3ffu) << 13);
    }
  } else if (exp == 31) {
    bits = sign | 0x7f800000u | (mant << 13);
  } else {
    bits = sign | ((exp + 127 - 15) << 23) | (mant << 13);
  }
  return std::bit_cast<float>(bits);
}

const TfjsLayer* TfjsModel::FindLayer(const std::string& name) const {
  for (const auto& l : layers) {
    if (l.name == name) return &l;
  }
  return nullptr;
}

const TfjsTensor& TfjsModel::Weight(const std::string& layer, const std::string& what) const {
  const auto it = weights.find(layer + "/" + what);
  DINEMO_CHECK(it != weights.end(), path, ": layer '", layer, "' needs the weight '", layer, "/", what,
               "', which the weightsManifest does not list");
  return it->second;
}

TfjsModel ReadTfjsLayersModel(const std::string& model_json_path, const TfjsReadLimits& limits) {
  TfjsModel model;
  model.path = model_json_path;
  const fs::path json_path(model_json_path);
  const std::vector<std::uint8_t> text = ReadBounded(json_path, limits.max_json_bytes, "model.json");
  Sha256 sha;
  sha.Update(text);
  const json root = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  DINEMO_CHECK(!root.is_discarded(), model_json_path, ": not valid JSON");
  const Reader rd(model_json_path);
  DINEMO_CHECK(root.is_object(), model_json_path, ": the top level is not an object");
  if (const json* f = rd.Find(root, "format")) {
    DINEMO_CHECK(f->is_string() && f->get<std::string>() == "layers-model", model_json_path, ": format is ",
                 f->dump(), ", expected \"layers-model\" (a TF.js graph model cannot be read)");
  }
  model.layers = ParseTopology(rd, root, limits, &model.topology_class);

  const json& manifest = rd.Array(root, "weightsManifest", "model.json");
  const fs::path dir = json_path.parent_path();
  std::size_t total_bytes = 0, total_tensors = 0;
  for (std::size_t g = 0; g < manifest.size(); ++g) {
    const std::string gw = "weightsManifest[" + std::to_string(g) + "]";
    const json& group = manifest[g];
    const json& paths = rd.Array(group, "paths", gw);
    const json& specs = rd.Array(group, "weights", gw);
    total_tensors += specs.size();
    DINEMO_CHECK(total_tensors <= limits.max_tensors, model_json_path, ": ", gw, ": more than ", limits.max_tensors,
                 " tensors");
    // The group's shards, concatenated (TF.js splits one byte stream across them).
    std::vector<std::uint8_t> bytes;
    std::string shard_names;
    for (std::size_t p = 0; p < paths.size(); ++p) {
      const std::string pw = gw + ".paths[" + std::to_string(p) + "]";
      DINEMO_CHECK(paths[p].is_string(), model_json_path, ": ", pw, " is not a string");
      const fs::path rel(paths[p].get<std::string>());
      DINEMO_CHECK(!rel.empty() && rel.is_relative(), model_json_path, ": ", pw, " = ", rel,
                   " must be a relative path");
      for (const auto& part : rel) {
        DINEMO_CHECK(part != "..", model_json_path, ": ", pw, " = ", rel, " leaves the model's folder");
      }
      const fs::path shard = dir / rel;
      const auto b = ReadBounded(shard, limits.max_weight_bytes - total_bytes, "weight shard " + pw);
      total_bytes += b.size();
      sha.Update(b);
      bytes.insert(bytes.end(), b.begin(), b.end());
      shard_names += (shard_names.empty() ? "" : ", ") + shard.string();
    }
    std::size_t offset = 0;
    for (std::size_t t = 0; t < specs.size(); ++t) {
      const std::string tw = gw + ".weights[" + std::to_string(t) + "]";
      const json& spec = specs[t];
      const std::string name = rd.String(spec, "name", tw);
      const std::string nw = tw + " ('" + name + "')";
      const json& shape = rd.Array(spec, "shape", nw);
      DINEMO_CHECK(static_cast<int>(shape.size()) <= limits.max_rank, model_json_path, ": ", nw, ".shape has rank ",
                   shape.size(), ", more than ", limits.max_rank);
      TfjsTensor tensor;
      std::size_t count = 1;
      for (std::size_t d = 0; d < shape.size(); ++d) {
        const int n = rd.Int(shape[d], nw + ".shape[" + std::to_string(d) + "]", 0, 1 << 30);
        DINEMO_CHECK(n == 0 || count <= limits.max_weight_bytes / static_cast<std::size_t>(n), model_json_path, ": ",
                     nw, ".shape ", shape.dump(), " has more elements than the weight limit");
        count *= static_cast<std::size_t>(n);
        tensor.shape.push_back(n);
      }
      const std::string dtype = rd.String(spec, "dtype", nw);
      DINEMO_CHECK(dtype == "float32" || dtype == "int32", model_json_path, ": ", nw, ".dtype is \"", dtype,
                   "\", expected float32 or int32");
      std::string stored = dtype;
      double q_scale = 1.0, q_min = 0.0;
      if (const json* q = rd.Find(spec, "quantization")) {
        stored = rd.String(*q, "dtype", nw + ".quantization");
        DINEMO_CHECK(stored == "uint8" || stored == "uint16" || stored == "float16", model_json_path, ": ", nw,
                     ".quantization.dtype is \"", stored, "\", expected uint8, uint16 or float16");
        if (stored != "float16") {
          q_scale = rd.Number(rd.Get(*q, "scale", nw + ".quantization"), nw + ".quantization.scale");
          q_min = rd.Number(rd.Get(*q, "min", nw + ".quantization"), nw + ".quantization.min");
        }
      }
      const std::size_t esize = ElementBytes(stored);
      const std::size_t need = count * esize;
      DINEMO_CHECK(offset <= bytes.size() && need <= bytes.size() - offset, model_json_path, ": ", nw, " needs bytes [",
                   offset, ", ", offset + need, ") of its group, but the shards (", shard_names, ") hold only ",
                   bytes.size(), " (truncated shard?)");
      const std::uint8_t* src = bytes.data() + offset;
      tensor.values.resize(count);
      for (std::size_t i = 0; i < count; ++i) {
        float v = 0.0f;
        if (stored == "float32") {
          std::memcpy(&v, src + 4 * i, 4);
        } else if (stored == "int32") {
          std::int32_t x;
          std::memcpy(&x, src + 4 * i, 4);
          v = static_cast<float>(x);
        } else if (stored == "uint8") {
          v = static_cast<float>(src[i] * q_scale + q_min);
        } else if (stored == "uint16") {
          std::uint16_t x;
          std::memcpy(&x, src + 2 * i, 2);
          v = static_cast<float>(x * q_scale + q_min);
        } else {
          std::uint16_t x;
          std::memcpy(&x, src + 2 * i, 2);
          v = HalfToFloat(x);
        }
        DINEMO_CHECK(std::isfinite(v), model_json_path, ": ", nw, " value ", i, " is not finite");
        tensor.values[i] = v;
      }
      offset += need;
      DINEMO_CHECK(model.weights.emplace(name, std::move(tensor)).second, model_json_path, ": ", nw,
                   " repeats a name listed before");
    }
    DINEMO_CHECK(offset == bytes.size(), model_json_path, ": ", gw, ": the shards (", shard_names, ") hold ",
                 bytes.size(), " bytes, the manifest describes ", offset);
  }
  model.sha256 = sha.HexDigest();
  return model;
}

}  // namespace dinemo::backbone
