// SynthCars and SynthChairs: symmetric part colours, keypoints on the surface and on the rendered mask,
// occlusion levels measured from the masks, varied appearance, reproducibility.
#include <catch2/catch.hpp>

#include <map>

#include "dinemo/core.hpp"
#include "dinemo/synth/car_model.hpp"
#include "dinemo/synth/synth_cars.hpp"
#include "dinemo/synth/synth_chairs.hpp"
#include "dinemo/core/mesh_symmetry.hpp"
#include "test_support.hpp"

using namespace dinemo;
using namespace dinemo::synth;

namespace {
// Distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5).
double PointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * vb * denom + ac * vc * denom)).norm();
}

// Whether a pixel of the 3 × 3 block around (x, y) is on `mask` (W × H, non-zero = object).
bool NearMask(const std::vector<std::uint8_t>& mask, int width, int height, double x, double y) {
  const int c = static_cast<int>(std::floor(x)), r = static_cast<int>(std::floor(y));
  bool on = false;
  for (int dr = -1; dr <= 1; ++dr)
    for (int dc = -1; dc <= 1; ++dc) {
      const int rr = r + dr, cc = c + dc;
      if (rr >= 0 && cc >= 0 && rr < height && cc < width) on |= mask[static_cast<std::size_t>(rr) * width + cc] != 0;
    }
  return on;
}
}  // namespace

TEST_CASE("car model: left/right-symmetric parts have mirrored colours", "[synth][cars]") {
  Rng rng(9);
  for (int t = 0; t < 5; ++t) {
    const auto car = BuildCar(t == 0 ? CarShape{} : SampleCarShape(rng));
    REQUIRE(car.mesh.Check().num_degenerate_faces == 0);
    REQUIRE(car.colours.rows() == car.mesh.NumVertices());
    // Every vertex has a mirror vertex (x -> -x) with exactly the same colour.
    std::multimap<std::tuple<double, double, double>, Eigen::Index> by_pos;
    for (Eigen::Index i = 0; i < car.mesh.NumVertices(); ++i)
      by_pos.insert({{car.mesh.vertices(i, 0), car.mesh.vertices(i, 1), car.mesh.vertices(i, 2)}, i});
    for (Eigen::Index i = 0; i < car.mesh.NumVertices(); ++i) {
      const auto range = by_pos.equal_range({-car.mesh.vertices(i, 0), car.mesh.vertices(i, 1), car.mesh.vertices(i, 2)});
      bool found = false;
      for (auto it = range.first; it != range.second && !found; ++it)
        found = car.colours.row(it->second) == car.colours.row(i);
      REQUIRE(found);
    }
    // Mirrored keypoints are mirror images; front and back differ in colour (lights).
    for (int k = 0; k < 12; ++k) {
      const Eigen::Vector3d a = car.keypoints[static_cast<std::size_t>(k)];
      const Eigen::Vector3d b = car.keypoints[static_cast<std::size_t>(MirroredCarKeypoint(k))];
      REQUIRE(b.x() == Approx(-a.x()).margin(1e-15));
      REQUIRE(b.y() == Approx(a.y()).margin(1e-15));
      REQUIRE(b.z() == Approx(a.z()).margin(1e-15));
    }
    CHECK(car.keypoints[0].x() > 0);  // left is +x
    CHECK(car.keypoints[0].y() < 0);  // front is -y
    CHECK((CarPartColour(CarPart::kHeadlight) - CarPartColour(CarPart::kTaillight)).norm() > 0.3);
    // Keypoints lie on the surface.
    for (const auto& kp : car.keypoints) {
      double best = 1e9;
      for (Eigen::Index f = 0; f < car.mesh.NumFaces(); ++f)
        best = std::min(best, PointTriangleDistance(kp, car.mesh.Vertex(car.mesh.faces(f, 0)),
                                                    car.mesh.Vertex(car.mesh.faces(f, 1)),
                                                    car.mesh.Vertex(car.mesh.faces(f, 2))));
      REQUIRE(best < 1e-12);
    }
  }
}

