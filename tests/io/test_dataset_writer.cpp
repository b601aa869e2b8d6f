// io::DatasetWriter: every piece of a dataset folder reads back as written (records and their
// files, pairs and their list, metadata, extra meshes and arrays), and the same calls give the
// same bytes.
#include <catch2/catch.hpp>

#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;

namespace dataset_writer_test {

dinemo::DatasetRecord WriterRecord(int width, int height, int level) {
  dinemo::DatasetRecord r;
  r.viewpoint = {1.25, 0.125, -0.0625, 4.5};
  r.fx = 375;
  r.fy = 380;
  r.cx = 0.5 * width;
  r.cy = 0.5 * height;
  r.width = width;
  r.height = height;
  r.level = level;
  return r;
}

// Writes one small dataset of every kind of piece into `dir`; returns its records.
std::vector<dinemo::DatasetRecord> WriteEveryPiece(const fs::path& dir) {
  const dinemo::io::DatasetWriter w(dir);
  std::vector<dinemo::DatasetRecord> records{WriterRecord(4, 2, 0), WriterRecord(6, 4, 2)};
  records[0].id = "0000";
  records[1].id = "0001";
  records[1].keypoints = {{"a", 1.5, 2.5, true}, {"b", 3, 1, false}};
  records[1].bbox = std::array<double, 4>{0.5, 0.5, 5.5, 3.5};
  dinemo::FeatureMap<float> fm(2, 4, 3);
  for (int i = 0; i < 24; ++i) fm.data()[i] = 0.5f * static_cast<float>(i) - 4.0f;
  w.WriteFeatureRecord(records[0].id, fm, std::vector<std::uint8_t>{0, 255, 255, 0, 0, 0, 255, 0}, records[0]);
  std::vector<std::uint8_t> rgb(6 * 4 * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>(7 * i);
  w.WriteImageRecord(records[1].id, 6, 4, rgb, {}, records[1]);
  w.WriteAnnotations(records);
  dinemo::KeypointPair p;
  p.id = "0000";
  p.src_image = records[1].image;
  p.trg_image = records[1].image;
  p.src_id = p.trg_id = records[1].id;
  p.kps_ids = {0};
  p.kps_names = {"a"};
  p.src_kps = {{1.5, 2.5}};
  p.trg_kps = {{1.5, 2.5}};
  p.src_bndbox = p.trg_bndbox = *records[1].bbox;
  w.WritePairs(std::vector{p});
  const std::vector<dinemo::io::DatasetWriter::MetadataField> meta = {
      {"generator", "test"}, {"seed", "", 7, true}, {"noise", "", 0.25, true}};
  w.WriteMetadata(meta);
  dinemo::TriangleMesh<double> tri;
  tri.vertices.resize(3, 3);
  tri.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0.5;
  tri.faces.resize(1, 3);
  tri.faces << 0, 1, 2;
  w.WriteOffMesh("extra.off", tri);
  w.WriteArray<double>("extra.npy", std::vector<double>{1, 2, 3, 4, 5, 6}, {2, 3});
  w.WriteArray<std::uint8_t>("parts.npy", std::vector<std::uint8_t>{3, 1}, {2});
  return records;
}

std::map<std::string, std::string> FilesUnder(const fs::path& root) {
  std::map<std::string, std::string> t;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) t[fs::relative(e.path(), root).generic_string()] = dinemo::test::ReadAll(e.path());
  return t;
}

}  // namespace dataset_writer_test

using namespace dataset_writer_test;

