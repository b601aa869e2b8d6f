// Simulated feature datasets: reproducibility, level ranges, geometric truth, the knobs, and the
// dataset layout written by the CLI code path (apps/dinemo/synth_write.hpp).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "dinemo/core.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/synth/feature_dataset.hpp"
#include "test_support.hpp"

using namespace dinemo;
using namespace dinemo::synth;

namespace {
SynthFeatureOptions SmallOptions() {
  SynthFeatureOptions o;
  o.seed = 7;
  o.features.dim = 16;
  return o;
}
// Pixel centres inside the convex hull of 2-D points (independent of the rasteriser).
std::vector<std::uint8_t> HullMask(std::vector<Eigen::Vector2d> pts, int w, int h) {
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  std::vector<Eigen::Vector2d> hull;
  const auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  for (int pass = 0; pass < 2; ++pass) {
    const std::size_t start = hull.size();
    for (const auto& p : pts) {
      while (hull.size() >= start + 2 && cross(hull[hull.size() - 2], hull.back(), p) <= 0) hull.pop_back();
      hull.push_back(p);
    }
    hull.pop_back();
    std::reverse(pts.begin(), pts.end());
  }
  std::vector<std::uint8_t> m(static_cast<std::size_t>(w) * h, 0);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector2d q(c + 0.5, r + 0.5);
      bool inside = true;
      for (std::size_t i = 0; i < hull.size() && inside; ++i)
        inside = cross(hull[i], hull[(i + 1) % hull.size()], q) >= 0;
      m[static_cast<std::size_t>(r) * w + c] = inside ? 255 : 0;
    }
  return m;
}
}  // namespace

TEST_CASE("feature generator: car defaults and reproducibility", "[synth][features]") {
  const SynthFeatureGenerator gen(SmallOptions());
  CHECK(gen.template_mesh().NumVertices() == 1024);
  CHECK(gen.neural_mesh().FeatureDim() == 16);
  const auto cam = gen.options().FeatureCamera();
  CHECK(cam.width == 84);
  CHECK(cam.height == 32);
  CHECK(cam.fx == 375.0);
  CHECK(cam.cx == 42.0);
  CHECK(cam.cy == 16.0);
  const auto a = gen.Generate(3, OcclusionLevel::kL1);
  const auto b = gen.Generate(3, OcclusionLevel::kL1);
  const auto c = gen.Generate(4, OcclusionLevel::kL1);
  CHECK(std::equal(a.features.values().begin(), a.features.values().end(), b.features.values().begin()));
  CHECK(a.mask == b.mask);
  CHECK(a.record == b.record);
  CHECK(a.record.viewpoint.azimuth != c.record.viewpoint.azimuth);
  // Another generator with the same options: same neural mesh, same samples.
  const SynthFeatureGenerator gen2(SmallOptions());
  CHECK(gen2.neural_mesh().vertex_features == gen.neural_mesh().vertex_features);
  const auto a2 = gen2.Generate(3, OcclusionLevel::kL1);
  CHECK(std::equal(a.features.values().begin(), a.features.values().end(), a2.features.values().begin()));
  // Unit features everywhere.
  for (std::size_t p = 0; p < a.features.NumPixels(); ++p)
    REQUIRE(a.features.Matrix().row(static_cast<Eigen::Index>(p)).norm() == Approx(1.0).margin(1e-5));
}

