// Every loader against >= 1000 seeded mutations (byte flips, truncation, insertion, deletion,
// duplication, numeric-token swaps) of a valid file: each variant must either load a valid result
// or throw dinemo::Error. Anything else (another exception type, a crash, a sanitizer report)
// fails. Runs under ASan/UBSan in the Debug build of scripts/test.
#include <catch2/catch.hpp>

#include <functional>
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using namespace dinemo::io;

namespace {

constexpr int kVariants = 1000;

std::string Mutate(const std::string& base, std::mt19937& rng, bool text) {
  std::string s = base;
  auto pick = [&](std::size_t n) { return n == 0 ? std::size_t(0) : std::uniform_int_distribution<std::size_t>(0, n - 1)(rng); };
  const int ops = 1 + static_cast<int>(pick(3));
  for (int o = 0; o < ops; ++o) {
    switch (pick(text ? 7 : 6)) {
      case 0:  // flip bytes
        for (std::size_t k = 0, n = 1 + pick(4); k < n && !s.empty(); ++k) s[pick(s.size())] = static_cast<char>(pick(256));
        break;
      case 1:  // truncate
        s.resize(pick(s.size() + 1));
        break;
      case 2: {  // insert random bytes
        std::string ins(1 + pick(8), '\0');
        for (auto& c : ins) c = static_cast<char>(pick(256));
        s.insert(pick(s.size() + 1), ins);
        break;
      }
      case 3:  // delete a range
        if (!s.empty()) {
          const std::size_t at = pick(s.size());
          s.erase(at, 1 + pick(std::min<std::size_t>(64, s.size() - at)));
        }
        break;
      case 4:  // duplicate a range
        if (!s.empty()) {
          const std::size_t at = pick(s.size());
          s.insert(pick(s.size() + 1), s.substr(at, 1 + pick(32)));
        }
        break;
      case 5:  // overwrite a 32-bit word with an extreme value (lengths, counts, offsets)
        if (s.size() >= 4) {
          static constexpr std::uint32_t kWords[] = {0u, 1u, 0x7fffffffu, 0x80000000u, 0xffffffffu, 0xfffffff0u, 65536u};
          const std::uint32_t w = kWords[pick(std::size(kWords))];
          std::memcpy(s.data() + pick(s.size() - 3), &w, 4);
        }
        break;
      default: {  // swap a number token for an extreme one
        static const char* kTokens[] = {"-1", "0", "4294967296", "nan", "1e309", "-inf", "99999999999", "", "3.5", "2147483647"};
        std::size_t at = pick(s.size() + 1);
        while (at < s.size() && !std::isdigit(static_cast<unsigned char>(s[at]))) ++at;
        std::size_t end = at;
        while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '.')) ++end;
        s.replace(at, end - at, kTokens[pick(std::size(kTokens))]);
        break;
      }
    }
  }
  return s;
}

struct Stats {
  int loaded = 0, rejected = 0;
};

// `load` returns normally for a valid result (after its own checks) or throws dinemo::Error.
Stats Fuzz(const std::string& name, const std::string& base, const fs::path& file, bool text,
           const std::function<void(const fs::path&)>& load, unsigned seed) {
  std::mt19937 rng(seed);
  Stats st;
  load(file.parent_path() / dinemo::test::Cat("orig_", file.filename().string()));  // the base file itself is valid
  for (int v = 0; v < kVariants; ++v) {
    const std::string bytes = Mutate(base, rng, text);
    dinemo::test::WriteText(file, bytes);
    try {
      load(file);
      ++st.loaded;
    } catch (const dinemo::Error&) {
      ++st.rejected;
    } catch (const std::exception& e) {
      FAIL(name << " variant " << v << " threw a non-dinemo exception: " << e.what());
    }
  }
  std::cout << "robustness " << name << ": " << st.loaded << " loaded, " << st.rejected << " rejected\n";
  CHECK(st.rejected > 0);  // the mutations do break things
  return st;
}

void Case(const std::string& name, const fs::path& dir, const std::string& ext, const std::string& base, bool text,
          const std::function<void(const fs::path&)>& load, unsigned seed) {
  dinemo::test::WriteText(dir / dinemo::test::Cat("orig_", name, ext), base);
  Fuzz(name, base, dir / dinemo::test::Cat(name, ext), text, load, seed);
}

dinemo::NeuralMesh<float> SmallNeuralMesh() {
  dinemo::NeuralMesh<float> nm;
  nm.mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 30).Cast<float>();
  nm.vertex_features = Eigen::MatrixXf::Random(nm.mesh.NumVertices(), 5);
  nm.background_features = Eigen::MatrixXf::Random(3, 5);
  nm.Normalize();
  nm.category = "car";
  return nm;
}

}  // namespace