TEST_CASE("DatasetWriter: each piece reads back as written", "[io][dataset_writer]") {
  const auto dir = dinemo::test::ScratchDir("dataset_writer") / "new" / "folder";  // created by the writer
  const auto records = WriteEveryPiece(dir);

  CHECK(records[0].features == "features/0000.npy");
  CHECK(records[0].mask == "masks/0000.png");
  CHECK(records[1].image == "images/0001.png");
  CHECK(records[1].mask.empty());  // no mask given
  const auto ds = dinemo::io::ReadDataset(dir);
  REQUIRE(ds.records.size() == 2);
  CHECK(ds.records[0] == records[0]);
  CHECK(ds.records[1] == records[1]);

  const auto fm = dinemo::io::ReadFeatureMapNpy(ds.Resolve(records[0].features));
  REQUIRE(fm.values().size() == 24);
  CHECK(fm.height() == 2);
  CHECK(fm.width() == 4);
  CHECK(fm.values()[5] == -1.5f);
  CHECK(fm.values()[23] == 7.5f);
  const auto mask = dinemo::io::ReadImage(ds.Resolve(records[0].mask));
  CHECK(mask.channels == 1);
  CHECK(mask.width == 4);
  CHECK(mask.pixels == std::vector<std::uint8_t>{0, 255, 255, 0, 0, 0, 255, 0});
  const auto im = dinemo::io::ReadImage(ds.Resolve(records[1].image));
  CHECK(im.channels == 3);
  CHECK(im.width == 6);
  CHECK(im.height == 4);
  CHECK(im.pixels[10] == 70);

  CHECK(dinemo::test::ReadAll(dir / "pairs.txt") == "pairs/0000.json\n");
  const auto pair = dinemo::io::ReadKeypointPair(dir / "pairs" / "0000.json");
  CHECK(pair.src_id == "0001");
  CHECK(pair.kps_names == std::vector<std::string>{"a"});
  CHECK(pair.trg_kps[0][1] == 2.5);
  CHECK(pair.trg_bndbox == *records[1].bbox);

  CHECK(dinemo::test::ReadAll(dir / "dataset.json") ==
        "{\n  \"generator\": \"test\",\n  \"seed\": 7.0,\n  \"noise\": 0.25\n}\n");
  const auto tri = dinemo::io::ReadOff(dir / "extra.off");
  CHECK(tri.NumVertices() == 3);
  CHECK(tri.vertices(2, 2) == 0.5);
  CHECK(tri.faces(0, 2) == 2);
  std::vector<std::size_t> shape;
  CHECK(dinemo::io::ReadNpyAs<double>(dir / "extra.npy", &shape) == std::vector<double>{1, 2, 3, 4, 5, 6});
  CHECK(shape == std::vector<std::size_t>{2, 3});
  CHECK(dinemo::io::ReadNpyAs<std::uint8_t>(dir / "parts.npy", &shape) == std::vector<std::uint8_t>{3, 1});
  CHECK(shape == std::vector<std::size_t>{2});

  // The same calls into another folder give the same bytes, file for file.
  const auto again = dinemo::test::ScratchDir("dataset_writer_again");
  (void)WriteEveryPiece(again);
  CHECK(FilesUnder(dir) == FilesUnder(again));
}

TEST_CASE("DatasetWriter: no pairs give an empty list and no pairs folder, errors name the piece",
          "[io][dataset_writer]") {
  const auto dir = dinemo::test::ScratchDir("dataset_writer_empty");
  const dinemo::io::DatasetWriter w(dir);
  w.WritePairs({});
  CHECK(fs::exists(dir / "pairs.txt"));
  CHECK(dinemo::test::ReadAll(dir / "pairs.txt").empty());
  CHECK(!fs::exists(dir / "pairs"));

  dinemo::KeypointPair unnamed;
  unnamed.src_image = unnamed.trg_image = "images/a.png";
  CHECK_THROWS_WITH(w.WritePairs(std::vector{unnamed}), Catch::Contains("no id"));
  dinemo::DatasetRecord r = WriterRecord(2, 2, 0);
  CHECK_THROWS_WITH(w.WriteImageRecord("short", 2, 2, std::vector<std::uint8_t>(5, 0), {}, r),
                    Catch::Contains("image 'short'"));
  CHECK_THROWS_AS(dinemo::io::DatasetWriter(""), dinemo::Error);
}

TEST_CASE("records without pose fields are unlabeled and refuse to give a pose", "[io][dataset]") {
  const auto r = dinemo::io::ParseDatasetRecord(R"({"id": "u1", "image": "a.png", "fx": 100, "width": 64, "height": 32})",
                                                "line 1", "1");
  CHECK_FALSE(r.has_pose);
  CHECK_THROWS_WITH(r.T_cam_obj(), Catch::Contains("record 'u1' has no pose"));
  CHECK_THROWS_WITH(r.ToPoseRecord(), Catch::Contains("record 'u1' has no pose"));
  const std::string line = dinemo::io::SerializeDatasetRecord(r);
  CHECK(line.find("azimuth") == std::string::npos);
  CHECK(dinemo::io::ParseDatasetRecord(line, "again", "1") == r);
  // Some pose fields but not azimuth: an error naming the missing field, not an unlabeled record.
  CHECK_THROWS_WITH(dinemo::io::ParseDatasetRecord(R"({"image": "a.png", "elevation": 0.1, "fx": 100, "width": 64,
                                                      "height": 32})", "line 2", "2"),
                    Catch::Contains("azimuth"));
  const auto labelled = dinemo::io::ParseDatasetRecord(
      R"({"image": "a.png", "azimuth": 1, "elevation": 0.1, "fx": 100, "width": 64, "height": 32})", "line 3", "3");
  CHECK(labelled.has_pose);
  CHECK(labelled.viewpoint.azimuth == 1.0);
}
