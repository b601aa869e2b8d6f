// The dataset interchange layout: record round trip, lenient reading, errors naming file, line and
// field; whole datasets written as the CLI writes them (synth/synth_dataset.hpp into an
// io::DatasetWriter) are byte-reproducible and read back exactly.
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

#include "dinemo/correspond/semantic_correspondence.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/synth/synth_dataset.hpp"
#include "test_support.hpp"

using namespace dinemo;
namespace fs = std::filesystem;

namespace {
std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void Spit(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}
// Every regular file under `root`, relative path -> bytes.
std::map<std::string, std::string> Tree(const fs::path& root) {
  std::map<std::string, std::string> t;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) t[fs::relative(e.path(), root).generic_string()] = Slurp(e.path());
  return t;
}
std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("dataset record: round trip and lenient reading", "[synth][dataset]") {
  DatasetRecord r;
  r.id = "0007";
  r.image = "images/0007.png";
  r.mask = "masks/0007.png";
  r.viewpoint = {1.2345678901234567, 0.1, -0.05, 5.123};
  r.fx = r.fy = 1500;
  r.cx = 168;
  r.cy = 64;
  r.width = 336;
  r.height = 128;
  r.level = 2;
  r.keypoints = {{"left_front_wheel", 10.25, 20.5, true}, {"right_front_wheel", -3, 1e-9, false}};
  r.occlusion = 0.4567;
  r.scene = 3;
  r.bbox = std::array<double, 4>{1, 2, 300, 120};
  const std::string line = io::SerializeDatasetRecord(r);
  CHECK(line.find('\n') == std::string::npos);
  CHECK(io::ParseDatasetRecord(line, "mem") == r);

  // Unknown keys ignored, optional keys defaulted, level as a string, id as a number.
  const auto m = io::ParseDatasetRecord(
      R"({"id": 12, "features": "f.npy", "azimuth": 1, "elevation": 0.5, "fx": 375, "width": 84,
          "height": 32, "level": "L3", "extra": {"nested": [1, 2]}, "mask": null})",
      "mem");
  CHECK(m.id == "12");
  CHECK(m.viewpoint.theta == 0.0);
  CHECK(m.viewpoint.distance == 5.0);
  CHECK(m.fy == 375.0);
  CHECK(m.cx == 42.0);
  CHECK(m.cy == 16.0);
  CHECK(m.level == 3);
  CHECK(m.mask.empty());
  CHECK(m.keypoints.empty());
  CHECK(!m.bbox);
  // Keypoints as an array of [x, y] (visible by default).
  const auto k = io::ParseDatasetRecord(
      R"({"image": "a.png", "azimuth": 0, "elevation": 0, "fx": 1, "width": 4, "height": 4, "keypoints": [[1, 2], [3, 4, 0]]})",
      "mem");
  REQUIRE(k.keypoints.size() == 2);
  CHECK(k.keypoints[0].visible);
  CHECK(!k.keypoints[1].visible);
  CHECK(k.id.empty());
}

TEST_CASE("dataset reader: errors name the file, the line and the field", "[synth][dataset]") {
  const auto dir = test::ScratchDir("dataset_errors");
  const std::string good =
      R"({"id": "a", "features": "features/0000.npy", "azimuth": 0.5, "elevation": 0.1, "theta": 0, "distance": 5, "fx": 375, "fy": 375, "cx": 42, "cy": 16, "width": 84, "height": 32, "level": 0})";
  std::string second = good;
  second.replace(second.find(R"("id": "a")"), 9, R"("id": "b")");
  Spit(dir / "annotations.jsonl", good + "\n\n" + second + "\n");
  const auto ds = io::ReadDataset(dir);
  REQUIRE(ds.records.size() == 2);
  CHECK(ds.Resolve(ds.records[0].features) == dir / "features/0000.npy");

  const auto expect = [&](const std::string& second_line, const std::string& field) {
    Spit(dir / "annotations.jsonl", good + "\n" + second_line + "\n");
    const std::string msg = ErrorOf([&] { (void)io::ReadDataset(dir); });
    INFO(msg);
    CHECK(msg.find("annotations.jsonl") != std::string::npos);
    CHECK(msg.find("line 2") != std::string::npos);
    CHECK(msg.find(field) != std::string::npos);
  };
  expect(R"({"features": "f.npy", "elevation": 0, "fx": 1, "width": 4, "height": 4})", "'azimuth'");
  expect(R"({"features": "f.npy", "azimuth": "x", "elevation": 0, "fx": 1, "width": 4, "height": 4})", "'azimuth'");
  expect(R"({"features": "f.npy", "azimuth": 0, "elevation": 0, "fx": -1, "width": 4, "height": 4})", "focal");
  expect(R"({"features": "f.npy", "azimuth": 0, "elevation": 0, "fx": 1, "width": 4.5, "height": 4})", "'width'");
  expect(R"({"features": "f.npy", "azimuth": 0, "elevation": 0, "fx": 1, "width": 4, "height": 4, "level": 7})", "'level'");
  expect(R"({"azimuth": 0, "elevation": 0, "fx": 1, "width": 4, "height": 4})", "'features' or 'image'");
  expect(R"({"features": "f.npy", "azimuth": 0, "elevation": 0, "fx": 1, "width": 4, "height": 4, "keypoints": {"a": [1]}})", "keypoints.a");
  expect(R"({"features": "f.npy", "azimuth": 0,)", "not valid JSON");
  // Predictions and pairs name records by id: a repeated one is refused where it is read.
  expect(good, "id 'a' is also the id of line 1");
  CHECK_THROWS_AS(io::ReadDataset(dir / "missing"), Error);
}

