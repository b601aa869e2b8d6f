// Rasteriser: optimised kernel vs its naive twin (bit for bit), fill rule, watertightness,
// near-plane clipping, culling, analytic depth and barycentrics, visibility rules.
#include <catch2/catch.hpp>

#include <cstring>
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/render/interpolate.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "rasterize_reference.hpp"
#include "render_test_util.hpp"

using dinemo::PinholeCamerad;
using dinemo::RasterBuffers;
using dinemo::RasterOptions;
using dinemo::Rigid3d;
using dinemo::TriangleMesh;

namespace {

void RequireIdentical(const RasterBuffers& a, const RasterBuffers& b) {
  REQUIRE(a.width == b.width);
  REQUIRE(a.height == b.height);
  std::size_t id_diff = 0, depth_diff = 0, bary_diff = 0;
  for (std::size_t p = 0; p < a.NumPixels(); ++p) {
    id_diff += a.face_id[p] != b.face_id[p];
    depth_diff += std::memcmp(&a.depth[p], &b.depth[p], sizeof(float)) != 0;
    bary_diff += std::memcmp(&a.bary[3 * p], &b.bary[3 * p], 3 * sizeof(float)) != 0;
  }
  CHECK(id_diff == 0);
  CHECK(depth_diff == 0);
  CHECK(bary_diff == 0);
}

// Random triangle soup in camera coordinates (identity pose): some in front, some crossing the
// near plane or behind the camera, some larger than the image, some degenerate, some with
// vertices exactly on pixel centres, plus shared-edge fans.
TriangleMesh<double> RandomSoup(std::mt19937& rng, const PinholeCamerad& cam, int kind) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const int nt = 5 + static_cast<int>(U(rng) * 60);
  TriangleMesh<double> m;
  std::vector<Eigen::Vector3d> v;
  std::vector<Eigen::Vector3i> f;
  const auto on_pixel_centre = [&](double z) {
    const double c = std::floor(U(rng) * cam.width), r = std::floor(U(rng) * cam.height);
    return Eigen::Vector3d(z * (c + 0.5 - cam.cx) / cam.fx, z * (r + 0.5 - cam.cy) / cam.fy, z);
  };
  const auto random_point = [&](double spread, double zmin, double zmax) {
    const double z = zmin + (zmax - zmin) * U(rng);
    const double u = cam.width * (0.5 + spread * (U(rng) - 0.5));
    const double w = cam.height * (0.5 + spread * (U(rng) - 0.5));
    return Eigen::Vector3d(std::abs(z) * (u - cam.cx) / cam.fx, std::abs(z) * (w - cam.cy) / cam.fy, z);
  };
  for (int t = 0; t < nt; ++t) {
    const int base = static_cast<int>(v.size());
    const double pick = U(rng);
    if (kind == 1 || pick < 0.15) {  // vertices on pixel centres (exact edge/vertex hits)
      const double z = 2.0 + U(rng);
      for (int k = 0; k < 3; ++k) v.push_back(on_pixel_centre(z + 0.1 * k * (kind == 1)));
    } else if (pick < 0.3) {  // crossing the near plane / behind the camera
      for (int k = 0; k < 3; ++k) v.push_back(random_point(2.0, -1.0, 3.0));
    } else if (pick < 0.4) {  // much larger than the image
      for (int k = 0; k < 3; ++k) v.push_back(random_point(40.0, 1.0, 4.0));
    } else if (pick < 0.45) {  // degenerate: repeated index or collinear
      v.push_back(random_point(1.0, 1.0, 3.0));
      v.push_back(random_point(1.0, 1.0, 3.0));
      v.push_back(0.5 * (v[static_cast<std::size_t>(base)] + v[static_cast<std::size_t>(base + 1)]));
      f.push_back({base, base + 1, base + 1});
    } else if (pick < 0.6) {  // fan around a shared centre: shared edges
      const Eigen::Vector3d c = random_point(1.0, 2.0, 3.0);
      v.push_back(c);
      const int n = 3 + static_cast<int>(U(rng) * 6);
      const double rad = 0.1 + 0.5 * U(rng);
      for (int k = 0; k < n; ++k) {
        const double a = 2 * std::numbers::pi * k / n;
        v.push_back(c + Eigen::Vector3d(rad * std::cos(a), rad * std::sin(a), 0.3 * (U(rng) - 0.5)));
      }
      for (int k = 0; k < n; ++k) f.push_back({base, base + 1 + k, base + 1 + (k + 1) % n});
      continue;
    } else {
      for (int k = 0; k < 3; ++k) v.push_back(random_point(1.5, 1.0, 5.0));
    }
    f.push_back({base, base + 1, base + 2});
  }
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
  m.faces.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < f.size(); ++i) m.faces.row(static_cast<Eigen::Index>(i)) = f[i].transpose();
  return m;
}

