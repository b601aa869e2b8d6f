// NeMo cuboid template builder: counts for the car box; vertex sets of NeMo's own files.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <set>

#include "dinemo/core.hpp"
#include "test_support.hpp"
#if DINEMO_TEST_WITH_IO
#include "dinemo/io/mesh_io.hpp"
#endif

#if DINEMO_TEST_WITH_IO
namespace {
// Rows sorted lexicographically so two vertex sets can be compared regardless of order.
Eigen::MatrixXd SortedRows(const Eigen::MatrixXd& v) {
  std::vector<Eigen::RowVector3d> rows;
  for (Eigen::Index i = 0; i < v.rows(); ++i) rows.push_back(v.row(i));
  // Keys rounded to 1e-5: the files store float coordinates, so a coordinate two grids share
  // may differ in the last bits and must not decide the order by itself.
  const auto key = [](const Eigen::RowVector3d& r) {
    return std::array<long long, 3>{std::llround(r.x() * 1e5), std::llround(r.y() * 1e5), std::llround(r.z() * 1e5)};
  };
  std::sort(rows.begin(), rows.end(), [&](const auto& a, const auto& b) { return key(a) < key(b); });
  Eigen::MatrixXd out(v.rows(), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = rows[i];
  return out;
}
}  // namespace
#endif

TEST_CASE("a needle-thin or overflowing box is refused before its grid is allocated", "[core][cuboid]") {
  dinemo::Box3 needle{Eigen::Vector3d::Zero(), Eigen::Vector3d(1e-30, 1e-30, 1.0)};
  CHECK_THROWS_WITH(dinemo::CuboidGridSize(needle, 1000), Catch::Contains("too thin for 1000 vertices") &&
                                                               Catch::Contains("more than 17024"));
  const dinemo::Box3 huge{Eigen::Vector3d::Constant(-1e300), Eigen::Vector3d::Constant(1e300)};
  CHECK_THROWS_WITH(dinemo::CuboidGridSize(huge, 1000), Catch::Contains("surface area overflows"));
  // A long but sane box stays accepted: (2, 2, 500) for a 1 x 1 x 1000 box.
  needle.max = Eigen::Vector3d(1, 1, 1000);
  CHECK(dinemo::CuboidGridSize(needle, 1000) == Eigen::Vector3i(2, 2, 500));
}

TEST_CASE("car box gives NeMo's grid (10, 24, 8), 1024 vertices and 1724 faces", "[core][cuboid]") {
  const auto box = dinemo::CarBox();
  CHECK(dinemo::CuboidGridSize(box, 1000) == Eigen::Vector3i(10, 24, 8));
  const auto mesh = dinemo::BuildCuboidTemplate(box, 1000);
  CHECK(mesh.NumVertices() == 1024);
  CHECK(mesh.NumFaces() == 1724);
  CHECK(mesh.Check().num_degenerate_faces == 0);
  // Every face points outwards: its normal has a positive dot product with (centroid - centre).
  const Eigen::Vector3d centre = 0.5 * (box.min + box.max);
  const auto normals = mesh.FaceNormals();
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d c =
        (mesh.Vertex(mesh.faces(f, 0)) + mesh.Vertex(mesh.faces(f, 1)) + mesh.Vertex(mesh.faces(f, 2))) / 3;
    REQUIRE(normals.row(f).dot(c - centre) > 0);
  }
  // Total area equals the box surface.
  CHECK(mesh.FaceAreas().sum() == Approx(box.SurfaceArea()).epsilon(1e-12));
  // Works in float too.
  CHECK(dinemo::BuildCuboidTemplate<float>(box, 1000).NumFaces() == 1724);
}

TEST_CASE("CoverageBox takes per-axis quantiles", "[core][cuboid]") {
  dinemo::TriangleMesh<double> m;
  m.vertices.resize(201, 3);
  for (int i = 0; i <= 200; ++i) m.vertices.row(i) << i, -i, 2 * i;
  const auto box = dinemo::CoverageBox(std::vector{m}, 0.99);
  CHECK(box.min.x() == Approx(1.0));  // 0.005 * 200
  CHECK(box.max.x() == Approx(199.0));
  CHECK(box.min.y() == Approx(-199.0));
  CHECK(box.max.z() == Approx(398.0));
  CHECK_THROWS_AS(dinemo::CoverageBox(std::vector{m}, 0.0), dinemo::Error);
}

#if DINEMO_TEST_WITH_IO
TEST_CASE("cuboids rebuilt from the boxes of NeMo's files equal those files", "[core][cuboid][data]") {
  for (const std::string cat : {"car", "bus", "aeroplane"}) {
    const std::string rel = "nemo-cuboids/" + cat + "/01.off";
    if (!dinemo::test::HaveData(rel)) continue;
    const auto nemo = dinemo::io::ReadOff(dinemo::test::DataDir() / rel);
    const auto [lo, hi] = nemo.BoundingBox();
    const dinemo::Box3 box{lo, hi};
    const auto ours = dinemo::BuildCuboidTemplate(box, 1000);
    INFO(cat << ": grid " << dinemo::CuboidGridSize(box, 1000).transpose());
    REQUIRE(ours.NumVertices() == nemo.NumVertices());
    CHECK(ours.NumFaces() == nemo.NumFaces());
    const double diff = (SortedRows(ours.vertices) - SortedRows(nemo.vertices)).cwiseAbs().maxCoeff();
    CHECK(diff < 1e-6);
    // NeMo's vertex order is reproduced too, which keeps vertex indices interchangeable.
    CHECK((ours.vertices - nemo.vertices).cwiseAbs().maxCoeff() < 1e-6);
  }
}
#endif
