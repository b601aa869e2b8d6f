// TriangleMesh and NeuralMesh checks.
#include <catch2/catch.hpp>

#include "dinemo/core.hpp"

namespace {
dinemo::TriangleMesh<double> UnitTetra() {
  dinemo::TriangleMesh<double> m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return m;
}
}  // namespace

TEST_CASE("TriangleMesh geometry: bbox, normals, areas", "[core][mesh]") {
  const auto m = UnitTetra();
  const auto [lo, hi] = m.BoundingBox();
  CHECK(lo == Eigen::Vector3d::Zero());
  CHECK(hi == Eigen::Vector3d::Ones());
  const auto n = m.FaceNormals();
  CHECK((n.row(0) - Eigen::RowVector3d(0, 0, -1)).norm() == Approx(0).margin(1e-15));
  CHECK((n.row(3) - Eigen::RowVector3d(1, 1, 1).normalized()).norm() == Approx(0).margin(1e-15));
  const auto a = m.FaceAreas();
  CHECK(a(0) == Approx(0.5));
  CHECK(a(3) == Approx(std::sqrt(3.0) / 2));
  CHECK(m.Check().num_degenerate_faces == 0);
  // Outward orientation: the signed volume of a closed CCW-outside mesh is positive.
  double vol = 0;
  for (int f = 0; f < 4; ++f)
    vol += m.Vertex(m.faces(f, 0)).dot(m.Vertex(m.faces(f, 1)).cross(m.Vertex(m.faces(f, 2)))) / 6;
  CHECK(vol == Approx(1.0 / 6));
}

TEST_CASE("TriangleMesh::Check reports bad indices, non-finite values and degenerate faces", "[core][mesh]") {
  auto m = UnitTetra();
  m.faces(2, 1) = 4;
  CHECK_THROWS_WITH(m.Check("a.off"), Catch::Contains("a.off") && Catch::Contains("face 2") &&
                                          Catch::Contains("out of range"));
  m = UnitTetra();
  m.vertices(1, 2) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_WITH(m.Check("b.off"), Catch::Contains("vertex 1") && Catch::Contains("not finite"));
  m = UnitTetra();
  m.faces.conservativeResize(6, 3);
  m.faces.row(4) << 0, 0, 1;  // repeated index
  m.vertices.conservativeResize(5, 3);
  m.vertices.row(4) << 2, 0, 0;  // collinear with 0 and 1
  m.faces.row(5) << 0, 1, 4;
  CHECK(m.Check().num_degenerate_faces == 2);
  CHECK_THROWS_AS(dinemo::TriangleMesh<double>{}.BoundingBox(), dinemo::Error);
}

TEST_CASE("NeuralMesh normalises and checks its features", "[core][neural_mesh]") {
  dinemo::NeuralMesh<float, 4> nm;
  nm.mesh = UnitTetra().Cast<float>();
  nm.vertex_features = Eigen::Matrix<float, 4, 4>::Random() + Eigen::Matrix<float, 4, 4>::Constant(2);
  nm.background_features.resize(2, 4);
  nm.background_features << 1, 2, 3, 4, -1, 0, 0, 0;
  nm.category = "tetra";
  CHECK_THROWS_WITH(nm.Check("nm"), Catch::Contains("unit vector"));
  nm.Normalize();
  nm.Check("nm");
  CHECK(nm.vertex_features.rowwise().norm().minCoeff() == Approx(1.0f));
  CHECK(nm.FeatureDim() == 4);

  dinemo::NeuralMesh<double> dyn;
  dyn.mesh = UnitTetra();
  dyn.vertex_features = Eigen::MatrixXd::Ones(3, 8);  // one row short
  CHECK_THROWS_WITH(dyn.Check("dyn.glb"), Catch::Contains("3 rows but the mesh has 4"));
  dyn.vertex_features = Eigen::MatrixXd::Ones(4, 8);
  dyn.background_features = Eigen::MatrixXd::Ones(2, 7);
  dyn.Normalize();
  CHECK_THROWS_WITH(dyn.Check("dyn.glb"), Catch::Contains("dimension 7"));
  dyn.vertex_features.row(2).setZero();
  CHECK_THROWS_WITH(dyn.Normalize(), Catch::Contains("row 2 is zero"));
  // A NaN row is named as such (it was reported as zero), and Check names the remedy's flag.
  dyn.vertex_features.row(2).setConstant(std::nan(""));
  CHECK_THROWS_WITH(dyn.Normalize(), Catch::Contains("row 2 is not finite"));
  CHECK_NOTHROW(nm.Check("nm"));  // still valid after Normalize
  nm.vertex_features.row(0) *= 2.0f;
  CHECK_THROWS_WITH(nm.Check("nm"), Catch::Contains("neural-mesh --normalize"));
}
