#include <catch2/catch.hpp>

#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/npy.hpp"
#include "io_test_support.hpp"

using namespace dinemo::io;
namespace fs = std::filesystem;

TEST_CASE("NeMo annotation: JSON fields and the .npz twin agree", "[io][annotation][data]") {
  if (!dinemo::test::HaveData("pascal3d-sample/car_annotation.json") ||
      !dinemo::test::HaveData("pascal3d-sample/car_annotation.npz"))
    return;
  const auto js = ReadNemoAnnotationJson(dinemo::test::DataDir() / "pascal3d-sample/car_annotation.json");
  const auto nz = ReadNemoAnnotationNpz(dinemo::test::DataDir() / "pascal3d-sample/car_annotation.npz");
  // Values from SOURCE.txt / the JSON itself.
  CHECK(js.name == "n02958343_2202");
  CHECK(js.azimuth == Approx(4.652060109480217).epsilon(1e-15));
  CHECK(js.elevation == Approx(-0.08167320766498072).epsilon(1e-15));
  CHECK(js.distance == Approx(5.895104611896633).epsilon(1e-15));
  CHECK(js.viewport == 3000);
  CHECK(js.focal == 1);
  CHECK(js.width == 500);
  CHECK(js.height == 334);
  CHECK(js.cad_index == 9);
  CHECK(js.px == Approx(256.6990824671948));
  CHECK(js.bbox[2] == Approx(490.06442831215963));
  CHECK(js.cropped_keypoints.size() == 12);
  CHECK(js.keypoint_visible.size() == 12);
  CHECK(js.padding[1][1] == 62);
  // The twin: every viewpoint/camera field identical (both are float64 in the files).
  CHECK(nz.name == js.name);
  CHECK(nz.azimuth == js.azimuth);
  CHECK(nz.elevation == js.elevation);
  CHECK(nz.theta == js.theta);
  CHECK(nz.distance == js.distance);
  CHECK(nz.focal == js.focal);
  CHECK(nz.viewport == js.viewport);
  CHECK(nz.px == js.px);
  CHECK(nz.py == js.py);
  CHECK(nz.bbox == js.bbox);
  CHECK(nz.box_obj == js.box_obj);
  CHECK(nz.width == js.width);
  CHECK(nz.height == js.height);
  CHECK(nz.cad_index == js.cad_index);
  CHECK(nz.resize_rate == js.resize_rate);
  CHECK(nz.padding == js.padding);
  CHECK(nz.keypoint_visible == js.keypoint_visible);
  REQUIRE(nz.cropped_keypoints.size() == js.cropped_keypoints.size());
  for (std::size_t k = 0; k < js.cropped_keypoints.size(); ++k) CHECK(nz.cropped_keypoints[k] == js.cropped_keypoints[k]);
  const auto members = ReadNpz(dinemo::test::DataDir() / "pascal3d-sample/car_annotation.npz");
  CHECK(members.size() == 19);
  CHECK(members.at("padding").dtype == "<i8");
}

TEST_CASE("NeMo annotation JSON: lenient on unknown keys, strict on required ones", "[io][annotation]") {
  const auto dir = dinemo::test::ScratchDir("ann_json");
  dinemo::test::WriteText(dir / "a.json",
                          R"({"azimuth": 1.5, "elevation": 0.25, "theta": -0.5, "distance": 4,
                              "principal": [10, 20], "something_new": {"x": [1, 2]}, "class": "bus"})");
  const auto a = ReadNemoAnnotationJson(dir / "a.json");
  CHECK(a.azimuth == 1.5);
  CHECK(a.theta == -0.5);
  CHECK(a.viewport == 3000);
  CHECK(a.cls == "bus");
  CHECK(a.Viewpoint().distance == 4);
  dinemo::test::WriteText(dir / "b.json", R"({"azimuth": 1.5, "elevation": 0.25, "distance": 4, "principal": [1, 2]})");
  CHECK_THROWS_WITH(ReadNemoAnnotationJson(dir / "b.json"), Catch::Contains("b.json") && Catch::Contains("theta"));
  dinemo::test::WriteText(dir / "c.json", R"({"azimuth": "x", "elevation": 0, "theta": 0, "distance": 4, "principal": [1, 2]})");
  CHECK_THROWS_WITH(ReadNemoAnnotationJson(dir / "c.json"), Catch::Contains("azimuth"));
  dinemo::test::WriteText(dir / "d.json", "[1, 2");
  CHECK_THROWS_WITH(ReadNemoAnnotationJson(dir / "d.json"), Catch::Contains("JSON"));
  // A camera nothing can project with is refused where it is read (project and render used to
  // take distance 0, viewport 0 and focal -1).
  for (const auto& [extra, field] : {std::pair{R"("distance": 0)", "'distance' must be > 0"},
                                     std::pair{R"("distance": 4, "viewport": 0)", "'viewport' must be > 0"},
                                     std::pair{R"("distance": 4, "focal": -1)", "'focal' must be > 0"}}) {
    dinemo::test::WriteText(dir / "e.json", std::string(R"({"azimuth": 1.5, "elevation": 0.25, "theta": 0, )") + extra +
                                                R"(, "principal": [1, 2]})");
    CHECK_THROWS_WITH(ReadNemoAnnotationJson(dir / "e.json"), Catch::Contains("e.json") && Catch::Contains(field));
  }
}