TEST_CASE("synth cars: keypoints land on the mask, occlusion within the level range", "[synth][cars]") {
  SynthCarOptions o;
  o.seed = 5;
  const SynthCarGenerator gen(o);
  int visible_total = 0, hidden_total = 0;
  for (int scene = 0; scene < 6; ++scene) {
    const auto l0 = gen.Generate(scene, OcclusionLevel::kL0);
    REQUIRE(l0.record.keypoints.size() == 12);
    REQUIRE(l0.record.bbox.has_value());
    int visible = 0;
    for (const auto& kp : l0.record.keypoints) {
      if (!kp.visible) {
        ++hidden_total;
        continue;
      }
      ++visible;
      // Within one pixel of a car pixel of the rendered mask.
      REQUIRE(NearMask(l0.mask, o.image_width, o.image_height, kp.x, kp.y));
      const auto& b = *l0.record.bbox;
      REQUIRE(kp.x >= b[0] - 1);
      REQUIRE(kp.x <= b[2] + 1);
      REQUIRE(kp.y >= b[1] - 1);
      REQUIRE(kp.y <= b[3] + 1);
    }
    // A car seen from one side shows at most one side's wheels and never all 12 points.
    CHECK(visible >= 3);
    CHECK(visible <= 10);
    visible_total += visible;
    for (auto level : {OcclusionLevel::kL1, OcclusionLevel::kL2, OcclusionLevel::kL3}) {
      const auto s = gen.Generate(scene, level);
      REQUIRE(s.object == l0.object);
      std::size_t obj = 0, vis = 0;
      for (std::size_t p = 0; p < s.mask.size(); ++p) {
        obj += s.object[p] != 0;
        vis += s.mask[p] != 0;
        if (!s.occlusion.Occluded(p)) {
          REQUIRE(s.rgb[3 * p] == l0.rgb[3 * p]);
          REQUIRE(s.rgb[3 * p + 2] == l0.rgb[3 * p + 2]);
        }
      }
      const auto [lo, hi] = LevelRange(level);
      const double occluded = 1.0 - double(vis) / double(obj);
      CHECK(occluded >= lo);
      CHECK(occluded <= hi);
      // Occluded keypoints are marked invisible.
      for (std::size_t k = 0; k < 12; ++k) {
        const auto& kp = s.record.keypoints[k];
        if (l0.record.keypoints[k].visible && !kp.visible) {
          const std::size_t px = static_cast<std::size_t>(std::floor(kp.y)) * o.image_width +
                                 static_cast<std::size_t>(std::floor(kp.x));
          REQUIRE(s.occlusion.Occluded(px));
        }
        if (kp.visible) REQUIRE(l0.record.keypoints[k].visible);
      }
    }
  }
  CHECK(visible_total > 0);
  CHECK(hidden_total > 0);
  // Reproducible.
  const auto a = gen.Generate(2, OcclusionLevel::kL2), b = gen.Generate(2, OcclusionLevel::kL2);
  CHECK(a.rgb == b.rgb);
  CHECK(a.record == b.record);
}

TEST_CASE("synth cars: keypoint visibility follows the viewing side", "[synth][cars]") {
  SynthCarOptions o;
  o.shape_variation = 0;
  o.pixel_noise = 0;
  const auto car = BuildCar(CarShape{});
  const auto cam = o.Camera();
  // Seen from the car's left (+x): azimuth where the camera centre has x > 0.
  for (auto [az, left_visible] : {std::pair{std::numbers::pi / 2, true}, {3 * std::numbers::pi / 2, false}}) {
    const Pascal3DViewpointd vp{az, 0.2, 0.0, 5.0};
    CHECK((ViewpointCameraCentre(vp).x() > 0) == left_visible);
    const Rigid3d T = ViewpointToPose(vp);
    RasterBuffers rb;
    Rasterize(car.mesh, T, cam, RasterOptions{}, rb);
    const auto kps = ProjectCarKeypoints(car, T, cam, rb, nullptr, o.keypoint_depth_tolerance);
    CHECK(kps[0].visible == left_visible);   // left_front_wheel
    CHECK(kps[1].visible == left_visible);   // left_back_wheel
    CHECK(kps[2].visible == !left_visible);  // right_front_wheel
    CHECK(kps[3].visible == !left_visible);
  }
}

// ---- SynthChairs: the second category (synth/chair_model.hpp, synth/synth_chairs.hpp) ----