PinholeCamerad SmallCamera(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  PinholeCamerad cam;
  cam.width = 8 + static_cast<int>(U(rng) * 90);
  cam.height = 8 + static_cast<int>(U(rng) * 70);
  cam.fx = cam.fy = 20.0 + 80.0 * U(rng);
  cam.cx = cam.width * (0.3 + 0.4 * U(rng));
  cam.cy = cam.height * (0.3 + 0.4 * U(rng));
  return cam;
}

}  // namespace

TEST_CASE("Rasterize and RasterizeReference agree bit for bit on 240 seeded scenes", "[render][raster]") {
  std::size_t covered = 0, clipped_scenes = 0;
  for (int seed = 0; seed < 240; ++seed) {
    CAPTURE(seed);
    std::mt19937 rng(static_cast<unsigned>(seed));
    const PinholeCamerad cam = SmallCamera(rng);
    TriangleMesh<double> mesh;
    Rigid3d pose;
    if (seed % 4 == 3) {  // cuboid template or sphere at a random viewpoint (closed meshes)
      mesh = seed % 8 == 3 ? dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000)
                           : dinemo::test::Icosphere(2);
      pose = dinemo::test::RandomViewpointPose(rng, seed % 16 == 7 ? 0.05 : 2.0, 6.0);
    } else {
      mesh = RandomSoup(rng, cam, seed % 4);
    }
    RasterOptions opt;
    opt.cull_backfaces = seed % 5 == 0;
    opt.near = seed % 3 == 0 ? 0.5 : 1e-3;
    RasterBuffers ref, fast;
    dinemo::test::RasterizeReference(mesh, pose, cam, opt, ref);
    opt.min_parallel_pixels = 0;  // these images are small: force the banded path
    for (int threads : {1, 2, 3}) {
      opt.num_threads = threads;
      opt.tile_size = (seed + threads) % 3 == 0 ? 1 : (seed % 2 ? 7 : 16);
      dinemo::Rasterize(mesh, pose, cam, opt, fast);
      RequireIdentical(ref, fast);
    }
    for (auto id : ref.face_id) covered += id >= 0;
    clipped_scenes += !fast.scratch.clip_bary.empty();
  }
  CHECK(covered > 100000);       // the scenes are not empty
  CHECK(clipped_scenes > 20);    // and near/guard-band clipping is exercised
}

TEST_CASE("without barycentrics, face ids and depths are those of the full pass", "[render][raster]") {
  // Seeded scenes, some with clipping; both kernels, one and two threads (banded path forced).
  std::size_t covered = 0;
  for (int seed = 0; seed < 40; ++seed) {
    CAPTURE(seed);
    std::mt19937 rng(static_cast<unsigned>(1000 + seed));
    const PinholeCamerad cam = SmallCamera(rng);
    const TriangleMesh<double> mesh = RandomSoup(rng, cam, seed % 4);
    RasterOptions opt;
    opt.near = seed % 3 == 0 ? 0.5 : 1e-3;
    opt.min_parallel_pixels = 0;
    RasterBuffers full, ref, fast;
    dinemo::test::RasterizeReference(mesh, Rigid3d(), cam, opt, full);
    opt.barycentrics = false;
    dinemo::test::RasterizeReference(mesh, Rigid3d(), cam, opt, ref);
    CHECK(ref.bary.empty());
    for (int threads : {1, 2}) {
      opt.num_threads = threads;
      dinemo::Rasterize(mesh, Rigid3d(), cam, opt, fast);
      CHECK(fast.bary.empty());
      for (const RasterBuffers* b : {&ref, &fast}) {
        REQUIRE(b->NumPixels() == full.NumPixels());
        std::size_t id_diff = 0, depth_diff = 0;
        for (std::size_t p = 0; p < full.NumPixels(); ++p) {
          id_diff += b->face_id[p] != full.face_id[p];
          depth_diff += std::memcmp(&b->depth[p], &full.depth[p], sizeof(float)) != 0;
        }
        CHECK(id_diff == 0);
        CHECK(depth_diff == 0);
      }
    }
    for (auto id : full.face_id) covered += id >= 0;
    if (seed == 0) {  // nothing interpolates without weights
      const Eigen::MatrixXd attrs = Eigen::MatrixXd::Ones(mesh.NumVertices(), 2);
      dinemo::RowMajorMatrixX<double> img(static_cast<Eigen::Index>(fast.NumPixels()), 2);
      CHECK_THROWS_WITH(dinemo::Interpolate(fast, mesh.faces, attrs, img), Catch::Contains("no barycentrics"));
    }
  }
  CHECK(covered > 10000);
}

