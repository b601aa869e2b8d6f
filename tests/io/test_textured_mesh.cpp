// Appearance of CAD models (io/mesh_io.hpp ReadTexturedMesh): glTF base colours, textures and
// vertex colours on the Khronos samples, COFF colours, OBJ materials and textures, the folder
// rule for every file a model names, and the vertex-colour glTF round trip.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/file_digest.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using dinemo::test::DataDir;
using dinemo::test::HaveData;

using dinemo::test::WriteText;

TEST_CASE("ReadTexturedGltf: the Duck's texture, its coordinates and material", "[io][gltf][texture][data]") {
  if (!HaveData("gltf/Duck/glTF/Duck.gltf") || !HaveData("gltf/Duck/glTF_Binary/Duck.glb")) return;
  const auto sep = dinemo::io::ReadTexturedMesh(DataDir() / "gltf/Duck/glTF/Duck.gltf");
  const auto glb = dinemo::io::ReadTexturedMesh(DataDir() / "gltf/Duck/glTF_Binary/Duck.glb");
  // The separate-file variant's texture is DuckCM.png itself, decoded independently.
  const auto png = dinemo::io::ReadImage(DataDir() / "gltf/Duck/glTF/DuckCM.png", 3);
  REQUIRE(sep.textures.size() == 1);
  CHECK(sep.textures[0].width == png.width);
  CHECK(sep.textures[0].height == png.height);
  CHECK(sep.textures[0].rgb == png.pixels);
  // The GLB (image in a buffer view) gives the same mesh, coordinates and texels.
  REQUIRE(glb.textures.size() == 1);
  CHECK(glb.textures[0].rgb == png.pixels);
  CHECK(glb.mesh.vertices == sep.mesh.vertices);
  CHECK(glb.corner_uv == sep.corner_uv);
  REQUIRE(sep.corner_uv.rows() == 3 * sep.mesh.NumFaces());
  CHECK((sep.corner_uv.array() >= 0).all());
  CHECK((sep.corner_uv.array() <= 1).all());
  // One asset material (textured) plus glTF's default for primitives without one.
  REQUIRE(sep.materials.size() == 2);
  CHECK(sep.materials[0].texture == 0);
  CHECK(sep.materials[1].texture == -1);
  CHECK(sep.vertex_colours.rows() == 0);
  CHECK(sep.HasAppearance());
}

TEST_CASE("ReadTexturedGltf: base colour factors as the JSON states them", "[io][gltf][texture][data]") {
  for (const std::string rel : {"gltf/Box/glTF/Box.gltf", "gltf/CesiumMilkTruck/glTF/CesiumMilkTruck.gltf"}) {
    if (!HaveData(rel)) continue;
    INFO(rel);
    const auto tm = dinemo::io::ReadTexturedMesh(DataDir() / rel);
    const auto doc = nlohmann::json::parse(dinemo::io::ReadFileText(DataDir() / rel));
    const auto& mats = doc["materials"];
    REQUIRE(tm.materials.size() == mats.size() + 1);
    for (std::size_t m = 0; m < mats.size(); ++m) {
      const auto& pbr = mats[m]["pbrMetallicRoughness"];
      const auto factor = pbr.contains("baseColorFactor") ? pbr["baseColorFactor"] : nlohmann::json({1, 1, 1, 1});
      for (int k = 0; k < 3; ++k) CHECK(tm.materials[m].base_colour[k] == Approx(factor[k].get<double>()));
      CHECK((tm.materials[m].texture >= 0) == pbr.contains("baseColorTexture"));
    }
    REQUIRE(tm.face_material.size() == static_cast<std::size_t>(tm.mesh.NumFaces()));
    for (const auto m : tm.face_material) CHECK(static_cast<std::size_t>(m) < tm.materials.size());
  }
}

TEST_CASE("ReadTexturedGltf: a texture file outside the model folder is refused", "[io][gltf][texture][security]") {
  const auto dir = dinemo::test::ScratchDir("textured_gltf_escape");
  if (!HaveData("gltf/Duck/glTF/Duck.gltf")) return;
  auto doc = nlohmann::json::parse(dinemo::io::ReadFileText(DataDir() / "gltf/Duck/glTF/Duck.gltf"));
  fs::copy_file(DataDir() / "gltf/Duck/glTF/Duck0.bin", dir / "Duck0.bin");
  doc["images"][0]["uri"] = "../DuckCM.png";
  WriteText(dir / "escape.gltf", doc.dump());
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedMesh(dir / "escape.gltf"), Catch::Contains("leaves the model folder"));
  doc["images"][0]["uri"] = "missing.png";
  WriteText(dir / "missing.gltf", doc.dump());
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedMesh(dir / "missing.gltf"), Catch::Contains("missing.png"));
}