TEST_CASE("feature generator: levels differ only under the occluders, within their ranges", "[synth][features]") {
  const SynthFeatureGenerator gen(SmallOptions());
  for (int scene = 0; scene < 6; ++scene) {
    const auto l0 = gen.Generate(scene, OcclusionLevel::kL0);
    CHECK(l0.mask == l0.object);
    for (auto level : {OcclusionLevel::kL1, OcclusionLevel::kL2, OcclusionLevel::kL3}) {
      const auto s = gen.Generate(scene, level);
      CHECK(s.object == l0.object);
      CHECK(s.record.viewpoint.azimuth == l0.record.viewpoint.azimuth);
      // Measured from the masks alone.
      std::size_t obj = 0, vis = 0;
      for (std::size_t p = 0; p < s.mask.size(); ++p) {
        obj += s.object[p] != 0;
        vis += s.mask[p] != 0;
        if (!s.occlusion.Occluded(p)) {
          REQUIRE(s.features.Matrix().row(static_cast<Eigen::Index>(p)) ==
                  l0.features.Matrix().row(static_cast<Eigen::Index>(p)));
        }
      }
      const double occluded = 1.0 - double(vis) / double(obj);
      const auto [lo, hi] = LevelRange(level);
      CHECK(occluded >= lo);
      CHECK(occluded <= hi);
      CHECK(occluded == Approx(s.record.occlusion).margin(1e-12));
      CHECK(s.record.level == static_cast<int>(level));
    }
  }
}

TEST_CASE("feature generator: the object mask is the projected cuboid", "[synth][features]") {
  auto o = SmallOptions();
  o.shape = {0.0, 0.0, 0.0};  // the image object is the template itself
  const SynthFeatureGenerator gen(o);
  const auto cam = o.FeatureCamera();
  for (int scene = 0; scene < 5; ++scene) {
    const auto s = gen.Generate(scene, OcclusionLevel::kL0);
    // The box is convex: its silhouette is the hull of its projected corners.
    const Box3 box = CarBox();
    std::vector<Eigen::Vector2d> corners;
    const Rigid3d T = ViewpointToPose(s.record.viewpoint);
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d p((i & 1) ? box.max.x() : box.min.x(), (i & 2) ? box.max.y() : box.min.y(),
                              (i & 4) ? box.max.z() : box.min.z());
      corners.push_back(cam.Project<double>(T * p));
    }
    const auto hull = HullMask(corners, cam.width, cam.height);
    std::size_t diff = 0, area = 0;
    for (std::size_t p = 0; p < hull.size(); ++p) {
      diff += hull[p] != s.object[p];
      area += hull[p] != 0;
    }
    CHECK(area > 300);
    CHECK(double(diff) / double(area) < 0.01);  // pixel centres exactly on an edge only
  }
}

TEST_CASE("front/back knob: the azimuth + pi pose fits the image as well as the truth", "[synth][features]") {
  for (double X : {0.0, 1.0}) {
    auto o = SmallOptions();
    o.features.dim = 64;
    o.features.front_back = X;
    o.noise = 0.0;
    o.shape = {0.0, 0.0, 0.0};
    const SynthFeatureGenerator gen(o);
    const auto cam = o.FeatureCamera();
    const auto& nm = gen.neural_mesh();
    double sum = 0;
    int n = 0;
    for (int scene = 0; scene < 4; ++scene) {
      const auto s = gen.Generate(scene, OcclusionLevel::kL0);
      auto vp = s.record.viewpoint;
      vp.azimuth += std::numbers::pi;
      RasterBuffers rb;
      Rasterize(gen.template_mesh(), ViewpointToPose(vp), cam, RasterOptions{}, rb);
      for (std::size_t p = 0; p < rb.NumPixels(); ++p) {
        const int f = rb.face_id[p];
        if (f < 0 || !s.object[p]) continue;
        Eigen::VectorXf mix = Eigen::VectorXf::Zero(64);
        for (int k = 0; k < 3; ++k) mix += rb.bary[3 * p + k] * nm.vertex_features.row(nm.mesh.faces(f, k)).transpose();
        sum += mix.normalized().dot(s.features.Matrix().row(static_cast<Eigen::Index>(p)).transpose());
        ++n;
      }
    }
    const double mean = sum / n;
    INFO("front_back " << X << ": mean cosine of the flipped pose " << mean);
    if (X == 1.0) CHECK(mean > 0.9);
    else CHECK(mean < 0.4);
  }
}