TEST_CASE("PASCAL3D+ .mat written by scipy: objects, degrees to radians, coarse fallback", "[io][annotation][mat]") {
  if (!dinemo::test::HavePython(/*scipy=*/true)) return;
  const auto dir = dinemo::test::ScratchDir("ann_mat");
  const auto r = dinemo::test::RunPython("write_pascal3d_mat.py", dinemo::test::Quote((dir / "car.mat").string()));
  INFO(r.output);
  REQUIRE(r.status == 0);
  const auto objs = ReadPascal3DMat(dir / "car.mat");
  REQUIRE(objs.size() == 3);
  constexpr double d2r = std::numbers::pi / 180.0;
  const auto& o = objs[0];
  CHECK(o.cls == "car");
  CHECK(o.has_viewpoint);
  CHECK(o.azimuth == Approx(266.5 * d2r).epsilon(1e-14));   // fine value, not the coarse 270
  CHECK(o.elevation == Approx(-4.68 * d2r).epsilon(1e-14));
  CHECK(o.theta == Approx(-0.0178 * d2r).epsilon(1e-14));
  CHECK(o.distance == 5.8951);
  CHECK(o.focal == 1.0);
  CHECK(o.viewport == 3000.0);
  CHECK(o.px == 256.699);
  CHECK(o.py == 165.546);
  CHECK(o.bbox == std::array<double, 4>{10.5, 20.0, 300.0, 200.25});
  CHECK_FALSE(o.truncated);
  CHECK(o.occluded);
  CHECK_FALSE(o.difficult);
  CHECK(o.cad_index == 9);
  const auto& c = objs[1];  // empty fine angles -> coarse
  CHECK(c.azimuth == Approx(45.0 * d2r).epsilon(1e-14));
  CHECK(c.elevation == Approx(15.0 * d2r).epsilon(1e-14));
  CHECK(c.theta == Approx(10.0 * d2r).epsilon(1e-14));
  CHECK(c.truncated);
  CHECK(c.difficult);
  CHECK(objs[2].cls == "person");
  CHECK_FALSE(objs[2].has_viewpoint);

  dinemo::test::WriteText(dir / "junk.mat", "MATLAB 5.0 MAT-file, but not really");
  CHECK_THROWS_WITH(ReadPascal3DMat(dir / "junk.mat"), Catch::Contains("junk.mat"));
  CHECK_THROWS_WITH(ReadPascal3DMat(dir / "missing.mat"), Catch::Contains("missing.mat"));
}

TEST_CASE("PASCAL3D+ .mat whose record.objects claims more elements than it holds is refused",
          "[io][annotation][mat][fuzz]") {
  // Found by tests/fuzz (pascal3d_mat): struct dims far beyond the fields the file holds were
  // reserved and walked before any field was read.
  const fs::path path = dinemo::test::SourceDir() / "tests/fuzz/corpus/pascal3d_mat/finding-objects-count.mat";
  CHECK_THROWS_WITH(ReadPascal3DMat(path), Catch::Contains("finding-objects-count.mat") &&
                                               Catch::Contains("not a valid MAT v5 file"));
  // Found by tests/fuzz (pascal3d_mat): matio sized an 8 GiB block from a struct's counts.
  const fs::path alloc = dinemo::test::SourceDir() / "tests/fuzz/corpus/pascal3d_mat/finding-matio-struct-alloc.mat";
  CHECK_THROWS_WITH(ReadPascal3DMat(alloc), Catch::Contains("finding-matio-struct-alloc.mat") &&
                                                Catch::Contains("not a valid MAT v5 file"));
}

namespace {

// Little-endian MAT v5 bytes built by hand (MathWorks, "MAT-File Format", level 5).
std::string U32(std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); }

std::string MatElement(std::uint32_t type, const std::string& data) {
  std::string e = U32(type) + U32(static_cast<std::uint32_t>(data.size())) + data;
  e.resize((e.size() + 7) / 8 * 8, '\0');
  return e;
}

