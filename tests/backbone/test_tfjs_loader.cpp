// The TF.js layers reader on malformed input: every failure is a dinemo::Error that names the file
// and the field, tensor or layer.
#include <catch2/catch.hpp>

#include <fstream>
#include <random>

#include "backbone/tiny_model.hpp"
#include "dinemo/backbone.hpp"
#include "test_support.hpp"

namespace {

using dinemo::backbone::CnnGraph;
using dinemo::backbone::ReadTfjsLayersModel;
using Catch::Matchers::Contains;

/// Reads the model and compiles `outputs`; the message of the dinemo::Error raised, or "" when
/// both succeed.
std::string LoadError(const std::string& path, const std::vector<std::string>& outputs = {"add"},
                      const dinemo::backbone::TfjsReadLimits& limits = {}) {
  try {
    const auto model = ReadTfjsLayersModel(path, limits);
    CnnGraph graph(model, outputs);
    return "";
  } catch (const dinemo::Error& e) {
    return e.what();
  }
}

void WriteText(const std::filesystem::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

}  // namespace

TEST_CASE("backbone: the reader gives back float32, uint8 and float16 tensors", "[backbone]") {
  const auto m = dinemo::test::MakeTinyModel();
  const auto path = m.Write(dinemo::test::ScratchDir("backbone_reader_ok"));
  const auto model = ReadTfjsLayersModel(path);
  CHECK(model.topology_class == "Model");
  CHECK(model.layers.size() == 12);
  REQUIRE(model.FindLayer("conv1") != nullptr);
  CHECK(model.FindLayer("conv1")->strides == std::array<int, 2>{2, 2});
  CHECK(model.FindLayer("relu1")->max_value == 6.0);
  CHECK(std::isinf(model.FindLayer("relu2")->max_value));
  CHECK(model.FindLayer("add")->inputs == std::vector<std::string>{"relu1", "bn3"});
  for (const auto& w : m.weights) {
    CAPTURE(w.name);
    const auto& t = model.weights.at(w.name);
    CHECK(t.shape == w.shape);
    CHECK(t.values == w.values);
  }
  CHECK(model.sha256.size() == 64);
  // The identity changes with one weight byte.
  auto m2 = m;
  m2.W("pw/bias").bytes[0] ^= 1;
  CHECK(ReadTfjsLayersModel(m2.Write(dinemo::test::ScratchDir("backbone_reader_ok2"))).sha256 != model.sha256);
  // A layer the outputs do not need may be of any class (the Dense head here).
  CHECK(LoadError(path, {"add"}).empty());
}

TEST_CASE("backbone: loader errors name the file and what is wrong", "[backbone]") {
  const auto dir = dinemo::test::ScratchDir("backbone_reader_errors");
  const auto base = dinemo::test::MakeTinyModel();

  SECTION("missing file, not JSON, not a layers model") {
    CHECK_THAT(LoadError((dir / "nope.json").string()), Contains("nope.json") && Contains("cannot open"));
    WriteText(dir / "bad.json", "{\"modelTopology\": [1, 2");
    CHECK_THAT(LoadError((dir / "bad.json").string()), Contains("bad.json") && Contains("not valid JSON"));
    auto j = base.ModelJson();
    j["format"] = "graph-model";
    WriteText(dir / "graph.json", j.dump());
    CHECK_THAT(LoadError((dir / "graph.json").string()), Contains("graph.json") && Contains("layers-model"));
  }
  SECTION("truncated shard") {
    const auto path = base.Write(dir);
    std::filesystem::resize_file(dir / "group1-shard1of1.bin", base.Shard().size() - 10);
    const auto e = LoadError(path);
    CHECK_THAT(e, Contains("model.json") && Contains("group1-shard1of1.bin") && Contains("truncated") &&
                      Contains("head/kernel"));
  }
  SECTION("a shard longer than the manifest") {
    const auto path = base.Write(dir);
    std::ofstream(dir / "group1-shard1of1.bin", std::ios::binary | std::ios::app) << "xyz";
    CHECK_THAT(LoadError(path), Contains("group1-shard1of1.bin") && Contains("the manifest describes"));
  }
  SECTION("missing shard, shard path leaving the folder") {
    base.Write(dir);
    WriteText(dir / "m1.json", base.ModelJson("other.bin").dump());
    CHECK_THAT(LoadError((dir / "m1.json").string()), Contains("other.bin") && Contains("weight shard"));
    WriteText(dir / "m2.json", base.ModelJson("../group1-shard1of1.bin").dump());
    CHECK_THAT(LoadError((dir / "m2.json").string()), Contains("m2.json") && Contains("leaves the model's folder"));
    WriteText(dir / "m3.json", base.ModelJson("/etc/passwd").dump());
    CHECK_THAT(LoadError((dir / "m3.json").string()), Contains("relative path"));
  }
  SECTION("wrong shape") {
    auto m = base;
    m.W("conv1/kernel").shape = {3, 3, 4, 3};  // same element count, wrong layout
    CHECK_THAT(LoadError(m.Write(dir)), Contains("conv1/kernel") && Contains("[3, 3, 4, 3]") &&
                                            Contains("needs [3, 3, 3, 4]"));
    m = base;
    m.W("bn2/gamma").shape = {2, 2};
    CHECK_THAT(LoadError(m.Write(dir)), Contains("bn2/gamma") && Contains("layer 'bn2'"));
  }
  SECTION("unknown layer class, when it is needed") {
    const auto path = base.Write(dir);
    CHECK_THAT(LoadError(path, {"head"}), Contains("model.json") && Contains("layer 'head'") &&
                                              Contains("class 'Dense'"));
    CHECK_THAT(LoadError(path, {"no_such_layer"}), Contains("'no_such_layer' is not in the model"));
  }
  SECTION("missing weight") {
    auto m = base;
    m.weights.erase(std::find_if(m.weights.begin(), m.weights.end(),
                                 [](const auto& w) { return w.name == "bn2/moving_variance"; }));
    CHECK_THAT(LoadError(m.Write(dir)), Contains("model.json") && Contains("'bn2/moving_variance'") &&
                                            Contains("layer 'bn2'"));
  }
  SECTION("bad fields") {
    auto j = base.ModelJson();
    j["modelTopology"]["model_config"]["config"]["layers"][2]["config"]["padding"] = "causal";
    WriteText(dir / "f1.json", j.dump());
    base.Write(dir);
    CHECK_THAT(LoadError((dir / "f1.json").string()), Contains("layers[2] (conv1).config.padding"));
    j = base.ModelJson();
    j["modelTopology"]["model_config"]["config"]["layers"][2]["config"]["kernel_size"] = {3, -1};
    WriteText(dir / "f2.json", j.dump());
    CHECK_THAT(LoadError((dir / "f2.json").string()), Contains("kernel_size[1]") && Contains("outside"));
    j = base.ModelJson();
    j["weightsManifest"][0]["weights"][0]["quantization"] = {{"dtype", "int4"}};
    WriteText(dir / "f3.json", j.dump());
    CHECK_THAT(LoadError((dir / "f3.json").string()), Contains("conv1/kernel") && Contains("int4"));
    j = base.ModelJson();
    j["weightsManifest"][0]["weights"][0]["shape"] = {1 << 30, 1 << 30, 1 << 30};
    WriteText(dir / "f4.json", j.dump());
    CHECK_THAT(LoadError((dir / "f4.json").string()), Contains("conv1/kernel") && Contains("more elements"));
    j = base.ModelJson();
    j["modelTopology"]["model_config"]["config"]["layers"][3]["inbound_nodes"] = {{{"conv9", 0, 0, {}}}};
    WriteText(dir / "f5.json", j.dump());
    CHECK_THAT(LoadError((dir / "f5.json").string()), Contains("layer 'bn1' reads 'conv9'"));
  }
  SECTION("limits are checked before allocating") {
    const auto path = base.Write(dir);
    dinemo::backbone::TfjsReadLimits small;
    small.max_weight_bytes = 100;
    CHECK_THAT(LoadError(path, {"add"}, small), Contains("more than the limit"));
    small = {};
    small.max_json_bytes = 100;
    CHECK_THAT(LoadError(path, {"add"}, small), Contains("model.json") && Contains("more than the limit"));
  }
}

TEST_CASE("backbone: mutated model.json files load or throw dinemo::Error, nothing else", "[backbone]") {
  const auto dir = dinemo::test::ScratchDir("backbone_reader_fuzz");
  const auto base = dinemo::test::MakeTinyModel();
  base.Write(dir);
  const std::string text = base.ModelJson().dump();
  std::mt19937 rng(2024);
  const std::string alphabet = "{}[]\",:0123456789-.eE \\ntruefalsnul";
  int loaded = 0, rejected = 0;
  for (int it = 0; it < 400; ++it) {
    std::string t = text;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t pos = rng() % t.size();
      const char ch = alphabet[rng() % alphabet.size()];
      switch (rng() % 4) {
        case 0: t[pos] = ch; break;
        case 1: t = t.substr(0, pos) + t.substr(std::min(t.size(), pos + 1 + rng() % 8)); break;
        case 2: t = t.substr(0, pos) + std::string(1, ch) + t.substr(pos); break;
        default: t.resize(pos); break;
      }
      if (t.empty()) t.push_back('{');
    }
    WriteText(dir / "model.json", t);
    try {
      const auto model = ReadTfjsLayersModel((dir / "model.json").string());
      CnnGraph graph(model, {"add"});
      std::vector<float> x(9 * 7 * 3, 0.5f);
      graph.Forward(x.data(), 9, 7);
      ++loaded;
    } catch (const dinemo::Error&) {
      ++rejected;
    }
  }
  CHECK(loaded + rejected == 400);
  CHECK(rejected > 0);
}