TEST_CASE("synth-features dataset: same seed gives the same bytes and reads back what was written", "[synth][dataset]") {
  synth::SynthFeatureOptions o;
  o.seed = 21;
  o.features.dim = 12;
  o.features.front_back = 0.5;
  const auto levels = synth::ParseOcclusionLevels("all");
  const auto a = test::ScratchDir("synth_features_a"), b = test::ScratchDir("synth_features_b");
  const auto records = synth::WriteSynthFeatureDataset(io::DatasetWriter(a), o, 2, levels);
  (void)synth::WriteSynthFeatureDataset(io::DatasetWriter(b), o, 2, levels);
  const auto ta = Tree(a), tb = Tree(b);
  CHECK(ta.size() == 5 + 1 + 2 * 8);  // neural mesh (4) + annotations + dataset.json + 8 npy + 8 png
  CHECK(ta == tb);
  o.seed = 22;
  const auto c = test::ScratchDir("synth_features_c");
  (void)synth::WriteSynthFeatureDataset(io::DatasetWriter(c), o, 2, levels);
  CHECK(Tree(c).at("features/0000.npy") != ta.at("features/0000.npy"));

  const auto ds = io::ReadDataset(a);
  REQUIRE(ds.records.size() == 8);
  const synth::SynthFeatureGenerator gen([&] { auto x = o; x.seed = 21; return x; }());
  for (std::size_t i = 0; i < 8; ++i) {
    const auto& r = ds.records[i];
    CHECK(r == records[i]);
    CHECK(r.id == synth::DatasetRecordName(i, 8));
    CHECK(r.level == static_cast<int>(i % 4));
    const auto fm = io::ReadFeatureMapNpy(ds.Resolve(r.features));
    const auto s = gen.Generate(static_cast<int>(i / 4), levels[i % 4]);
    REQUIRE(fm.height() == 32);
    REQUIRE(fm.width() == 84);
    REQUIRE(fm.dim() == 12);
    CHECK(std::equal(fm.values().begin(), fm.values().end(), s.features.values().begin()));
    const auto mask = io::ReadImage(ds.Resolve(r.mask));
    CHECK(mask.channels == 1);
    CHECK(mask.pixels == s.mask);
  }
  const auto nm = io::LoadNeuralMesh(ds.NeuralMeshPath());
  CHECK(nm.vertex_features == gen.neural_mesh().vertex_features);
  std::vector<std::size_t> shape;
  const auto vf = io::ReadNpyAs<float>(ds.VertexFeaturesPath(), &shape);
  CHECK(shape == std::vector<std::size_t>{1024, 12});
  CHECK(std::equal(vf.begin(), vf.end(), gen.neural_mesh().vertex_features.data()));
  (void)io::ReadNpyAs<float>(ds.BackgroundFeaturesPath(), &shape);
  CHECK(shape == std::vector<std::size_t>{32, 12});
}

