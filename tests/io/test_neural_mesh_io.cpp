#include <catch2/catch.hpp>

#include <array>
#include <cstdlib>
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using dinemo::NeuralMesh;

namespace {

NeuralMesh<float> RandomNeuralMesh(int dim, int background, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g;
  NeuralMesh<float> nm;
  nm.mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 200).Cast<float>();
  nm.vertex_features.resize(nm.mesh.NumVertices(), dim);
  for (Eigen::Index i = 0; i < nm.vertex_features.size(); ++i) nm.vertex_features.data()[i] = g(rng);
  nm.background_features.resize(background, dim);
  for (Eigen::Index i = 0; i < nm.background_features.size(); ++i) nm.background_features.data()[i] = g(rng);
  nm.Normalize();
  nm.category = "car \"quoted\" ünïcode";
  return nm;
}

void CheckIdentical(const NeuralMesh<float>& a, const NeuralMesh<float>& b) {
  CHECK(a.mesh.vertices == b.mesh.vertices);  // bit-exact
  CHECK(a.mesh.faces == b.mesh.faces);
  CHECK(a.vertex_features == b.vertex_features);
  CHECK(a.background_features.rows() == b.background_features.rows());
  if (a.background_features.rows() > 0) CHECK(a.background_features == b.background_features);
  CHECK(a.category == b.category);
}

std::string NodeExecutable() {
  const char* env = std::getenv("DINEMO_NODE");
  return env ? env : DINEMO_NODE_DEFAULT;
}
std::string NodeModules() {
  const char* env = std::getenv("DINEMO_NODE_MODULES");
  return env ? env : DINEMO_NODE_MODULES_DEFAULT;
}

// Runs the Khronos validator; returns false (with a loud skip) when node or the package is absent.
bool Validate(const fs::path& file, std::string& report) {
  if (NodeExecutable().empty() || !fs::exists(fs::path(NodeModules()) / "gltf-validator")) {
    std::cerr << "\n*** SKIPPED: glTF validator unavailable (node '" << NodeExecutable() << "', modules '"
              << NodeModules() << "'); run the node_oracles_npm_ci test first ***\n";
    WARN("SKIPPED: glTF validator unavailable");
    return false;
  }
  const auto r = dinemo::test::RunCommand("NODE_PATH=" + dinemo::test::Quote(NodeModules()) + " " +
                                          dinemo::test::Quote(NodeExecutable()) + " " +
                                          dinemo::test::Quote((dinemo::test::OraclesDir() / "validate_gltf.js").string()) +
                                          " " + dinemo::test::Quote(file.string()));
  report = r.output;
  REQUIRE(r.status == 0);
  return true;
}

}  // namespace

TEST_CASE("Neural mesh glTF: load(save(x)) is bit-exact and the validator reports 0 errors", "[io][neural_mesh]") {
  const auto dir = dinemo::test::ScratchDir("nm_rt");
  struct Case {
    int dim, background;
  };
  unsigned seed = 1;
  for (const Case c : {Case{128, 16}, Case{3, 0}, Case{1, 5}, Case{4, 1}, Case{5, 2}}) {
    const auto nm = RandomNeuralMesh(c.dim, c.background, seed++);
    for (const auto& [name, embed] : std::vector<std::pair<std::string, bool>>{
             {dinemo::test::Cat("d", std::to_string(c.dim), ".glb"), true},
             {dinemo::test::Cat("d", std::to_string(c.dim), "_embedded.gltf"), true},
             {dinemo::test::Cat("d", std::to_string(c.dim), " side car.gltf"), false}}) {
      INFO(name << " D=" << c.dim << " K=" << c.background);
      const auto p = dir / name;
      dinemo::io::SaveNeuralMesh(p, nm, {.embed_buffer = embed});
      if (!embed) CHECK(fs::exists(fs::path(p).replace_extension(".bin")));
      const auto back = dinemo::io::LoadNeuralMesh(p);
      CheckIdentical(nm, back);
      // The geometry is an ordinary glTF mesh for any reader.
      const auto geo = dinemo::io::ReadGltf(p);
      CHECK(geo.vertices == nm.mesh.vertices.cast<double>());
      CHECK(geo.faces == nm.mesh.faces);
      std::string report;
      if (Validate(p, report)) {
        INFO(report);
        CHECK_THAT(report, Catch::Contains("\"errors\":0,"));
        CHECK_THAT(report, Catch::Contains("\"warnings\":0,"));
      }
    }
  }
}

