#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>
#include <vector>

#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using dinemo::test::DataDir;
using dinemo::test::HaveData;
using dinemo::test::WriteText;

namespace {

// A minimal one-triangle glTF whose buffer URI is `uri` (the file `tri.bin` is written too).
std::string TriangleGltf(const std::string& uri, int mode = 4) {
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
  "meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":)" + std::to_string(mode) + R"(}]}],
  "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",
                "min":[0,0,0],"max":[1,1,0]}],
  "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
  "buffers":[{"byteLength":36,"uri":")" + uri + R"("}]})";
}

void WriteTriangleBin(const fs::path& p) {
  const float xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  dinemo::test::WriteText(p, std::string(reinterpret_cast<const char*>(xyz), sizeof(xyz)));
}

}  // namespace

TEST_CASE("ReadGltf reads the Khronos samples with the documented counts", "[io][gltf][data]") {
  struct Case {
    const char* rel;
    Eigen::Index nv, nf;
  };
  for (const Case c : {Case{"gltf/Box/glTF/Box.gltf", 24, 12}, Case{"gltf/Box/glTF_Binary/Box.glb", 24, 12},
                       Case{"gltf/Duck/glTF/Duck.gltf", 2399, 4212}, Case{"gltf/Duck/glTF_Binary/Duck.glb", 2399, 4212},
                       Case{"gltf/BoxTextured/BoxTextured.gltf", 24, 12}}) {
    if (!HaveData(c.rel)) continue;
    INFO(c.rel);
    const auto m = dinemo::io::ReadMesh(DataDir() / c.rel);
    CHECK(m.NumVertices() == c.nv);
    CHECK(m.NumFaces() == c.nf);
  }
  if (HaveData("gltf/Duck/glTF/Duck.gltf") && HaveData("gltf/Duck/glTF_Binary/Duck.glb")) {
    const auto ma = dinemo::io::ReadGltf(DataDir() / "gltf/Duck/glTF/Duck.gltf");
    const auto mb = dinemo::io::ReadGltf(DataDir() / "gltf/Duck/glTF_Binary/Duck.glb");
    CHECK(ma.vertices == mb.vertices);  // identical, not merely close
    CHECK(ma.faces == mb.faces);
  }
  if (HaveData("gltf/Box/glTF/Box.gltf") && HaveData("gltf/Box/glTF_Binary/Box.glb")) {
    // draco's two Box copies share buffers and accessors but not the root node matrix: the .gltf
    // translates by z = 2, the .glb rotates (x, y, z) -> (x, z, -y). Undo both and compare.
    const auto ma = dinemo::io::ReadGltf(DataDir() / "gltf/Box/glTF/Box.gltf");
    const auto mb = dinemo::io::ReadGltf(DataDir() / "gltf/Box/glTF_Binary/Box.glb");
    CHECK(ma.faces == mb.faces);
    REQUIRE(ma.NumVertices() == mb.NumVertices());
    for (Eigen::Index i = 0; i < ma.NumVertices(); ++i) {
      const Eigen::Vector3d p = ma.Vertex(i) - Eigen::Vector3d(0, 0, 2);
      CHECK(mb.Vertex(i) == Eigen::Vector3d(p.x(), p.z(), -p.y()));
    }
  }
}