TEST_CASE("synth-cars dataset: reproducible, pairs list visible keypoints of both images", "[synth][dataset]") {
  synth::SynthCarOptions o;
  o.seed = 4;
  o.image_height = 64;
  o.image_width = 168;
  o.focal = 750;
  const auto levels = synth::ParseOcclusionLevels("L1");
  const auto a = test::ScratchDir("synth_cars_a"), b = test::ScratchDir("synth_cars_b");
  const auto records = synth::WriteSynthCarDataset(io::DatasetWriter(a), o, 4, levels, 5);
  (void)synth::WriteSynthCarDataset(io::DatasetWriter(b), o, 4, levels, 5);
  CHECK(Tree(a) == Tree(b));
  const auto ds = io::ReadDataset(a);
  REQUIRE(ds.records.size() == 4);
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(ds.records[i] == records[i]);
    const auto im = io::ReadImage(ds.Resolve(ds.records[i].image));
    CHECK(im.width == 168);
    CHECK(im.height == 64);
    CHECK(im.channels == 3);
    CHECK(ds.records[i].keypoints.size() == 12);
    CHECK(ds.records[i].level == 1);
  }
  std::istringstream list(Slurp(a / "pairs.txt"));
  std::string line;
  int n = 0;
  while (std::getline(list, line)) {
    ++n;
    const auto p = io::ReadKeypointPair(a / line);
    const auto find = [&](const std::string& id) {
      return *std::find_if(records.begin(), records.end(), [&](const auto& r) { return r.id == id; });
    };
    const auto& s = find(p.src_id);
    const auto& t = find(p.trg_id);
    CHECK(p.src_image == s.image);
    CHECK(p.trg_image == t.image);
    CHECK(p.src_bndbox == *s.bbox);
    REQUIRE(p.src_kps.size() == p.kps_ids.size());
    CHECK(!p.kps_ids.empty());
    for (std::size_t k = 0; k < p.kps_ids.size(); ++k) {
      const auto id = static_cast<std::size_t>(p.kps_ids[k]);
      CHECK(s.keypoints[id].visible);
      CHECK(t.keypoints[id].visible);
      CHECK(p.src_kps[k][0] == s.keypoints[id].x);
      CHECK(p.trg_kps[k][1] == t.keypoints[id].y);
      CHECK(p.kps_names[k] == std::string(synth::kCarKeypointNames[id]));
    }
    CHECK(p.viewpoint_variation == ViewpointVariation(AzimuthDifference(s.viewpoint.azimuth, t.viewpoint.azimuth)));
  }
  CHECK(n == 5);
  const auto ref = io::ReadMesh(a / "reference_car.off");
  CHECK(ref.NumVertices() == synth::BuildCar(synth::CarShape{}).mesh.NumVertices());
}

TEST_CASE("synth datasets: record names, level lists", "[synth][dataset]") {
  CHECK(synth::DatasetRecordName(7, 10) == "0007");
  CHECK(synth::DatasetRecordName(0, 0) == "0000");
  CHECK(synth::DatasetRecordName(123, 12000) == "00123");
  CHECK(synth::DatasetRecordName(12345, 12346) == "12345");
  const auto all = synth::ParseOcclusionLevels("all");
  REQUIRE(all.size() == 4);
  CHECK(all[3] == synth::OcclusionLevel::kL3);
  CHECK(synth::OcclusionLevelsText(all) == "L0,L1,L2,L3");
  CHECK(synth::OcclusionLevelsText(synth::ParseOcclusionLevels("l2")) == "L2");
  CHECK(ErrorOf([] { (void)synth::ParseOcclusionLevels("L4", "--level"); }).find("--level") != std::string::npos);
}

TEST_CASE("PCK of pair keypoints: radius alpha times the larger box side", "[synth][dataset][pck]") {
  PckCounter pck{0.125};
  const std::array<double, 4> box{10, 20, 90, 70};  // 80 wide, 50 high
  CHECK(pck.Threshold(box) == 10.0);
  const Eigen::Vector2d truth(50, 40);
  CHECK(pck.Correct(truth + Eigen::Vector2d(6, 8), truth, box));  // 10 px: on the radius
  CHECK(!pck.Correct(truth + Eigen::Vector2d(6, 8.01), truth, box));
  CHECK(!pck.Correct(Eigen::Vector2d(std::nan(""), 40), truth, box));
  pck.AddPair({truth, truth + Eigen::Vector2d(0, 11)}, {truth, truth}, box);
  pck.AddPair({truth}, {truth}, box);
  CHECK(pck.points == 3);
  CHECK(pck.correct == 2);
  CHECK(pck.PerPoint() == Approx(2.0 / 3.0));
  CHECK(pck.PerImage() == Approx(0.75));
}