TEST_CASE("images below min_parallel_pixels give the same result on one thread", "[render][raster]") {
  std::mt19937 rng(12);
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  const PinholeCamerad cam{375.0, 375.0, 42.0, 16.0, 84, 32};  // the pose search's feature map
  const Rigid3d pose = dinemo::test::RandomViewpointPose(rng, 5.0, 5.0);
  RasterBuffers serial, banded, ref;
  RasterOptions opt;
  opt.num_threads = 2;
  dinemo::Rasterize(mesh, pose, cam, opt, serial);  // 84·32 < 32768: one thread
  opt.min_parallel_pixels = 0;
  dinemo::Rasterize(mesh, pose, cam, opt, banded);
  dinemo::test::RasterizeReference(mesh, pose, cam, opt, ref);
  RequireIdentical(ref, serial);
  RequireIdentical(ref, banded);
  CHECK(serial.scratch.chunks.size() == 1);  // one chunk of faces: the single-thread path
  CHECK(banded.scratch.chunks.size() > 1);
}

TEST_CASE("float meshes run the same kernel", "[render][raster]") {
  std::mt19937 rng(5);
  const PinholeCamerad cam = SmallCamera(rng);
  const auto mesh = dinemo::test::Icosphere(2);
  const Rigid3d pose = dinemo::test::RandomViewpointPose(rng, 3.0, 4.0);
  RasterBuffers ref, fast;
  dinemo::test::RasterizeReference(mesh.Cast<float>(), pose.Cast<float>(), cam.Cast<float>(), {}, ref);
  dinemo::Rasterize(mesh.Cast<float>(), pose.Cast<float>(), cam.Cast<float>(), {}, fast);
  RequireIdentical(ref, fast);
  RasterBuffers d;
  dinemo::Rasterize(mesh, pose, cam, {}, d);
  std::size_t same = 0, n = 0;
  for (std::size_t p = 0; p < d.NumPixels(); ++p) {
    n += d.face_id[p] >= 0;
    same += d.face_id[p] >= 0 && d.face_id[p] == fast.face_id[p];
  }
  CHECK(same >= n * 99 / 100);
}