TEST_CASE("Every loader survives 1000 mutated variants of a valid file", "[io][robustness]") {
  const auto dir = dinemo::test::ScratchDir("robustness");
  auto mesh_check = [](const dinemo::TriangleMesh<double>& m) { m.Check("fuzz"); };

  Case("off", dir, ".off",
       "OFF\n# cube\n8 6 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
       "4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n",
       true, [&](const fs::path& p) { mesh_check(ReadOff(p)); }, 1);
  Case("obj", dir, ".obj",
       "# cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nvn 0 0 1\nvt 0.5 0.5\n"
       "f 1 4 3 2\nf 5/1 6/1 7/1 8/1\nf 1//1 2//1 6//1 5//1\nf -7 -6 -2 -3\no top\nf 3 4 8 7\nf 4 1 5 8\n",
       true, [&](const fs::path& p) { mesh_check(ReadObj(p)); }, 2);

  // glTF with an embedded buffer (self-contained) and the neural-mesh GLB, through ReadGltf.
  const auto nm = SmallNeuralMesh();
  SaveNeuralMesh(dir / "nm_src.gltf", nm);
  SaveNeuralMesh(dir / "nm_src.glb", nm);
  const std::string gltf = dinemo::test::ReadAll(dir / "nm_src.gltf");
  const std::string glb = dinemo::test::ReadAll(dir / "nm_src.glb");
  Case("gltf", dir, ".gltf", gltf, true, [&](const fs::path& p) { mesh_check(ReadGltf(p)); }, 3);
  Case("glb", dir, ".glb", glb, false, [&](const fs::path& p) { mesh_check(ReadGltf(p)); }, 4);
  Case("neural_glb", dir, ".glb", glb, false, [&](const fs::path& p) { LoadNeuralMesh(p).Check("fuzz"); }, 5);
  // ReadMeshFile: the neural-mesh or the plain path, by what a mutation leaves of extras.dinemo.
  Case("mesh_file_gltf", dir, ".gltf", gltf, true, [&](const fs::path& p) {
    const MeshFile f = ReadMeshFile(p);
    mesh_check(f.mesh);
    if (f.neural_mesh) f.neural_mesh->Check("fuzz");
  }, 12);
  if (dinemo::test::HaveData("gltf/Box/glTF_Binary/Box.glb"))
    Case("box_glb", dir, ".glb", dinemo::test::ReadAll(dinemo::test::DataDir() / "gltf/Box/glTF_Binary/Box.glb"), false,
         [&](const fs::path& p) { mesh_check(ReadGltf(p)); }, 6);

  // npy
  const std::vector<float> values = {1, 2, 3, 4, 5, 6.5f};
  WriteNpy<float>(dir / "src.npy", values, {2, 3});
  Case("npy", dir, ".npy", dinemo::test::ReadAll(dir / "src.npy"), false, [&](const fs::path& p) {
    const NpyArray a = ReadNpy(p);
    a.Check("fuzz");
    if (a.dtype != "<U1" && a.dtype.find('U') == std::string::npos && a.dtype.find('S') == std::string::npos)
      (void)NpyAs<double>(a, "fuzz");
  }, 7);

  // Images
  Image img{12, 9, 3, {}};
  img.pixels.resize(12 * 9 * 3);
  for (std::size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = static_cast<std::uint8_t>(i * 13);
  WritePng(dir / "src.png", img);
  WriteJpeg(dir / "src.jpg", img, 80);
  auto image_check = [](const fs::path& p) { ReadImage(p).Check("fuzz"); };
  Case("png", dir, ".png", dinemo::test::ReadAll(dir / "src.png"), false, image_check, 8);
  Case("jpeg", dir, ".jpg", dinemo::test::ReadAll(dir / "src.jpg"), false, image_check, 9);

  // Annotations
  const std::string json_base =
      dinemo::test::HaveData("pascal3d-sample/car_annotation.json")
          ? dinemo::test::ReadAll(dinemo::test::DataDir() / "pascal3d-sample/car_annotation.json")
          : std::string(R"({"azimuth": 1, "elevation": 0.5, "theta": 0, "distance": 5, "principal": [1, 2],
                           "bbox": [1, 2, 3, 4], "padding": [[0, 0], [1, 2], [0, 0]], "visible": [1, 2]})");
  Case("json", dir, ".json", json_base, true, [&](const fs::path& p) { (void)ReadNemoAnnotationJson(p); }, 10);
  if (dinemo::test::HaveData("pascal3d-sample/car_annotation.npz"))
    Case("npz", dir, ".npz", dinemo::test::ReadAll(dinemo::test::DataDir() / "pascal3d-sample/car_annotation.npz"),
         false, [&](const fs::path& p) { (void)ReadNemoAnnotationNpz(p); }, 11);
}
