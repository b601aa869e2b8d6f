// Conformance with Mesa llvmpipe (an independent, GPU-conformant rasteriser): over 100 seeded poses
// each of the car cuboid template, car.off (51k faces) and the Duck glTF, ≥ 99.9% of pixels carry
// the same face id, every disagreement lies on a triangle edge, and depths agree to 1e-4 relative.
#include <catch2/catch.hpp>

#include <cstdio>
#include <limits>
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "mesa_rasterizer.hpp"
#include "render_test_util.hpp"
#include "test_support.hpp"
#if DINEMO_TEST_WITH_IO
#include "dinemo/io/mesh_io.hpp"
#endif

using dinemo::PinholeCamerad;
using dinemo::Rigid3d;
using dinemo::TriangleMesh;

namespace {

// Distance in pixels from point q to the closest edge of face f projected by (pose, cam).
double EdgeDistance(const TriangleMesh<double>& mesh, int f, const Rigid3d& pose,
                    const PinholeCamerad& cam, const Eigen::Vector2d& q) {
  Eigen::Vector2d p[3];
  for (int k = 0; k < 3; ++k) p[k] = cam.Project(Eigen::Vector3d(pose * mesh.Vertex(mesh.faces(f, k))));
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector2d a = p[k], b = p[(k + 1) % 3];
    const double len2 = (b - a).squaredNorm();
    const double s = len2 > 0 ? std::clamp((q - a).dot(b - a) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (a + s * (b - a) - q).norm());
  }
  return best;
}

struct Stats {
  std::size_t pixels = 0, disagree = 0, off_edge = 0, depth_checked = 0, depth_bad = 0, depth_edge = 0;
  double worst_frame = 1.0, worst_edge_distance = 0, worst_depth = 0;
};

// Mesh normalised to a unit bounding-box diagonal, centred at the origin.
TriangleMesh<double> Normalised(TriangleMesh<double> m) {
  const auto [lo, hi] = m.BoundingBox();
  const Eigen::RowVector3d c = 0.5 * (lo + hi).transpose();
  const double s = 1.0 / (hi - lo).norm();
  for (Eigen::Index i = 0; i < m.NumVertices(); ++i) m.vertices.row(i) = (m.vertices.row(i) - c) * s;
  return m;
}

