// Simulator building blocks: the generator, the pose distribution, symmetric features, occluders.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

#include "dinemo/core.hpp"
#include "dinemo/synth/occluder.hpp"
#include "dinemo/synth/pose_distribution.hpp"
#include "dinemo/synth/random.hpp"
#include "dinemo/synth/symmetric_features.hpp"
#include "test_support.hpp"

using namespace dinemo;
using namespace dinemo::synth;

TEST_CASE("Rng: SplitMix64 reference values, streams, moments", "[synth][rng]") {
  // SplitMix64 with state 0: the first outputs of the published reference implementation.
  // Rng(seed, stream) seeds the state with Mix(seed ^ Mix(stream + c)); check the core step by
  // driving Mix directly from the documented increments.
  CHECK(Rng::Mix(0x9E3779B97F4A7C15ull) == 0xE220A8397B1DCDAFull);
  CHECK(Rng::Mix(2 * 0x9E3779B97F4A7C15ull) == 0x6E789E6AA1B965F4ull);
  Rng a(42, 7), b(42, 7), c(42, 8), d(43, 7);
  bool differs_c = false, differs_d = false;
  for (int i = 0; i < 16; ++i) {
    const auto x = a.NextU64();
    CHECK(x == b.NextU64());
    differs_c |= x != c.NextU64();
    differs_d |= x != d.NextU64();
  }
  CHECK(differs_c);
  CHECK(differs_d);
  Rng r(1);
  double s = 0, s2 = 0, u = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double z = r.Normal();
    s += z;
    s2 += z * z;
    const double v = r.Uniform();
    REQUIRE(v >= 0.0);
    REQUIRE(v < 1.0);
    u += v;
  }
  CHECK(s / n == Approx(0.0).margin(0.01));
  CHECK(s2 / n == Approx(1.0).margin(0.01));
  CHECK(u / n == Approx(0.5).margin(0.005));
  for (int i = 0; i < 1000; ++i) REQUIRE(r.UniformInt(7) < 7u);
}

TEST_CASE("pose distribution stays in its documented ranges", "[synth][pose]") {
  PoseDistributionOptions o;
  o.Check();
  Rng rng(3);
  int inside_main = 0;
  const int n = 5000;
  double az_mean_sin = 0;
  for (int i = 0; i < n; ++i) {
    const auto vp = SampleViewpoint(o, rng);
    const double e = vp.elevation * 180 / std::numbers::pi;
    REQUIRE(vp.azimuth >= 0);
    REQUIRE(vp.azimuth < 2 * std::numbers::pi);
    REQUIRE(e >= -30);
    REQUIRE(e <= 60);
    REQUIRE(std::abs(vp.theta) <= 15 * std::numbers::pi / 180 + 1e-12);
    REQUIRE(vp.distance >= 4.5);
    REQUIRE(vp.distance <= 5.5);
    inside_main += (e >= -10 && e <= 40);
    az_mean_sin += std::sin(vp.azimuth);
  }
  // 90 % main range plus the part of the wide range that overlaps it (50/90 of 10 %).
  CHECK(inside_main / double(n) == Approx(0.9 + 0.1 * 50.0 / 90.0).margin(0.02));
  CHECK(az_mean_sin / n == Approx(0.0).margin(0.05));
  o.distance = -1;
  CHECK_THROWS_AS(o.Check(), Error);
}

TEST_CASE("symmetry partners of the car cuboid are the exact mirror vertices", "[synth][features]") {
  const auto mesh = BuildCuboidTemplate(CarBox(), 1000);
  const auto sp = ComputeSymmetryPartners(mesh);
  CHECK(sp.max_mismatch < 1e-9);
  const auto normals = VertexNormals(mesh);
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const auto fb = sp.front_back[static_cast<std::size_t>(i)];
    const auto lr = sp.left_right[static_cast<std::size_t>(i)];
    const Eigen::Vector3d p = mesh.Vertex(i), c = sp.centre;
    REQUIRE((mesh.Vertex(fb) - Eigen::Vector3d(2 * c.x() - p.x(), 2 * c.y() - p.y(), p.z())).norm() < 1e-9);
    REQUIRE((mesh.Vertex(lr) - Eigen::Vector3d(2 * c.x() - p.x(), p.y(), p.z())).norm() < 1e-9);
    // The partner lies on the mirrored face (duplicated edge vertices are told apart by normals).
    REQUIRE(normals(lr, 0) == Approx(-normals(i, 0)).margin(1e-12));
    REQUIRE(normals(fb, 1) == Approx(-normals(i, 1)).margin(1e-12));
  }
  // An asymmetric mesh is refused.
  TriangleMesh<double> tri;
  tri.vertices.resize(3, 3);
  tri.vertices << 0, 0, 0, 1, 0, 0, 0.2, 1, 0;
  tri.faces.resize(1, 3);
  tri.faces << 0, 1, 2;
  CHECK_THROWS_AS(ComputeSymmetryPartners(tri), Error);
}