TEST_CASE("ReadGltf composes node transforms like an independent numpy flattener", "[io][gltf][data]") {
  if (!dinemo::test::HavePython()) return;
  for (const char* rel : {"gltf/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf", "gltf/Duck/glTF/Duck.gltf",
                          "gltf/BoxTextured/BoxTextured.gltf"}) {
    if (!HaveData(rel)) continue;
    INFO(rel);
    const auto dir = dinemo::test::ScratchDir("gltf_oracle");
    const auto r = dinemo::test::RunPython(
        "gltf_flatten.py", dinemo::test::Quote((DataDir() / rel).string()) + " " +
                               dinemo::test::Quote((dir / "v.npy").string()) + " " +
                               dinemo::test::Quote((dir / "f.npy").string()));
    INFO(r.output);
    REQUIRE(r.status == 0);
    std::vector<std::size_t> vshape, fshape;
    const auto v = dinemo::io::ReadNpyAs<double>(dir / "v.npy", &vshape);
    const auto f = dinemo::io::ReadNpyAs<std::int32_t>(dir / "f.npy", &fshape);
    const auto m = dinemo::io::ReadGltf(DataDir() / rel);
    REQUIRE(vshape == std::vector<std::size_t>{static_cast<std::size_t>(m.NumVertices()), 3});
    REQUIRE(fshape == std::vector<std::size_t>{static_cast<std::size_t>(m.NumFaces()), 3});
    double max_err = 0;
    for (std::size_t i = 0; i < v.size(); ++i) max_err = std::max(max_err, std::abs(v[i] - m.vertices.data()[i]));
    CHECK(max_err < 1e-9);
    CHECK(std::equal(f.begin(), f.end(), m.faces.data()));
  }
  if (HaveData("gltf/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf")) {
    // The truck's wheels are one mesh instanced by two transformed nodes: the flattened mesh must
    // hold both copies at different places.
    const auto m = dinemo::io::ReadGltf(DataDir() / "gltf/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf");
    CHECK(m.NumVertices() > 0);
    const auto [lo, hi] = m.BoundingBox();
    CHECK((hi - lo).minCoeff() > 0.5);
  }
}

TEST_CASE("ReadGltf refuses URIs that leave the model folder or use a scheme", "[io][gltf][security]") {
  const auto dir = dinemo::test::ScratchDir("gltf_uri");
  fs::create_directories(dir / "model" / "sub");
  WriteTriangleBin(dir / "tri.bin");                 // outside the model folder
  WriteTriangleBin(dir / "model" / "sub" / "tri.bin");
  WriteTriangleBin(dir / "model" / "tri bin.bin");

  WriteText(dir / "model" / "ok.gltf", TriangleGltf("sub/tri.bin"));
  CHECK(dinemo::io::ReadGltf(dir / "model" / "ok.gltf").NumFaces() == 1);
  WriteText(dir / "model" / "ok2.gltf", TriangleGltf("sub/../sub/./tri.bin"));
  CHECK(dinemo::io::ReadGltf(dir / "model" / "ok2.gltf").NumFaces() == 1);
  WriteText(dir / "model" / "space.gltf", TriangleGltf("tri%20bin.bin"));
  CHECK(dinemo::io::ReadGltf(dir / "model" / "space.gltf").NumFaces() == 1);

  const std::pair<const char*, const char*> bad[] = {
      {"../tri.bin", "leaves the model folder"},
      {"sub/../../tri.bin", "leaves the model folder"},
      {"%2E%2E/tri.bin", "leaves the model folder"},
      {"/etc/passwd", "absolute"},
      {"file:///etc/passwd", "scheme"},
      {"http://example.com/tri.bin", "scheme"},
      {"C:/tri.bin", "scheme"},
  };
  for (const auto& [uri, why] : bad) {
    INFO(uri);
    WriteText(dir / "model" / "bad.gltf", TriangleGltf(uri));
    CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "model" / "bad.gltf"),
                      Catch::Contains("bad.gltf") && Catch::Contains(why));
  }
  // A symlink inside the folder that points outside is caught by the sandboxed file callbacks.
  std::error_code ec;
  fs::create_symlink(dir / "tri.bin", dir / "model" / "link.bin", ec);
  if (!ec) {
    WriteText(dir / "model" / "link.gltf", TriangleGltf("link.bin"));
    CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "model" / "link.gltf"), Catch::Contains("outside"));
  }
}