TEST_CASE("a tiled plane is covered exactly once per pixel (top-left rule)", "[render][raster]") {
  // Vertices on pixel centres, on pixel corners and off-grid; every pixel sample must pass the
  // inside test of exactly one triangle.
  for (int variant = 0; variant < 3; ++variant) {
    CAPTURE(variant);
    PinholeCamerad cam{10.0, 10.0, 16.0, 12.0, 32, 24};
    // u = 16 + 10 x, v = 12 + 10 y: variant 0 puts vertices on pixel centres, 1 on pixel corners.
    TriangleMesh<double> plane = dinemo::test::GridPlane(8, 6, -2.05, 1.95, -1.55, 1.45);
    if (variant == 1) plane = dinemo::test::GridPlane(18, 14, -1.8, 1.8, -1.4, 1.4);
    if (variant == 2) {
      std::mt19937 rng(3);
      std::uniform_real_distribution<double> U(-0.04, 0.04);
      for (Eigen::Index i = 0; i < plane.NumVertices(); ++i) {
        const double x = plane.vertices(i, 0), y = plane.vertices(i, 1);
        if (x > -2.0 && x < 1.9 && y > -1.5 && y < 1.4) plane.vertices.row(i) << x + U(rng), y + U(rng), 0.0;
      }
    }
    // Plane at z = 1 facing the camera (object z axis maps to camera z; margin outside the image).
    const Rigid3d pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1));
    for (auto& x : {0}) {
      (void)x;
      std::vector<int> count(static_cast<std::size_t>(cam.width * cam.height), 0);
      const dinemo::detail::RasterCamera rc{cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height};
      for (Eigen::Index f = 0; f < plane.NumFaces(); ++f) {
        dinemo::detail::ScreenTriangle t;
        for (int k = 0; k < 3; ++k) {
          dinemo::detail::ProjectedVertex pv;
          dinemo::detail::TransformVertex(plane, Eigen::Matrix3d::Identity().eval(),
                                          Eigen::Vector3d(0, 0, 1), rc, 1e-3, plane.faces(f, k), pv);
          t.X[k] = pv.X;
          t.Y[k] = pv.Y;
          t.inv_z[k] = pv.inv_z;
        }
        t.face = static_cast<std::int32_t>(f);
        t.clip = -1;
        if (!dinemo::detail::FinishTriangle(t, rc, false)) continue;
        const auto e = dinemo::detail::SetupEdges(t);
        for (int r = 0; r < cam.height; ++r)
          for (int c = 0; c < cam.width; ++c) {
            const auto X = dinemo::detail::SampleCoord(c), Y = dinemo::detail::SampleCoord(r);
            bool in = true;
            for (int i = 0; i < 3; ++i) in = in && e.a[i] * X + e.b[i] * Y + e.c[i] >= 0;
            count[static_cast<std::size_t>(r * cam.width + c)] += in;
          }
      }
      std::size_t not_once = 0;
      for (int k : count) not_once += k != 1;
      CHECK(not_once == 0);
    }
    RasterBuffers out;
    RasterOptions opt;
    opt.num_threads = 2;
    opt.min_parallel_pixels = 0;
    dinemo::Rasterize(plane, pose, cam, opt, out);
    std::size_t empty = 0;
    for (auto id : out.face_id) empty += id < 0;
    CHECK(empty == 0);
  }
}

TEST_CASE("closed meshes have no holes: camera inside, and the inside of a silhouette", "[render][raster]") {
  std::mt19937 rng(11);
  const auto box = dinemo::CarBox();
  const auto cuboid = dinemo::BuildCuboidTemplate(box, 1000);
  const auto sphere = dinemo::test::Icosphere(3);
  PinholeCamerad cam{60.0, 60.0, 40.0, 30.0, 80, 60};
  RasterBuffers out;
  for (int trial = 0; trial < 20; ++trial) {
    CAPTURE(trial);
    // Camera at the box centre, random orientation: every pixel sees a wall (cuboid grids are not
    // welded; duplicated edge vertices snap identically).
    const Eigen::Vector3d centre = 0.5 * (box.min + box.max);
    const Eigen::Quaterniond q = dinemo::test::RandomRotation(rng);
    const Rigid3d inside(q, -(q * centre));
    dinemo::Rasterize(cuboid, inside, cam, {}, out);
    std::size_t empty = 0;
    for (auto id : out.face_id) empty += id < 0;
    CHECK(empty == 0);
    // Culling from inside: every wall is a back face.
    RasterOptions cull;
    cull.cull_backfaces = true;
    dinemo::Rasterize(cuboid, inside, cam, cull, out);
    std::size_t drawn = 0;
    for (auto id : out.face_id) drawn += id >= 0;
    CHECK(drawn == 0);

    // Sphere from outside: each pixel whose ray passes the sphere with a margin of 2% of its
    // radius inside the inscribed polytope is covered.
    const Eigen::Quaterniond qs = dinemo::test::RandomRotation(rng);
    const Rigid3d outside(qs, Eigen::Vector3d(0.3 * (trial % 3 - 1), 0.2, 3.0));
    dinemo::Rasterize(sphere, outside, cam, {}, out);
    const Eigen::Vector3d c = outside.translation();
    const double inscribed = 0.98;  // level-3 icosphere: faces are within 0.5% of the unit sphere
    std::size_t holes = 0, tested = 0;
    for (int r = 0; r < cam.height; ++r)
      for (int col = 0; col < cam.width; ++col) {
        const Eigen::Vector3d d = cam.Unproject({col + 0.5, r + 0.5}).normalized();
        const double dist = (c - c.dot(d) * d).norm();
        if (dist < inscribed) {
          ++tested;
          holes += out.face_id[static_cast<std::size_t>(r * cam.width + col)] < 0;
        }
      }
    CHECK(tested > 500);
    CHECK(holes == 0);
  }
}