TEST_CASE("symmetric features realise the knobs exactly", "[synth][features]") {
  const auto mesh = BuildCuboidTemplate(CarBox(), 1000);
  const auto sp = ComputeSymmetryPartners(mesh);
  for (auto [X, Y] : {std::pair{0.0, 0.0}, {0.9, 0.0}, {0.0, 0.8}, {0.7, 0.5}, {1.0, 1.0}}) {
    SymmetricFeatureOptions o;
    o.dim = 32;
    o.front_back = X;
    o.left_right = Y;
    Rng rng(11);
    const auto nm = MakeSymmetricNeuralMesh<double>(mesh, o, rng);
    nm.Check("synthetic neural mesh", 1e-12);
    const auto& C = nm.vertex_features;
    double cross_orbit = 0;
    int count = 0;
    for (Eigen::Index i = 0; i < C.rows(); ++i) {
      const auto fb = sp.front_back[static_cast<std::size_t>(i)];
      const auto lr = sp.left_right[static_cast<std::size_t>(i)];
      const auto both = sp.front_back[static_cast<std::size_t>(lr)];
      REQUIRE(C.row(i).dot(C.row(fb)) == Approx(X).margin(1e-10));
      REQUIRE(C.row(i).dot(C.row(lr)) == Approx(Y).margin(1e-10));
      REQUIRE(C.row(i).dot(C.row(both)) == Approx(X * Y).margin(1e-10));
      // A vertex far away (another orbit) is unrelated on average.
      const Eigen::Index j = (i * 37 + 101) % C.rows();
      if (j != i && j != fb && j != lr && j != both) {
        cross_orbit += C.row(i).dot(C.row(j));
        ++count;
      }
    }
    CHECK(std::abs(cross_orbit / count) < 0.1);
    CHECK(nm.NumBackground() == 32);
  }
  // Deterministic in the seed.
  SymmetricFeatureOptions o;
  o.dim = 16;
  Rng r1(5), r2(5);
  CHECK(MakeSymmetricNeuralMesh<float>(mesh, o, r1).vertex_features ==
        MakeSymmetricNeuralMesh<float>(mesh, o, r2).vertex_features);
  o.dim = 4;
  CHECK_THROWS_AS(o.Check(), Error);
}

TEST_CASE("smooth features: neighbours are more similar than strangers", "[synth][features]") {
  const auto mesh = BuildCuboidTemplate(CarBox(), 1000);
  SymmetricFeatureOptions o;
  o.dim = 64;
  o.smoothness = 0.9;
  Rng rng(2);
  const auto nm = MakeSymmetricNeuralMesh<double>(mesh, o, rng);
  double near = 0, far = 0;
  int nn = 0, nf = 0;
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    near += nm.vertex_features.row(mesh.faces(f, 0)).dot(nm.vertex_features.row(mesh.faces(f, 1)));
    ++nn;
    const Eigen::Index j = (mesh.faces(f, 0) + 512) % mesh.NumVertices();
    far += nm.vertex_features.row(mesh.faces(f, 0)).dot(nm.vertex_features.row(j));
    ++nf;
  }
  CHECK(near / nn > far / nf + 0.2);
}

TEST_CASE("occluders cover a fraction inside the level's range", "[synth][occluder]") {
  const int w = 84, h = 32;
  // An ellipse-shaped object.
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(w) * h, 0);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = (c + 0.5 - 42) / 33, y = (r + 0.5 - 16) / 11;
      mask[static_cast<std::size_t>(r) * w + c] = x * x + y * y <= 1.0;
    }
  OccluderOptions o;
  for (auto level : {OcclusionLevel::kL1, OcclusionLevel::kL2, OcclusionLevel::kL3}) {
    const auto [lo, hi] = LevelRange(level);
    for (int t = 0; t < 20; ++t) {
      Rng rng(100 + t, static_cast<int>(level));
      const auto occ = GenerateOcclusion(mask, w, h, level, o, rng);
      // Recount independently from the shapes.
      std::size_t obj = 0, covered = 0;
      for (int r = 0; r < h; ++r)
        for (int c = 0; c < w; ++c) {
          const auto p = static_cast<std::size_t>(r) * w + c;
          if (!mask[p]) continue;
          ++obj;
          covered += std::any_of(occ.shapes.begin(), occ.shapes.end(),
                                 [&](const auto& s) { return s.Contains(c + 0.5, r + 0.5); });
        }
      const double f = double(covered) / double(obj);
      REQUIRE(f == Approx(occ.fraction).margin(1e-12));
      REQUIRE(f >= lo);
      REQUIRE(f <= hi);
    }
  }
  Rng rng(1);
  const auto none = GenerateOcclusion(mask, w, h, OcclusionLevel::kL0, o, rng);
  CHECK(none.shapes.empty());
  CHECK(none.fraction == 0.0);
  CHECK(ParseOcclusionLevel("L2") == OcclusionLevel::kL2);
  CHECK(ParseOcclusionLevel("3") == OcclusionLevel::kL3);
  CHECK_THROWS_AS(ParseOcclusionLevel("L4"), Error);
  std::vector<std::uint8_t> empty(mask.size(), 0);
  CHECK_THROWS_AS(GenerateOcclusion(empty, w, h, OcclusionLevel::kL1, o, rng), Error);
}