TEST_CASE("chair model: keypoints on the surface, exactly left/right symmetric", "[synth][chairs]") {
  for (const auto& shape : ReferenceChairShapes()) {
    const ChairModel chair = BuildChair(shape);
    chair.mesh.Check("chair");
    REQUIRE(chair.face_part.size() == static_cast<std::size_t>(chair.mesh.NumFaces()));
    for (std::size_t k = 0; k < chair.keypoints.size(); ++k) {
      double best = 1e9;
      for (Eigen::Index f = 0; f < chair.mesh.NumFaces(); ++f)
        best = std::min(best, PointTriangleDistance(chair.keypoints[k], chair.mesh.Vertex(chair.mesh.faces(f, 0)),
                                                    chair.mesh.Vertex(chair.mesh.faces(f, 1)),
                                                    chair.mesh.Vertex(chair.mesh.faces(f, 2))));
      INFO(kChairKeypointNames[k] << " open back " << shape.open_back << " arms " << shape.arms);
      CHECK(best < 2e-3);
    }
    // Left/right keypoints are mirror images (x ↦ −x).
    for (std::size_t k = 0; k < chair.keypoints.size(); k += 2) {
      const Eigen::Vector3d l = chair.keypoints[k], r = chair.keypoints[k + 1];
      CHECK((l - Eigen::Vector3d(-r.x(), r.y(), r.z())).norm() < 1e-12);
      CHECK(l.x() > 0);
    }
    double mismatch = 1;
    (void)MirrorPartners(chair.mesh, Eigen::Vector3d(-1, 1, 1), &mismatch);
    CHECK(mismatch < 1e-12);
  }
}

TEST_CASE("synth chairs: keypoints on the mask, the back hides the back keypoints from behind", "[synth][chairs]") {
  SynthCarOptions o = DefaultChairSceneOptions();
  o.seed = 3;
  const SynthChairGenerator gen(o);
  int visible_total = 0, seen_from_behind = 0, behind = 0;
  for (int scene = 0; scene < 12; ++scene) {
    const auto s = gen.Generate(scene, OcclusionLevel::kL0);
    REQUIRE(s.record.keypoints.size() == 10);
    for (const auto& kp : s.record.keypoints) {
      if (!kp.visible) continue;
      ++visible_total;
      CHECK(NearMask(s.mask, o.image_width, o.image_height, kp.x, kp.y));
    }
    // Azimuth near π: the camera behind the chair (PASCAL3D+ azimuth 0 looks at the front, −y).
    const double az = s.record.viewpoint.azimuth;
    if (std::abs(std::remainder(az - std::numbers::pi, 2 * std::numbers::pi)) < 0.6) {
      ++behind;
      seen_from_behind += s.record.keypoints[0].visible + s.record.keypoints[1].visible;
    }
  }
  CHECK(visible_total > 12 * 3);
  CHECK(seen_from_behind == 0);
  INFO("scenes seen from behind: " << behind);
}

TEST_CASE("varied appearance: same geometry, masks and keypoints; other colours per instance", "[synth][chairs][cars]") {
  SynthCarOptions fixed_o = DefaultChairSceneOptions(), varied_o = fixed_o;
  fixed_o.seed = varied_o.seed = 9;
  varied_o.appearance = CarAppearance::kVaried;
  const SynthChairGenerator fixed(fixed_o), varied(varied_o);
  const auto a = fixed.Generate(2, OcclusionLevel::kL1), b = varied.Generate(2, OcclusionLevel::kL1);
  CHECK(a.mask == b.mask);
  CHECK(a.record == b.record);
  CHECK(a.rgb != b.rgb);
  // Cars too; two instances get different seat/body colours.
  SynthCarOptions car_o;
  car_o.appearance = CarAppearance::kVaried;
  const SynthCarGenerator cars(car_o);
  const auto c0 = cars.Generate(0, OcclusionLevel::kL0), c1 = cars.Generate(1, OcclusionLevel::kL0);
  CHECK(c0.rgb != c1.rgb);
  Rng r0(1, 2), r1(1, 3);
  CarModel m0 = BuildCar(CarShape{}), m1 = m0;
  RecolourCar(m0, r0);
  RecolourCar(m1, r1);
  CHECK((m0.colours - m1.colours).cwiseAbs().maxCoeff() > 0.05f);
  CHECK(m0.mesh.vertices == m1.mesh.vertices);
}