/// An miMATRIX of `klass` (2 struct, 1 cell, 6 double, 5 sparse, ...) with dims and name, then
/// the class's own sub-elements.
std::string MatArray(std::uint32_t klass, const std::vector<std::int32_t>& dims, const std::string& name,
                     const std::string& rest) {
  std::string d;
  for (const std::int32_t x : dims) d += U32(static_cast<std::uint32_t>(x));
  return MatElement(14, MatElement(6, U32(klass) + U32(0)) + MatElement(5, d) + MatElement(1, name) + rest);
}

/// A struct's field-name length and names (each padded to `len`).
std::string MatFields(const std::vector<std::string>& names, std::uint32_t len) {
  std::string all;
  for (std::string n : names) {
    n.resize(len, '\0');
    all += n;
  }
  return U32((4u << 16) | 5u) + U32(len) + MatElement(1, all);  // the length as a small element, as MATLAB writes it
}

std::string MatFile(const std::string& elements, std::uint16_t version = 0x0100) {
  std::string h = "MATLAB 5.0 MAT-file, written by dinemo's tests";
  h.resize(116, ' ');
  h += std::string(8, '\0');
  h += std::string(reinterpret_cast<const char*>(&version), 2);
  h += "IM";
  return h + elements;
}

std::string RecordWithEmptyObjects() {
  return MatArray(2, {1, 1}, "record", MatFields({"objects"}, 8) + MatArray(6, {0, 0}, "", MatElement(9, "")));
}

}  // namespace

TEST_CASE("PASCAL3D+ .mat: a cad_index beyond int is refused, not converted", "[io][annotation][mat][fuzz]") {
  // Found by tests/fuzz (pascal3d_mat): a cad_index of −2.2e48 was cast to int (undefined).
  const fs::path path = dinemo::test::SourceDir() / "tests/fuzz/corpus/pascal3d_mat/finding-cad-index-range.mat";
  CHECK_THROWS_WITH(ReadPascal3DMat(path), Catch::Contains("finding-cad-index-range.mat") &&
                                               Catch::Contains("'cad_index' must be an integer"));
}

TEST_CASE("PASCAL3D+ .mat: counts that the bytes cannot hold are refused before matio reads them",
          "[io][annotation][mat]") {
  const auto dir = dinemo::test::ScratchDir("ann_mat_counts");
  // The control: the hand-built layout is a valid file, read through matio.
  dinemo::test::WriteText(dir / "ok.mat", MatFile(RecordWithEmptyObjects()));
  CHECK(ReadPascal3DMat(dir / "ok.mat").empty());

  const auto refused = [&](const std::string& name, const std::string& bytes, const std::string& why) {
    dinemo::test::WriteText(dir / name, bytes);
    INFO(name);
    CHECK_THROWS_WITH(ReadPascal3DMat(dir / name), Catch::Contains(name) && Catch::Contains(why));
  };
  // A struct of 2^30 elements with one field and no field data (matio: an 8 GiB block).
  refused("struct.mat", MatFile(MatArray(2, {1, 1 << 30}, "record", MatFields({"objects"}, 8))),
          "array 'record' claims 1073741824 elements");
  // A million doubles with one value.
  refused("double.mat", MatFile(MatArray(6, {1000, 1000}, "record", MatElement(9, std::string(8, '\0')))),
          "array 'record' claims 1000000 values");
  // A cell of 2^20 cells and none there.
  refused("cell.mat", MatFile(MatArray(1, {1024, 1024}, "record", "")), "claims 1048576 cells");
  // Dimensions whose product overflows.
  refused("overflow.mat", MatFile(MatArray(6, {65536, 65536, 65536, 65536}, "record", "")), "overflow");
  // 40 nested cells.
  std::string nested = MatArray(6, {0, 0}, "", "");
  for (int i = 0; i < 40; ++i) nested = MatArray(1, {1, 1}, "", nested);
  refused("deep.mat", MatFile(nested), "nested deeper than 32");
  // An element longer than the file.
  std::string cut = MatFile(RecordWithEmptyObjects());
  cut.resize(cut.size() - 16);
  refused("cut.mat", cut, "remain");
  // Classes the reader does not take; v7.3 (HDF5) and v4 files.
  refused("sparse.mat", MatFile(MatArray(5, {2, 2}, "record", "")), "class 5");
  refused("v73.mat", MatFile(RecordWithEmptyObjects(), 0x0200), "version 512");
  refused("v4.mat", std::string(200, '\0'), "not a MAT v5 file");
}
