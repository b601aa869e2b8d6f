#pragma once
// --backbone SPEC for every command that extracts features: the spec names an extractor, this
// header builds it as a dinemo::AnyExtractor with its identity. Specs (docs/backbones.md):
//   classical                      the built-in extractor (stride 8, D = 128)
//   onnx:FILE.onnx                 any ONNX model through dinemo::onnx, preprocessing from the
//                                  sidecar FILE.onnx.json (or --backbone-config JSON)
//   tfjs:MODEL.json[:LAYER,...][@SCALE]   a TF.js layers CNN run natively (dinemo::backbone)
//   mobilenetv2                    nsfwjs' MobileNetV2 fetched by scripts/fetch_models,
//                                  layers block_5_add,block_12_add,block_15_add at input scale 2
//   dinov2:FILE.pth[:BLOCKS]       a DINOv2 ViT run natively (dinemo::backbone) from its official
//   dinov2:FILE.safetensors[:BLOCKS]  checkpoint; BLOCKS = comma-separated block indices whose
//                                  final-norm tokens are concatenated (default: the last block);
//                                  --backbone-pca P.safetensors projects them (dinemo pca)

#include <CLI/CLI.hpp>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_util.hpp"
#include "progress.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/features/any_extractor.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/file_digest.hpp"
#if DINEMO_CLI_WITH_ONNX
#include "dinemo/onnx/onnx_extractor.hpp"
#endif
#if DINEMO_CLI_WITH_BACKBONE
#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/backbone/feature_pca.hpp"
#include "dinemo/backbone/tfjs_cnn_extractor.hpp"
#endif

namespace dinemo::cli {

struct BackboneArgs {
  std::string spec = "classical";
  std::string config;  // JSON preprocessing of an onnx: model (default: FILE.onnx.json)
  std::string pca;     // a dinov2: backbone's projection (dinemo pca), or empty
  int threads = 1;
  bool allow_mismatch = false;
};

/// Adds --backbone, --backbone-config, --backbone-threads and (with `estimating`)
/// --allow-backbone-mismatch to `sub`.
inline void AddBackboneOptions(CLI::App& sub, BackboneArgs& a, bool estimating) {
  sub.add_option("--backbone", a.spec,
                 "Feature extractor: classical | mobilenetv2 | tfjs:MODEL.json[:LAYER,...][@SCALE] | onnx:FILE.onnx | "
                 "dinov2:FILE.pth|FILE.safetensors[:BLOCK,...]")
      ->capture_default_str();
  sub.add_option("--backbone-config", a.config,
                 "Preprocessing of an onnx: backbone, a JSON file or the JSON itself, e.g. "
                 "'{\"input\": [224, 224], \"stride\": 14}' (default: the sidecar FILE.onnx.json)");
  sub.add_option("--backbone-pca", a.pca,
                 "A PCA fitted by `dinemo pca` on this dinov2: backbone's features: project them onto it "
                 "(the mesh then records the projection)");
  sub.add_option("--backbone-threads", a.threads, "Threads of the backbone's forward (0: every core)")
      ->check(dinemo::cli::kThreads)->capture_default_str();
  if (estimating)
    sub.add_flag("--allow-backbone-mismatch", a.allow_mismatch,
                 "Use a neural mesh with features of another backbone (experiments only)");
}

/// The folder scripts/fetch_models fills: $DINEMO_MODELS_DIR; else `models` in the build tree of
/// this executable (build/apps/dinemo/dinemo → build/models, where scripts/test and the tests'
/// fixture put it); else build/models under the current directory.
inline std::filesystem::path ModelsDir() {
  namespace fs = std::filesystem;
  const char* env = std::getenv("DINEMO_MODELS_DIR");
  if (env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path tree = exe.parent_path().parent_path().parent_path() / "models";
    if (fs::is_directory(tree, ec)) return tree;
  }
  return fs::path("build") / "models";
}

#if DINEMO_CLI_WITH_ONNX
/// The preprocessing of an ONNX backbone from its JSON sidecar: {"input": [H, W] or
/// "multiple", "stride": s, "mean": [3], "std": [3], "scale": x, "channels": "RGB"|"BGR",
/// "output": name, "normalize": bool, "fusion": bool}; absent keys keep OnnxExtractorOptions'
/// defaults.
/// `sidecar` is a file, or the JSON itself when it starts with '{' (--backbone-config on the
/// command line).
inline dinemo::onnx::OnnxExtractorOptions OnnxOptionsFromJson(const std::filesystem::path& model,
                                                               const std::string& sidecar) {
  using nlohmann::json;
  const bool inline_json = !sidecar.empty() && sidecar.front() == '{';
  const std::string source = inline_json ? std::string("--backbone-config") : sidecar;
  json doc;
  try {
    doc = json::parse(inline_json ? sidecar : dinemo::io::ReadFileText(sidecar));
  } catch (const json::exception& e) {
    Fail(source, ": not valid JSON (", e.what(), ")");
  }
  DINEMO_CHECK(doc.is_object(), source, ": the backbone config must be a JSON object");
  dinemo::onnx::OnnxExtractorOptions o;
  o.net.model_path = model.string();
  for (const auto& item : doc.items()) {
    // Named references rather than a structured binding, which lambdas capture only from C++20
    // compilers that implement P1091 (not clang 14).
    const std::string& key = item.key();
    const nlohmann::json& value = item.value();
    const auto number = [&] {
      DINEMO_CHECK(value.is_number(), source, ": '", key, "' must be a number");
      return value.get<double>();
    };
    const auto triple = [&] {
      DINEMO_CHECK(value.is_array() && value.size() == 3 && value[0].is_number() && value[1].is_number() &&
                       value[2].is_number(),
                   source, ": '", key, "' must be an array of 3 numbers");
      return std::array<float, 3>{value[0].get<float>(), value[1].get<float>(), value[2].get<float>()};
    };
    if (key == "input") {
      if (value.is_string()) {
        DINEMO_CHECK(value == "multiple", source, ": 'input' must be [H, W] or \"multiple\"");
        o.preprocess.resize = dinemo::onnx::ResizePolicy::kFitStride;
      } else {
        DINEMO_CHECK(value.is_array() && value.size() == 2 && value[0].is_number_integer() &&
                         value[1].is_number_integer(),
                     source, ": 'input' must be [H, W] or \"multiple\"");
        o.preprocess.input_height = value[0].get<int>();
        o.preprocess.input_width = value[1].get<int>();
      }
    } else if (key == "stride") {
      o.preprocess.stride = static_cast<int>(number());
    } else if (key == "mean") {
      o.preprocess.mean = triple();
    } else if (key == "std") {
      o.preprocess.std = triple();
    } else if (key == "scale") {
      o.preprocess.scale = static_cast<float>(number());
    } else if (key == "channels") {
      DINEMO_CHECK(value == "RGB" || value == "BGR", source, ": 'channels' must be \"RGB\" or \"BGR\"");
      o.preprocess.channels = value == "RGB" ? dinemo::onnx::ChannelOrder::kRGB : dinemo::onnx::ChannelOrder::kBGR;
    } else if (key == "output") {
      DINEMO_CHECK(value.is_string(), source, ": 'output' must be a string");
      o.net.output_name = value.get<std::string>();
    } else if (key == "normalize" || key == "fusion") {
      DINEMO_CHECK(value.is_boolean(), source, ": '", key, "' must be true or false");
      (key == "normalize" ? o.normalize : o.net.enable_fusion) = value.get<bool>();
    } else {
      Fail(source, ": unknown key '", key, "' (input, stride, mean, std, scale, channels, output, normalize, fusion)");
    }
  }
  o.Check();
  return o;
}
#endif

/// An extractor whose every Extract runs under an ActivityLine `label`: for a forward that
/// reports no steps of its own (an ONNX network in OpenCV's dnn, the classical features).
template <dinemo::FeatureExtractor E>
class ShowsActivity {
 public:
  ShowsActivity(std::shared_ptr<E> inner, std::string label) : inner_(std::move(inner)), label_(std::move(label)) {}
  [[nodiscard]] dinemo::FeatureMap<float> Extract(const dinemo::ImageViewU8& image) {
    return WithActivity(label_, [&] { return inner_->Extract(image); });
  }
  [[nodiscard]] int Stride() const { return static_cast<int>(inner_->Stride()); }
  [[nodiscard]] int Dim() const { return static_cast<int>(inner_->Dim()); }