TEST_CASE("back-face culling on the cuboid template keeps exactly the front faces", "[render][raster]") {
  std::mt19937 rng(2);
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  const auto normals = mesh.FaceNormals();
  PinholeCamerad cam{375.0, 375.0, 42.0, 16.0, 84, 32};
  for (int trial = 0; trial < 30; ++trial) {
    const Rigid3d pose = dinemo::test::RandomViewpointPose(rng, 4.0, 6.0);
    RasterBuffers all, front;
    RasterOptions opt;
    dinemo::Rasterize(mesh, pose, cam, opt, all);
    opt.cull_backfaces = true;
    dinemo::Rasterize(mesh, pose, cam, opt, front);
    // Convex closed surface: the front faces already win every pixel.
    CHECK(all.face_id == front.face_id);
    const Eigen::Vector3d eye_obj = pose.InverseTranslation();
    std::size_t wrong = 0;
    for (auto f : front.face_id) {
      if (f < 0) continue;
      const Eigen::Vector3d a = mesh.Vertex(mesh.faces(f, 0));
      wrong += normals.row(f).dot(eye_obj - a) <= 0;  // must face the eye
    }
    CHECK(wrong == 0);
    // Culling with the opposite winding leaves only the inside (far) walls.
    TriangleMesh<double> flipped = mesh;
    flipped.faces.col(1).swap(flipped.faces.col(2));
    dinemo::Rasterize(flipped, pose, cam, opt, front);
    std::size_t near_faces = 0;
    for (auto f : front.face_id) {
      if (f < 0) continue;
      const Eigen::Vector3d a = mesh.Vertex(mesh.faces(f, 0));
      near_faces += normals.row(f).dot(eye_obj - a) > 0;
    }
    CHECK(near_faces == 0);
  }
}

TEST_CASE("depth and barycentrics match the ray-triangle intersection", "[render][raster]") {
  std::mt19937 rng(9);
  PinholeCamerad cam{50.0, 55.0, 31.3, 20.7, 64, 48};
  double worst_depth = 0, worst_point = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const auto mesh = RandomSoup(rng, cam, 0);
    RasterBuffers out;
    RasterOptions opt;
    opt.near = 0.2;
    dinemo::Rasterize(mesh, Rigid3d(), cam, opt, out);
    for (int r = 0; r < cam.height; ++r)
      for (int c = 0; c < cam.width; ++c) {
        const std::size_t p = static_cast<std::size_t>(r * cam.width + c);
        const int f = out.face_id[p];
        if (f < 0) continue;
        const float* b = &out.bary[3 * p];
        Eigen::Vector3d P = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) P += static_cast<double>(b[k]) * mesh.Vertex(mesh.faces(f, k));
        CHECK(std::abs(b[0] + b[1] + b[2] - 1.0f) < 1e-5f);
        // The interpolated point lies on the pixel ray at the reported depth (up to the 1/256 px
        // vertex snapping and float storage).
        const double rel = std::abs(P.z() - out.depth[p]) / P.z();
        worst_depth = std::max(worst_depth, rel);
        const Eigen::Vector2d uv = cam.Project(Eigen::Vector3d(P));
        worst_point = std::max(worst_point, (uv - Eigen::Vector2d(c + 0.5, r + 0.5)).norm());
      }
  }
  CHECK(worst_point < 0.02);  // pixels (only near-degenerate or huge triangles come close)
  CHECK(worst_depth < 2e-3);
}