TEST_CASE("ReadGltf rejects non-triangle primitives and broken accessors clearly", "[io][gltf]") {
  const auto dir = dinemo::test::ScratchDir("gltf_bad");
  WriteTriangleBin(dir / "tri.bin");
  WriteText(dir / "strip.gltf", TriangleGltf("tri.bin", 5));
  CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "strip.gltf"), Catch::Contains("TRIANGLE_STRIP"));
  WriteText(dir / "points.gltf", TriangleGltf("tri.bin", 0));
  CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "points.gltf"), Catch::Contains("only TRIANGLES"));
  std::string over = TriangleGltf("tri.bin");
  over.replace(over.find("\"count\":3"), 9, "\"count\":4");
  WriteText(dir / "over.gltf", over);
  CHECK_THROWS_AS(dinemo::io::ReadGltf(dir / "over.gltf"), dinemo::Error);
  WriteText(dir / "json.gltf", "{ not json");
  CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "json.gltf"), Catch::Contains("JSON"));
  WriteText(dir / "fake.glb", "glTF\x01");
  CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "fake.glb"), Catch::Contains("fake.glb"));
}

TEST_CASE("ReadGltf bounds the node graph: a deep chain and a doubling DAG are refused, not followed",
          "[io][gltf][security]") {
  const auto dir = dinemo::test::ScratchDir("gltf_graph");
  WriteTriangleBin(dir / "tri.bin");
  // nodes: a chain of `n` nodes, node i → i + 1 (`fan` children each, all the same next node),
  // the last one holding the mesh.
  const auto graph = [&](int n, int fan) {
    auto doc = nlohmann::json::parse(TriangleGltf("tri.bin"));
    doc["nodes"] = nlohmann::json::array();
    for (int i = 0; i < n; ++i) {
      nlohmann::json node = nlohmann::json::object();
      if (i + 1 < n) node["children"] = std::vector<int>(static_cast<std::size_t>(fan), i + 1);
      else node["mesh"] = 0;
      doc["nodes"].push_back(node);
    }
    return doc.dump();
  };
  // Within the limits: a chain of 200, and a DAG of 2^10 paths, each instancing the triangle.
  WriteText(dir / "chain200.gltf", graph(200, 1));
  CHECK(dinemo::io::ReadGltf(dir / "chain200.gltf").NumFaces() == 1);
  WriteText(dir / "dag10.gltf", graph(11, 2));
  CHECK(dinemo::io::ReadGltf(dir / "dag10.gltf").NumFaces() == 1024);
  // Past them: refused with the file's name before the stack or the memory run out.
  WriteText(dir / "chain100k.gltf", graph(100000, 1));
  CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "chain100k.gltf"),
                    Catch::Contains("chain100k.gltf") && Catch::Contains("deeper than 256"));
  WriteText(dir / "dag40.gltf", graph(41, 2));
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedMesh(dir / "dag40.gltf"),
                    Catch::Contains("dag40.gltf") && Catch::Contains("more than the limit gltf_node_instances = 1048576"));
  // 2^18 instances (within the node limit) of a mesh declaring 300 vertices: 78.6 M vertices are
  // refused from the node graph's count, before one is read or instanced.
  auto wide = nlohmann::json::parse(graph(19, 2));
  wide["accessors"][0]["count"] = 300;
  WriteText(dir / "wide.gltf", wide.dump());
  CHECK_THROWS_WITH(dinemo::io::ReadGltf(dir / "wide.gltf"),
                    Catch::Contains("wide.gltf") && Catch::Contains("has 78643200 vertices once its nodes are instanced, more than the limit gltf_vertices = 67108864"));
}

TEST_CASE("a glTF that tinygltf refuses gives a message of bounded length", "[io][gltf]") {
  const auto dir = dinemo::test::ScratchDir("gltf_long_message");
  // A buffer that declares 10^12 bytes, with a 1 MB data URI that does not hold them: tinygltf
  // quotes the URI in its error.
  const std::string uri = "data:application/octet-stream;base64," + std::string(1 << 20, 'A');
  nlohmann::json j = {{"asset", {{"version", "2.0"}}},
                      {"buffers", {{{"byteLength", 1000000000000LL}, {"uri", uri}}}},
                      {"scenes", {{{"nodes", nlohmann::json::array()}}}}};
  WriteText(dir / "big.gltf", j.dump());
  try {
    (void)dinemo::io::ReadGltf(dir / "big.gltf");
    FAIL("the glTF was accepted");
  } catch (const dinemo::Error& e) {
    const std::string message = e.what();
    CHECK(message.find("big.gltf") != std::string::npos);
    CHECK(message.size() < 1000);
  }
}
