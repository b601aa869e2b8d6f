// Mirror partners (core/mesh_symmetry.hpp) on cuboid templates of several categories, whose box
// proportions differ from the car's, and on NeMo's own cuboid files, which wind their triangles
// inconsistently (so their vertex normals cannot decide a partner).
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/mesh_symmetry.hpp"
#include "test_support.hpp"
#if DINEMO_TEST_WITH_IO
#include "dinemo/io/mesh_io.hpp"
#endif

namespace {

// Checks the partner list against its definition: the partner sits at the reflected position
// (exactly, for a symmetric mesh) and mirroring twice comes back to the vertex's position. With
// `involution`, back to the vertex itself: true where normals tell a corner's copies apart (a
// consistently wound cuboid), not for NeMo's files, whose copies keep meaningless normals.
void CheckPartners(const dinemo::TriangleMesh<double>& mesh, const Eigen::Vector3d& flip, const std::string& name,
                   bool involution = true) {
  INFO(name << " flip " << flip.transpose());
  double mismatch = -1;
  const auto partner = dinemo::MirrorPartners(mesh, flip, &mismatch);
  REQUIRE(partner.size() == static_cast<std::size_t>(mesh.NumVertices()));
  const auto [lo, hi] = mesh.BoundingBox();
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  const double diag = (hi - lo).norm();
  CHECK(mismatch < 1e-12 * diag);
  int not_involution = 0;
  double worst = 0;
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const auto j = partner[static_cast<std::size_t>(i)];
    REQUIRE(j >= 0);
    REQUIRE(j < mesh.NumVertices());
    const Eigen::Vector3d reflected = c + flip.cwiseProduct(mesh.Vertex(i) - c);
    worst = std::max(worst, (mesh.Vertex(j) - reflected).norm());
    const auto back = partner[static_cast<std::size_t>(j)];
    not_involution += involution ? back != i : (mesh.Vertex(back) - mesh.Vertex(i)).norm() > 1e-12 * diag;
  }
  CHECK(worst < 1e-12 * diag);
  CHECK(not_involution == 0);
}

}  // namespace

TEST_CASE("mirror partners of cuboids with other categories' proportions are exact", "[core][symmetry]") {
  // Boxes (CAD frame: x width, y length, z up) of a car, a tall bottle, a flat aeroplane, a
  // chair-like cube and a long bus, off-centre so the reflection is about the box centre, not 0.
  const std::vector<std::pair<std::string, dinemo::Box3>> boxes = {
      {"car", dinemo::CarBox()},
      {"bottle", {Eigen::Vector3d(-0.1, -0.1, -0.4), Eigen::Vector3d(0.1, 0.1, 0.45)}},
      {"aeroplane", {Eigen::Vector3d(-0.6, -0.5, -0.08), Eigen::Vector3d(0.6, 0.45, 0.12)}},
      {"chair", {Eigen::Vector3d(0.1, 0.2, 0.0), Eigen::Vector3d(0.5, 0.6, 0.9)}},
      {"bus", {Eigen::Vector3d(-0.15, -0.7, -0.2), Eigen::Vector3d(0.15, 0.75, 0.25)}},
  };
  for (const auto& [name, box] : boxes) {
    for (const int target : {300, 1000}) {
      const auto mesh = dinemo::BuildCuboidTemplate(box, target);
      CheckPartners(mesh, Eigen::Vector3d(-1, 1, 1), name + " " + std::to_string(target));
      CheckPartners(mesh, Eigen::Vector3d(-1, -1, 1), name + " " + std::to_string(target));
    }
  }
}

TEST_CASE("mirror partners of a cuboid keep each vertex's side of the box", "[core][symmetry]") {
  // Edge and corner vertices exist once per side: the partner of a vertex on the x = min side
  // is on the x = max side, that of a vertex on a z side is on the same z side.
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  const auto partner = dinemo::MirrorPartners(mesh, Eigen::Vector3d(-1, 1, 1));
  const auto normals = dinemo::VertexNormals(mesh);
  int wrong_side = 0;
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector3d n = normals.row(i).transpose();
    const Eigen::Vector3d m = normals.row(partner[static_cast<std::size_t>(i)]).transpose();
    wrong_side += (m - Eigen::Vector3d(-n.x(), n.y(), n.z())).norm() > 1e-12;
  }
  CHECK(wrong_side == 0);
}

#if DINEMO_TEST_WITH_IO
TEST_CASE("mirror partners of NeMo's cuboid files are exact despite their winding", "[core][symmetry][data]") {
  for (const std::string cat : {"car", "bus", "aeroplane"}) {
    const std::string rel = "nemo-cuboids/" + cat + "/01.off";
    if (!dinemo::test::HaveData(rel)) continue;
    const auto nemo = dinemo::io::ReadOff(dinemo::test::DataDir() / rel);
    CheckPartners(nemo, Eigen::Vector3d(-1, 1, 1), "NeMo " + cat, /*involution=*/false);
  }
}
#endif