TEST_CASE("a floor crossing the near plane is clipped, not dropped", "[render][raster]") {
  // Quad y = 1 (below the camera), x in [−4, 4], z in [−4, 6]: two triangles with vertices behind
  // the camera. Every pixel whose ray hits the quad beyond the near plane must see it at the exact
  // intersection depth, with barycentrics that reproduce the hit point from the original corners.
  TriangleMesh<double> quad;
  quad.vertices.resize(4, 3);
  quad.vertices << -4, 1, -4, 4, 1, -4, 4, 1, 6, -4, 1, 6;
  quad.faces.resize(2, 3);
  quad.faces << 0, 1, 2, 0, 2, 3;
  PinholeCamerad cam{40.0, 40.0, 32.0, 24.0, 64, 48};
  RasterOptions opt;
  opt.near = 0.05;
  RasterBuffers out, ref;
  dinemo::Rasterize(quad, Rigid3d(), cam, opt, out);
  dinemo::test::RasterizeReference(quad, Rigid3d(), cam, opt, ref);
  RequireIdentical(out, ref);
  std::size_t expected = 0, wrong = 0;
  double worst = 0;
  for (int r = 0; r < cam.height; ++r)
    for (int c = 0; c < cam.width; ++c) {
      const Eigen::Vector3d d = cam.Unproject({c + 0.5, r + 0.5});
      const std::size_t p = static_cast<std::size_t>(r * cam.width + c);
      const bool hits = d.y() > 0 && std::abs(d.x() / d.y()) < 4 && 1.0 / d.y() < 6 &&
                        1.0 / d.y() > opt.near;
      // Stay away from the quad's far and side edges, where snapping decides.
      const bool margin = std::abs(std::abs(d.x() / d.y()) - 4) > 0.05 && std::abs(1.0 / d.y() - 6) > 0.05;
      if (!margin) continue;
      if (hits) {
        ++expected;
        if (out.face_id[p] < 0) {
          ++wrong;
          continue;
        }
        const double z = 1.0 / d.y();
        worst = std::max(worst, std::abs(out.depth[p] - z) / z);
        Eigen::Vector3d P = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k)
          P += static_cast<double>(out.bary[3 * p + k]) * quad.Vertex(quad.faces(out.face_id[p], k));
        CHECK((P - z * d).norm() < 1e-3 * z);
      } else {
        wrong += out.face_id[p] >= 0;
      }
    }
  CHECK(expected > 800);
  CHECK(wrong == 0);
  // Vertex snapping (1/512 px) moves the 1/z plane: near the horizon d(1/z)/dv = 1/fy, so the
  // relative depth error there is up to z / (512 fy) ≈ 3e-4 at z = 6.
  CHECK(worst < 5e-4);
}

TEST_CASE("ties in depth keep the lower face index", "[render][raster]") {
  // The same triangle twice: face 0 wins everywhere.
  TriangleMesh<double> m;
  m.vertices.resize(3, 3);
  m.vertices << -1, -1, 2, 1, -1, 2, 0, 1, 2;
  m.faces.resize(3, 3);
  m.faces << 0, 1, 2, 0, 1, 2, 1, 2, 0;
  PinholeCamerad cam{20.0, 20.0, 16.0, 16.0, 32, 32};
  RasterBuffers out;
  RasterOptions opt;
  opt.num_threads = 2;
  opt.min_parallel_pixels = 0;
  opt.tile_size = 4;
  dinemo::Rasterize(m, Rigid3d(), cam, opt, out);
  std::size_t n = 0;
  for (auto id : out.face_id) {
    CHECK(id <= 0);
    n += id == 0;
  }
  CHECK(n > 50);
}

TEST_CASE("buffers are reused and the result does not depend on the previous call", "[render][raster]") {
  std::mt19937 rng(4);
  const auto mesh = dinemo::test::Icosphere(2);
  PinholeCamerad cam{30.0, 30.0, 20.0, 15.0, 40, 30};
  const Rigid3d pose = dinemo::test::RandomViewpointPose(rng, 3.0, 3.0);
  RasterBuffers out, fresh;
  dinemo::Rasterize(mesh, pose, cam, {}, out);
  const auto* ids = out.face_id.data();
  const auto* depth = out.depth.data();
  dinemo::Rasterize(dinemo::test::GridPlane(3, 3, -1, 1, -1, 1), Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 2)),
                    cam, {}, out);
  dinemo::Rasterize(mesh, pose, cam, {}, out);
  CHECK(out.face_id.data() == ids);
  CHECK(out.depth.data() == depth);
  dinemo::test::RasterizeReference(mesh, pose, cam, {}, fresh);
  RequireIdentical(out, fresh);
}