TEST_CASE("LoadNeuralMesh rejects files that are not dinemo neural meshes", "[io][neural_mesh]") {
  const auto dir = dinemo::test::ScratchDir("nm_bad");
  if (dinemo::test::HaveData("gltf/Box/glTF_Binary/Box.glb"))
    CHECK_THROWS_WITH(dinemo::io::LoadNeuralMesh(dinemo::test::DataDir() / "gltf/Box/glTF_Binary/Box.glb"),
                      Catch::Contains("not a dinemo neural mesh"));
  auto nm = RandomNeuralMesh(8, 2, 9);
  nm.vertex_features(0, 0) += 1.0f;  // no longer unit
  CHECK_THROWS_WITH(dinemo::io::SaveNeuralMesh(dir / "x.glb", nm), Catch::Contains("x.glb"));
  CHECK_FALSE(fs::exists(dir / "x.glb"));
  // Tamper with the extras: a feature dimension that disagrees with the attributes.
  const auto good = RandomNeuralMesh(8, 2, 10);
  dinemo::io::SaveNeuralMesh(dir / "t.gltf", good);
  std::string text = dinemo::test::ReadAll(dir / "t.gltf");
  const auto at = text.find("\"feature_dim\": 8");
  REQUIRE(at != std::string::npos);
  text.replace(at, 16, "\"feature_dim\": 9");
  dinemo::test::WriteText(dir / "t.gltf", text);
  CHECK_THROWS_WITH(dinemo::io::LoadNeuralMesh(dir / "t.gltf"), Catch::Contains("t.gltf"));
}

TEST_CASE("ReadMeshFile: one parse, the neural mesh where the file is one, its defects never read past",
          "[io][neural_mesh]") {
  const auto dir = dinemo::test::ScratchDir("nm_file");
  const auto nm = RandomNeuralMesh(6, 3, 11);
  for (const char* name : {"n.glb", "n.gltf", "n.GLB"}) {
    INFO(name);
    dinemo::io::SaveNeuralMesh(dir / name, nm);
    const auto file = dinemo::io::ReadMeshFile(dir / name);
    REQUIRE(file.neural_mesh.has_value());
    CheckIdentical(nm, *file.neural_mesh);
    CHECK(file.mesh.vertices == nm.mesh.vertices.cast<double>());
    CHECK(file.mesh.faces == nm.mesh.faces);
  }
  // Plain meshes: what ReadMesh gives, and no neural mesh.
  const dinemo::TriangleMesh<double> plain = nm.mesh.Cast<double>();
  dinemo::io::WriteMesh(dir / "p.glb", plain);
  dinemo::io::WriteMesh(dir / "p.off", plain);
  for (const char* name : {"p.glb", "p.off"}) {
    INFO(name);
    const auto file = dinemo::io::ReadMeshFile(dir / name);
    CHECK_FALSE(file.neural_mesh.has_value());
    const auto ref = dinemo::io::ReadMesh(dir / name);
    CHECK(file.mesh.vertices == ref.vertices);
    CHECK(file.mesh.faces == ref.faces);
  }
  if (dinemo::test::HaveData("gltf/Box/glTF_Binary/Box.glb")) {
    const auto box = dinemo::test::DataDir() / "gltf/Box/glTF_Binary/Box.glb";
    const auto file = dinemo::io::ReadMeshFile(box);
    CHECK_FALSE(file.neural_mesh.has_value());
    CHECK(file.mesh.vertices == dinemo::io::ReadGltf(box).vertices);  // node transforms applied
  }
  // A neural mesh with a defect is an error naming the file and the field, not a plain mesh.
  dinemo::io::SaveNeuralMesh(dir / "t.gltf", nm);
  const std::string text = dinemo::test::ReadAll(dir / "t.gltf");
  // Each edit replaces the first `from` after the mesh's "dinemo" extras.
  const auto extras = text.find("\"dinemo\":");
  REQUIRE(extras != std::string::npos);
  for (const auto& [from, to, message] : std::vector<std::array<std::string, 3>>{
           {"\"feature_dim\": 6", "\"feature_dim\": 9", "feature_dim 9"},
           {"\"version\": 1", "\"version\": 2", "format version 2"},
           {"\"category\": ", "\"kategory\": ", "lack 'category'"}}) {
    INFO(from << " -> " << to);
    std::string bad = text;
    const auto at = bad.find(from, extras);
    REQUIRE(at != std::string::npos);
    bad.replace(at, from.size(), to);
    dinemo::test::WriteText(dir / "t.gltf", bad);
    CHECK_THROWS_WITH(dinemo::io::ReadMeshFile(dir / "t.gltf"),
                      Catch::Contains("t.gltf") && Catch::Contains(message));
  }
}