Stats Compare(const std::string& name, const TriangleMesh<double>& mesh, const PinholeCamerad& cam,
              double dmin, double dmax, unsigned seed) {
  static dinemo::test::MesaRasterizer mesa;
  mesa.SetMesh(mesh);
  std::mt19937 rng(seed);
  Stats st;
  dinemo::RasterBuffers ours;
  dinemo::RasterOptions opt;
  opt.num_threads = 2;
  std::vector<std::int32_t> ids;
  std::vector<float> depth;
  for (int pose_index = 0; pose_index < 100; ++pose_index) {
    const Rigid3d pose = dinemo::test::RandomViewpointPose(rng, dmin, dmax);
    double zmin = std::numeric_limits<double>::infinity(), zmax = 0;
    for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
      const double z = (pose * mesh.Vertex(i)).z();
      zmin = std::min(zmin, z);
      zmax = std::max(zmax, z);
    }
    REQUIRE(zmin > 0.1);
    dinemo::Rasterize(mesh, pose, cam, opt, ours);
    mesa.Render(pose, cam, 0.5 * zmin, 2.0 * zmax, ids, &depth);
    std::size_t frame_disagree = 0;
    for (int r = 0; r < cam.height; ++r) {
      for (int c = 0; c < cam.width; ++c) {
        const std::size_t p = static_cast<std::size_t>(r * cam.width + c);
        ++st.pixels;
        const int a = ours.face_id[p], b = ids[p];
        if (a == b) {
          if (a >= 0) {
            ++st.depth_checked;
            const double rel = std::abs(ours.depth[p] - depth[p]) / depth[p];
            st.worst_depth = std::max(st.worst_depth, rel);
            if (rel > 1e-4) {
              // Samples on the very edge of a sliver: both renderers extrapolate a steep depth plane
              // (llvmpipe from float, dinemo from double positions). Counted, bounded below.
              const double e = EdgeDistance(mesh, a, pose, cam, Eigen::Vector2d(c + 0.5, r + 0.5));
              if (e < 1.0 / 64) {
                ++st.depth_edge;
              } else {
                ++st.depth_bad;
              }
            }
          }
          continue;
        }
        ++st.disagree;
        ++frame_disagree;
        // On an edge: the sample is within 1/64 px of an edge of one of the two faces.
        const Eigen::Vector2d q(c + 0.5, r + 0.5);
        double d = std::numeric_limits<double>::infinity();
        if (a >= 0) d = std::min(d, EdgeDistance(mesh, a, pose, cam, q));
        if (b >= 0) d = std::min(d, EdgeDistance(mesh, b, pose, cam, q));
        st.worst_edge_distance = std::max(st.worst_edge_distance, d);
        st.off_edge += d > 1.0 / 64;
      }
    }
    st.worst_frame = std::min(st.worst_frame, 1.0 - static_cast<double>(frame_disagree) /
                                                        static_cast<double>(cam.width * cam.height));
  }
  std::printf("[conformance] %-8s %4dx%-4d %zu faces: agree %.6f%% (worst frame %.5f%%), "
              "%zu disagreeing px, worst edge distance %.4f px, %zu off-edge; depth worst rel %.2e "
              "over %zu px, %zu on-edge sliver px above 1e-4, %zu off-edge\n",
              name.c_str(), cam.width, cam.height, static_cast<std::size_t>(mesh.NumFaces()),
              100.0 * (1.0 - static_cast<double>(st.disagree) / static_cast<double>(st.pixels)),
              100.0 * st.worst_frame, st.disagree, st.worst_edge_distance, st.off_edge,
              st.worst_depth, st.depth_checked, st.depth_edge, st.depth_bad);
  return st;
}

void RequireConformant(const Stats& st) {
  CHECK(static_cast<double>(st.disagree) <= 1e-3 * static_cast<double>(st.pixels));
  CHECK(st.off_edge == 0);
  CHECK(st.depth_bad == 0);
  CHECK(static_cast<double>(st.depth_edge) <= 1e-5 * static_cast<double>(st.depth_checked));
  CHECK(st.depth_checked > st.pixels / 20);  // the object is actually in view
}

}  // namespace

TEST_CASE("llvmpipe conformance: car cuboid template", "[render][mesa]") {
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  // NeMo's crop camera at half resolution.
  const PinholeCamerad cam{1500.0, 1500.0, 168.0, 64.0, 336, 128};
  RequireConformant(Compare("cuboid", mesh, cam, 4.5, 7.0, 1));
}

#if DINEMO_TEST_WITH_IO
TEST_CASE("llvmpipe conformance: car.off (51k faces)", "[render][mesa]") {
  if (!dinemo::test::HaveData("pascal3d-sample/car.off")) return;
  const auto mesh = dinemo::io::ReadOff(dinemo::test::DataDir() / "pascal3d-sample/car.off");
  const PinholeCamerad cam{700.0, 700.0, 128.0, 128.0, 256, 256};
  RequireConformant(Compare("car.off", mesh, cam, 2.5, 4.0, 2));
}

TEST_CASE("llvmpipe conformance: Duck glTF", "[render][mesa]") {
  if (!dinemo::test::HaveData("gltf/Duck/glTF_Binary/Duck.glb")) return;
  const auto mesh =
      Normalised(dinemo::io::ReadGltf(dinemo::test::DataDir() / "gltf/Duck/glTF_Binary/Duck.glb"));
  const PinholeCamerad cam{500.0, 500.0, 128.0, 128.0, 256, 256};
  RequireConformant(Compare("duck", mesh, cam, 1.8, 3.0, 3));
}
#endif