 private:
  std::shared_ptr<E> inner_;
  std::string label_;
};

/// Builds the extractor a spec names (errors name the spec and the file).
inline dinemo::AnyExtractor MakeBackbone(const BackboneArgs& a) {
  // 0 threads means every core, as --threads does in every command.
  const int threads = a.threads > 0 ? a.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  namespace fs = std::filesystem;
  const std::string& spec = a.spec;
  DINEMO_CHECK(a.pca.empty() || spec.rfind("dinov2:", 0) == 0, "--backbone-pca ", a.pca,
               ": only dinov2: backbones take a PCA (the backbone is ", spec, ")");
  if (spec == "classical") {
    auto e = std::make_shared<dinemo::ClassicalExtractor>();
    const std::string id = "classical:stride=" + std::to_string(e->Stride()) + ":dim=" + std::to_string(e->Dim());
    return {std::make_shared<ShowsActivity<dinemo::ClassicalExtractor>>(e, "classical features"), id};
  }
  if (spec.rfind("onnx:", 0) == 0) {
#if DINEMO_CLI_WITH_ONNX
    const fs::path model = spec.substr(5);
    DINEMO_CHECK(fs::is_regular_file(model), "--backbone ", spec, ": ", model.string(), " is not a file");
    const std::string sidecar = a.config.empty() ? model.string() + ".json" : a.config;
    const bool inline_json = sidecar.front() == '{';
    DINEMO_CHECK(inline_json || fs::is_regular_file(sidecar), "--backbone ", spec, ": no preprocessing config ",
                 sidecar, " (write one, see docs/backbones.md, or pass --backbone-config FILE or JSON)");
    auto o = OnnxOptionsFromJson(model, sidecar);
    o.net.threads = threads;
    auto e = std::make_shared<dinemo::onnx::OnnxExtractor>(o);
    std::ostringstream id;
    id << "onnx:" << model.filename().string() << "@" << dinemo::io::Sha256File(model).substr(0, 16)
       << ":input=" << (o.preprocess.resize == dinemo::onnx::ResizePolicy::kFitStride
                            ? std::string("multiple")
                            : std::to_string(o.preprocess.input_height) + "x" + std::to_string(o.preprocess.input_width))
       << ":stride=" << e->Stride() << ":dim=" << e->Dim() << ":config@"
       << (inline_json ? dinemo::io::Sha256Bytes(sidecar) : dinemo::io::Sha256File(sidecar)).substr(0, 16);
    return {std::make_shared<ShowsActivity<dinemo::onnx::OnnxExtractor>>(e, "onnx forward"), id.str()};
#else
    Fail("--backbone ", spec, ": this dinemo was built without dinemo::onnx (OpenCV's dnn module was not found)");
#endif
  }
  if (spec.rfind("dinov2:", 0) == 0) {
#if DINEMO_CLI_WITH_BACKBONE
    dinemo::backbone::Dinov2Options o;
    std::string file = spec.substr(7);
    // A trailing ":BLOCKS" is a comma-separated list of integers.
    if (const auto colon = file.rfind(':'); colon != std::string::npos &&
        file.find_first_not_of("-0123456789,", colon + 1) == std::string::npos && colon + 1 < file.size()) {
      std::stringstream ss(file.substr(colon + 1));
      for (std::string b; std::getline(ss, b, ',');) {
        try {
          std::size_t used = 0;
          o.blocks.push_back(std::stoi(b, &used));
          DINEMO_CHECK(used == b.size(), "");
        } catch (...) {
          Fail("--backbone ", spec, ": '", b, "' is not a block index");
        }
      }
      file.resize(colon);
    }
    DINEMO_CHECK(fs::is_regular_file(file), "--backbone ", spec, ": ", file, " is not a file");
    o.checkpoint_path = file;
    o.threads = threads;
    o.on_block = LongCallProgress("dinov2 forward");
    auto e = std::make_shared<dinemo::backbone::Dinov2Extractor>(o);
    if (!a.pca.empty()) {
      dinemo::io::CheckInputFile(a.pca);
      auto fitted = dinemo::backbone::ReadFeaturePca(a.pca);
      DINEMO_CHECK(fitted.backbone == e->UnprojectedIdentity(), "--backbone-pca ", a.pca, ": fitted on the features of ",
                   fitted.backbone, ", not of ", e->UnprojectedIdentity(), " (run dinemo pca with this --backbone)");
      e->SetPca(std::make_shared<const dinemo::backbone::FeaturePca>(std::move(fitted.pca)));
    }
    const std::string id = e->Identity();
    return {e, id};
#else
    Fail("--backbone ", spec, ": this dinemo was built without dinemo::backbone");
#endif
  }
  std::string tfjs;
  if (spec == "mobilenetv2") tfjs = (ModelsDir() / "mobilenet_v2" / "model.json").string() +
                                    ":block_5_add,block_12_add,block_15_add@2";
  else if (spec.rfind("tfjs:", 0) == 0) tfjs = spec.substr(5);
  if (!tfjs.empty()) {
#if DINEMO_CLI_WITH_BACKBONE
    dinemo::backbone::TfjsCnnOptions o;
    std::string rest = tfjs;
    if (const auto at = rest.rfind('@'); at != std::string::npos) {
      try {
        std::size_t used = 0;
        o.input_scale = std::stoi(rest.substr(at + 1), &used);
        DINEMO_CHECK(used == rest.size() - at - 1, "");
      } catch (...) {
        Fail("--backbone ", spec, ": '", rest.substr(at + 1), "' after @ is not an integer input scale");
      }
      rest.resize(at);
    }
    if (const auto colon = rest.find(".json:"); colon != std::string::npos) {
      o.layers.clear();
      std::stringstream ss(rest.substr(colon + 6));
      for (std::string layer; std::getline(ss, layer, ',');) o.layers.push_back(layer);
      rest.resize(colon + 5);
    }
    o.model_path = rest;
    o.threads = threads;
    o.on_layer = LongCallProgress("cnn forward");
    DINEMO_CHECK(fs::is_regular_file(o.model_path), "--backbone ", spec, ": ", o.model_path,
                 " is not a file", spec == "mobilenetv2" ? " (run scripts/fetch_models, or set DINEMO_MODELS_DIR)" : "");
    auto e = std::make_shared<dinemo::backbone::TfjsCnnExtractor>(o);
    const std::string id = e->Identity();
    return {e, id};
#else
    Fail("--backbone ", spec, ": this dinemo was built without dinemo::backbone");
#endif
  }
  Fail("--backbone: unknown backbone '", spec, "' (classical, mobilenetv2, tfjs:MODEL.json[:LAYERS][@SCALE], onnx:FILE.onnx, "
       "dinov2:FILE.pth[:BLOCKS])");
}

}  // namespace dinemo::cli
