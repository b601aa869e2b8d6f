#include <catch2/catch.hpp>

#include <random>

#include "dinemo/io/mesh_io.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using dinemo::test::WriteText;

namespace {
// Expects ReadOff(text) to throw with every fragment in `parts` in the message.
void ExpectOffError(const std::string& name, const std::string& text,
                    std::initializer_list<const char*> parts) {
  const auto dir = dinemo::test::ScratchDir("off_err_" + name);
  WriteText(dir / "bad.off", text);
  try {
    (void)dinemo::io::ReadOff(dir / "bad.off");
    FAIL("ReadOff accepted " << name);
  } catch (const dinemo::Error& e) {
    INFO(e.what());
    CHECK_THAT(e.what(), Catch::Contains("bad.off"));
    for (const char* p : parts) CHECK_THAT(e.what(), Catch::Contains(p));
  }
}
}  // namespace

TEST_CASE("ReadOff parses comments, blank lines, quads and colour columns", "[io][off]") {
  const auto dir = dinemo::test::ScratchDir("off_ok");
  WriteText(dir / "quad.off",
            "# a comment line\n"
            "COFF\n\n"
            "5 2 0   # counts\n"
            "0 0 0 255 0 0\n"
            "1 0 0 0 255 0 255\n"
            "1 1 0 0 0 255\n"
            "0 1 0 9 9 9\n"
            "0.5 0.5 1e-3 1 1 1\n"
            "4 0 1 2 3 0.5 0.5 0.5\n"
            "3 0 1 4\n");
  const auto m = dinemo::io::ReadOff(dir / "quad.off");
  REQUIRE(m.NumVertices() == 5);
  REQUIRE(m.NumFaces() == 3);  // the quad becomes a fan of two triangles
  CHECK(m.faces.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.faces.row(1) == Eigen::RowVector3i(0, 2, 3));
  CHECK(m.faces.row(2) == Eigen::RowVector3i(0, 1, 4));
  CHECK(m.vertices(4, 2) == 1e-3);
  // Header and counts on one line.
  WriteText(dir / "one_line.off", "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  CHECK(dinemo::io::ReadOff(dir / "one_line.off").NumFaces() == 1);
  CHECK(dinemo::io::ReadMesh(dir / "one_line.off").NumVertices() == 3);
}

TEST_CASE("WriteOff / ReadOff round trip is exact", "[io][off]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1e3, 1e3);
  dinemo::TriangleMesh<double> m;
  m.vertices.resize(50, 3);
  for (Eigen::Index i = 0; i < m.vertices.size(); ++i) m.vertices.data()[i] = u(rng) * std::pow(10.0, i % 7 - 3);
  m.faces.resize(40, 3);
  for (Eigen::Index f = 0; f < 40; ++f) m.faces.row(f) << f, f + 5, f + 10;
  const auto dir = dinemo::test::ScratchDir("off_rt");
  dinemo::io::WriteOff(dir / "m.off", m);
  const auto back = dinemo::io::ReadOff(dir / "m.off");
  CHECK(back.vertices == m.vertices);
  CHECK(back.faces == m.faces);
}

TEST_CASE("ReadOff rejects malformed files with the line number", "[io][off]") {
  ExpectOffError("nokw", "3 1 0\n", {":1:", "OFF header"});
  ExpectOffError("4off", "4OFF\n1 0 0\n0 0 0 0\n", {":1:", "non-3D"});
  ExpectOffError("counts", "OFF\n3 x 0\n", {":2:", "counts"});
  ExpectOffError("negcount", "OFF\n-3 1 0\n", {":2:"});
  ExpectOffError("huge", "OFF\n999999999 1 0\n0 0 0\n", {":2:", "cannot fit"});
  ExpectOffError("truncv", "OFF\n3 1 0\n0 0 0\n1 0 0\n", {"ends after 2 of 3 vertices"});
  ExpectOffError("truncf", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", {"ends after 1 of 2 faces"});
  ExpectOffError("nan", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", {":4:", "not finite"});
  ExpectOffError("inf", "OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n", {":4:", "not finite"});
  ExpectOffError("text", "OFF\n3 1 0\n0 0 0\n1 0 zero\n0 1 0\n3 0 1 2\n", {":4:", "not a number"});
  ExpectOffError("cols", "OFF\n3 1 0\n0 0 0 1\n1 0 0\n0 1 0\n3 0 1 2\n", {":3:", "expected 3"});
  ExpectOffError("range", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", {":6:", "out of range"});
  ExpectOffError("negidx", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", {":6:", "out of range"});
  ExpectOffError("short", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", {":6:", "declares 3"});
  ExpectOffError("two", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", {":6:", ">= 3"});
  ExpectOffError("extra", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", {":7:", "after the last"});
  ExpectOffError("empty", "", {"empty"});
  ExpectOffError("binary", "OFF BINARY\n", {"binary"});
}

TEST_CASE("ReadOff reads the shared NeMo cuboids and the PASCAL3D+ car", "[io][off][data]") {
  struct Case {
    const char* rel;
    Eigen::Index nv, nf;
  };
  for (const Case c : {Case{"nemo-cuboids/car/01.off", 1024, 1724}, Case{"nemo-cuboids/bus/01.off", 1130, 1904},
                       Case{"nemo-cuboids/aeroplane/01.off", 1032, 1748},
                       Case{"pascal3d-sample/car.off", 25662, 51496}}) {
    if (!dinemo::test::HaveData(c.rel)) continue;
    const auto m = dinemo::io::ReadMesh(dinemo::test::DataDir() / c.rel);
    CHECK(m.NumVertices() == c.nv);
    CHECK(m.NumFaces() == c.nf);
  }
  if (dinemo::test::HaveData("pascal3d-sample/car.off")) {
    // SOURCE.txt: bbox x[-0.207,0.207] y[-0.418,0.418] z[-0.168,0.138].
    const auto [lo, hi] = dinemo::io::ReadOff(dinemo::test::DataDir() / "pascal3d-sample/car.off").BoundingBox();
    CHECK(lo.x() == Approx(-0.207).margin(1e-3));
    CHECK(hi.y() == Approx(0.418).margin(1e-3));
    CHECK(lo.z() == Approx(-0.168).margin(1e-3));
    CHECK(hi.z() == Approx(0.138).margin(1e-3));
  }
}

TEST_CASE("ReadObj triangulates polygons and merges shapes", "[io][obj]") {
  const auto dir = dinemo::test::ScratchDir("obj_ok");
  WriteText(dir / "m.obj",
            "# two shapes\nmtllib missing.mtl\n"
            "o quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
            "f 1//1 2//1 3//1 4//1\n"
            "o tri\nv 0 0 1.25\nf -1 1 2\n");
  const auto m = dinemo::io::ReadMesh(dir / "m.obj");
  REQUIRE(m.NumVertices() == 5);
  REQUIRE(m.NumFaces() == 3);
  CHECK(m.vertices(4, 2) == 1.25);
  CHECK(m.faces.row(2) == Eigen::RowVector3i(4, 0, 1));  // negative index = relative to the end
  // Same geometry as the OFF fan for the quad (area 1 in total).
  CHECK(m.FaceAreas().head(2).sum() == Approx(1.0));

  WriteText(dir / "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n");
  CHECK_THROWS_AS(dinemo::io::ReadObj(dir / "bad.obj"), dinemo::Error);
  WriteText(dir / "nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  CHECK_THROWS_WITH(dinemo::io::ReadObj(dir / "nan.obj"), Catch::Contains("nan.obj"));
  CHECK_THROWS_WITH(dinemo::io::ReadMesh(dir / "m.ply"), Catch::Contains("unknown mesh extension"));
  // tinyobjloader drops a two-corner face and wraps an index beyond int into another vertex.
  WriteText(dir / "two.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n");
  CHECK_THROWS_WITH(dinemo::io::ReadObj(dir / "two.obj"),
                    Catch::Contains("two.obj:5") && Catch::Contains("at least 3 corners, this one has 2"));
  WriteText(dir / "huge.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999\n");
  CHECK_THROWS_WITH(dinemo::io::ReadObj(dir / "huge.obj"), Catch::Contains("huge.obj:4") && Catch::Contains("'99999999999'"));
  WriteText(dir / "zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0/1 1 2\n");
  CHECK_THROWS_WITH(dinemo::io::ReadObj(dir / "zero.obj"), Catch::Contains("'0/1'"));
  // A negative index counts back from the vertices above its line: too far back is named, not
  // reported as vertex 0.
  WriteText(dir / "back.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n");
  CHECK_THROWS_WITH(dinemo::io::ReadObj(dir / "back.obj"),
                    Catch::Contains("back.obj:3") && Catch::Contains("'-3' counts back 3 vertices, but 2 are declared"));
  // Texture references, negative indices and a trailing carriage return stay accepted.
  WriteText(dir / "ok.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 -1/1\r\n");
  CHECK(dinemo::io::ReadObj(dir / "ok.obj").NumFaces() == 1);
}