TEST_CASE("ReadTexturedOff: COFF vertex colours, integer and float columns", "[io][off][texture]") {
  const auto dir = dinemo::test::ScratchDir("textured_off");
  WriteText(dir / "int.off", "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 128 0 255\n0 1 0 0 0 64 255\n3 0 1 2\n");
  WriteText(dir / "float.off", "COFF\n3 1 0\n0 0 0 1.0 0 0\n1 0 0 0 0.5 0\n0 1 0 0 0 0.25\n3 0 1 2\n");
  const auto a = dinemo::io::ReadTexturedMesh(dir / "int.off");
  REQUIRE(a.vertex_colours.rows() == 3);
  CHECK(a.vertex_colours(0, 0) == Approx(1.0));
  CHECK(a.vertex_colours(1, 1) == Approx(dinemo::SrgbToLinear(128)));
  CHECK(a.vertex_colours(2, 2) == Approx(dinemo::SrgbToLinear(64)));
  CHECK(a.vertex_colours(0, 1) == 0.0f);
  const auto b = dinemo::io::ReadTexturedMesh(dir / "float.off");
  CHECK(b.vertex_colours(1, 1) == Approx(dinemo::SrgbToLinear(128)));  // 0.5 · 255 rounds to 128
  WriteText(dir / "plain.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  CHECK_FALSE(dinemo::io::ReadTexturedMesh(dir / "plain.off").HasAppearance());
  WriteText(dir / "bad.off", "COFF\n3 1 0\n0 0 0 300 0 0\n1 0 0 0 0 0\n0 1 0 0 0 0\n3 0 1 2\n");
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedMesh(dir / "bad.off"), Catch::Contains("outside 0..255"));
}

TEST_CASE("ReadTexturedObj: Kd, map_Kd, flipped v and per-face materials", "[io][obj][texture]") {
  const auto dir = dinemo::test::ScratchDir("textured_obj");
  dinemo::io::Image tex;
  tex.width = 2;
  tex.height = 1;
  tex.channels = 3;
  tex.pixels = {10, 20, 30, 40, 50, 60};
  dinemo::io::WritePng(dir / "tex.png", tex);
  WriteText(dir / "m.mtl", "newmtl red\nKd 0.5 0.25 0\nnewmtl tex\nKd 1 1 1\nmap_Kd tex.png\n");
  WriteText(dir / "m.obj",
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
            "usemtl red\nf 1/1 2/2 3/3\nusemtl tex\nf 2/2 4/1 3/3\n");
  const auto tm = dinemo::io::ReadTexturedMesh(dir / "m.obj");
  REQUIRE(tm.materials.size() == 3);
  CHECK(tm.materials[0].base_colour.isApprox(Eigen::Vector3f(0.5f, 0.25f, 0.0f)));
  CHECK(tm.materials[0].texture == -1);
  CHECK(tm.materials[1].texture == 0);
  REQUIRE(tm.textures.size() == 1);
  CHECK(tm.textures[0].rgb == tex.pixels);
  CHECK(tm.face_material == std::vector<std::int32_t>{0, 1});
  REQUIRE(tm.corner_uv.rows() == 6);
  CHECK(tm.corner_uv(0, 1) == 1.0f);  // OBJ v = 0 (bottom) is glTF v = 1
  CHECK(tm.corner_uv(2, 1) == 0.0f);
  CHECK(tm.corner_uv(1, 0) == 1.0f);
  // Geometry-only reading opens no other file and gives the same mesh.
  CHECK(dinemo::io::ReadMesh(dir / "m.obj").vertices == tm.mesh.vertices);
  WriteText(dir / "escape.obj", "mtllib ../m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedMesh(dir / "escape.obj"), Catch::Contains("leaves the model folder"));
  WriteText(dir / "absent.obj", "mtllib none.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedMesh(dir / "absent.obj"), Catch::Contains("none.mtl"));
  // Found by tests/fuzz (obj): a library name longer than the file system allows made
  // std::filesystem throw its own exception instead of dinemo::Error.
  WriteText(dir / "long.obj", "mtllib " + std::string(300, 'x') + ".mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  CHECK_THROWS_AS(dinemo::io::ReadTexturedObj(dir / "long.obj"), dinemo::Error);
  CHECK_THROWS_WITH(dinemo::io::ReadTexturedObj(dir / "long.obj"), Catch::Contains("does not exist (File name too long)"));
}

TEST_CASE("WriteTexturedGltf round-trips vertex colours exactly", "[io][gltf][texture]") {
  const auto dir = dinemo::test::ScratchDir("textured_roundtrip");
  dinemo::TexturedMesh m;
  m.mesh.vertices.resize(3, 3);
  m.mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0.5;
  m.mesh.faces.resize(1, 3);
  m.mesh.faces << 0, 1, 2;
  m.vertex_colours.resize(3, 3);
  m.vertex_colours << 0.1f, 0.2f, 0.3f, 1.0f, 0.0f, 0.5f, 0.25f, 0.75f, 0.125f;
  for (const char* name : {"c.glb", "c.gltf"}) {
    dinemo::io::WriteTexturedGltf(dir / name, m);
    const auto back = dinemo::io::ReadTexturedMesh(dir / name);
    CHECK(back.vertex_colours == m.vertex_colours);
    CHECK(back.mesh.vertices == m.mesh.vertices);
    CHECK(back.mesh.faces == m.mesh.faces);
  }
  m.textures.push_back({1, 1, {1, 2, 3}});
  CHECK_THROWS_WITH(dinemo::io::WriteTexturedGltf(dir / "t.glb", m), Catch::Contains("vertex colours only"));
}

TEST_CASE("Sha256File matches the standard test vector", "[io][digest]") {
  const auto dir = dinemo::test::ScratchDir("sha256");
  WriteText(dir / "abc", "abc");
  CHECK(dinemo::io::Sha256File(dir / "abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(dinemo::io::Sha256Bytes("abc") == dinemo::io::Sha256File(dir / "abc"));
  CHECK(dinemo::io::Sha256Bytes("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK_THROWS_WITH(dinemo::io::Sha256File(dir / "none"), Catch::Contains("none"));
}