TEST_CASE("bad options and meshes are rejected", "[render][raster]") {
  RasterOptions opt;
  opt.near = 0;
  CHECK_THROWS_AS(opt.Check(), dinemo::Error);
  opt = {};
  opt.num_threads = -1;
  CHECK_THROWS_AS(opt.Check(), dinemo::Error);
  opt = {};
  opt.tile_size = 0;
  CHECK_THROWS_WITH(opt.Check(), Catch::Contains("tile_size"));
  opt = {};
  opt.min_parallel_pixels = -1;
  CHECK_THROWS_WITH(opt.Check(), Catch::Contains("min_parallel_pixels"));
  auto mesh = dinemo::test::Icosphere(0);
  mesh.faces(3, 1) = 99;
  RasterBuffers out;
  PinholeCamerad cam{30.0, 30.0, 20.0, 15.0, 40, 30};
  CHECK_THROWS_WITH(dinemo::Rasterize(mesh, Rigid3d(), cam, {}, out), Catch::Contains("out of range"));
  cam.width = 0;
  CHECK_THROWS_AS(dinemo::Rasterize(dinemo::test::Icosphere(0), Rigid3d(), cam, {}, out), dinemo::Error);
}

TEST_CASE("vertex visibility rules on the cuboid template", "[render][visibility]") {
  std::mt19937 rng(8);
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  const auto normals = mesh.FaceNormals();
  PinholeCamerad cam{1500.0, 1500.0, 336.0, 128.0, 672, 256};
  for (int trial = 0; trial < 5; ++trial) {
    const Rigid3d pose = dinemo::test::RandomViewpointPose(rng, 5.0, 5.0);
    RasterBuffers out;
    RasterOptions opt;
    opt.num_threads = 2;
    dinemo::Rasterize(mesh, pose, cam, opt, out);
    std::vector<std::uint8_t> by_faces, by_depth;
    dinemo::VisibleVerticesByFaces(out, mesh, by_faces);
    // The tolerance must cover the depth slope over half a pixel on oblique sides.
    dinemo::VisibleVerticesByDepth(out, mesh, pose, cam, 1e-2, by_depth);
    // Independent rule for a convex box: a vertex is visible iff it lies on a side whose outward
    // normal faces the eye (vertices on edges between a visible and a hidden side count as visible).
    const Eigen::Vector3d eye = pose.InverseTranslation();
    std::vector<std::uint8_t> expect(static_cast<std::size_t>(mesh.NumVertices()), 0);
    std::vector<double> cosine(expect.size(), 0.0);  // how squarely the vertex's side faces the eye
    for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
      const Eigen::Vector3d to_eye = eye - mesh.Vertex(mesh.faces(f, 0));
      const double cs = normals.row(f).dot(to_eye) / to_eye.norm();
      if (cs > 1e-9)
        for (int k = 0; k < 3; ++k) {
          expect[static_cast<std::size_t>(mesh.faces(f, k))] = 1;
          auto& c = cosine[static_cast<std::size_t>(mesh.faces(f, k))];
          c = std::max(c, cs);
        }
    }
    // Cuboid sides are separate grids: the duplicate vertex on the hidden side of an edge is not
    // part of a visible face, so (a) matches the rule exactly up to sub-pixel faces; (b) says
    // visible for both duplicates.
    std::size_t a_mismatch = 0, b_missing = 0, b_extra = 0, n_visible = 0;
    for (std::size_t i = 0; i < expect.size(); ++i) {
      n_visible += expect[i];
      a_mismatch += by_faces[i] != expect[i];
      b_missing += expect[i] && cosine[i] > 0.2 && !by_depth[i];  // grazing sides need more tol
      b_extra += !expect[i] && by_depth[i];
    }
    CAPTURE(trial, n_visible, a_mismatch, b_missing, b_extra);
    CHECK(n_visible > 200);
    CHECK(a_mismatch <= n_visible / 50);
    CHECK(b_missing <= n_visible / 50);
    CHECK(b_extra <= n_visible * 3 / 10);
  }
}
