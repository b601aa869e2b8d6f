#pragma once
/// \file
/// SynthCars geometry: a procedural car of boxes, a frustum cabin and cylinder wheels, with
/// per-vertex part colours and the 12 PASCAL3D+ car keypoints as 3-D surface points.
///
/// CAD frame as NeMo's car (docs/conventions.md): x = width, y = length with the front at −y,
/// z = up, the wheels standing on z = ground. The car's *left* is +x (facing −y with z up, the
/// left hand points to +x). Every part is built left/right symmetric (centred parts are symmetric
/// boxes, paired parts are exact mirror images, x ↦ −x), and part colours are fixed per part
/// kind, so appearance alone cannot tell the left side from the right one; front and back differ
/// (head vs tail lights, white vs yellow plate, a slight front-to-back body gradient).

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/synth/part_mesh.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

/// PASCAL3D+ car keypoint names, in this order everywhere (annotations, pair files).
inline constexpr std::array<std::string_view, 12> kCarKeypointNames = {
    "left_front_wheel",      "left_back_wheel",        "right_front_wheel",
    "right_back_wheel",      "upper_left_windshield",  "upper_right_windshield",
    "upper_left_rearwindow", "upper_right_rearwindow", "left_front_light",
    "right_front_light",     "left_back_trunk",        "right_back_trunk"};

/// The keypoint index of the mirrored side (left ↔ right), for flip-aware evaluation.
[[nodiscard]] inline int MirroredCarKeypoint(int k) {
  static constexpr std::array<int, 12> kMirror = {2, 3, 0, 1, 5, 4, 7, 6, 9, 8, 11, 10};
  DINEMO_CHECK(k >= 0 && k < 12, "MirroredCarKeypoint: index ", k, " out of range");
  return kMirror[static_cast<std::size_t>(k)];
}

enum class CarPart : std::uint8_t {
  kBody, kRoof, kWindshield, kRearWindow, kSideWindow, kTire, kHub, kHeadlight, kTaillight,
  kFrontPlate, kBackPlate, kUnderside
};

/// The fixed colour of a part kind (linear RGB in [0, 1]).
[[nodiscard]] inline Eigen::Vector3f CarPartColour(CarPart p) {
  switch (p) {
    case CarPart::kBody: return {0.70f, 0.12f, 0.10f};
    case CarPart::kRoof: return {0.62f, 0.10f, 0.09f};
    case CarPart::kWindshield:
    case CarPart::kRearWindow: return {0.16f, 0.24f, 0.36f};
    case CarPart::kSideWindow: return {0.22f, 0.30f, 0.42f};
    case CarPart::kTire: return {0.06f, 0.06f, 0.06f};
    case CarPart::kHub: return {0.68f, 0.68f, 0.72f};
    case CarPart::kHeadlight: return {1.00f, 0.95f, 0.75f};
    case CarPart::kTaillight: return {0.95f, 0.40f, 0.05f};
    case CarPart::kFrontPlate: return {0.95f, 0.95f, 0.95f};
    case CarPart::kBackPlate: return {0.95f, 0.85f, 0.20f};
    case CarPart::kUnderside: return {0.10f, 0.10f, 0.10f};
  }
  Fail("CarPartColour: invalid part");
}

/// Proportions of one car (CAD units). Defaults: the reference instance, which roughly fills
/// NeMo's car cuboid (core/cuboid_template.hpp CarBox()).
struct CarShape {
  double length = 0.85;            ///< body length along y
  double width = 0.35;             ///< body width along x
  double ground = -0.168;          ///< z of the wheels' contact points
  double wheel_radius = 0.065;
  double wheel_width = 0.05;
  double wheelbase_fraction = 0.62;///< axle distance / length
  double body_bottom = 0.035;      ///< body bottom above ground
  double body_height = 0.13;       ///< body top − body bottom
  double cabin_height = 0.12;
  double cabin_length_fraction = 0.55;  ///< cabin bottom length / length
  double cabin_offset = 0.04;      ///< cabin centre along +y (towards the back)
  double windshield_slope = 0.09;  ///< how far the roof's front edge sits behind the cabin's
  double rear_slope = 0.06;        ///< how far the roof's back edge sits before the cabin's
  double cabin_width_fraction = 0.9;    ///< cabin bottom width / width
  double roof_width_fraction = 0.8;     ///< roof width / width
  double light_width = 0.07, light_height = 0.035;
  double plate_width = 0.11, plate_height = 0.03;

  void Check() const {
    const auto pos = [](double x) { return std::isfinite(x) && x > 0; };
    DINEMO_CHECK(pos(length) && pos(width) && pos(wheel_radius) && pos(wheel_width) &&
                     pos(body_height) && pos(cabin_height) && pos(light_width) &&
                     pos(light_height) && pos(plate_width) && pos(plate_height),
                 "CarShape: sizes must be finite and positive");
    DINEMO_CHECK(std::isfinite(ground) && std::isfinite(cabin_offset) && std::isfinite(body_bottom) &&
                     body_bottom >= 0,
                 "CarShape: ground, cabin_offset, body_bottom must be finite (body_bottom >= 0)");
    DINEMO_CHECK(wheelbase_fraction > 0.2 && wheelbase_fraction < 0.9,
                 "CarShape: wheelbase_fraction must be in (0.2, 0.9)");
    DINEMO_CHECK(cabin_length_fraction > 0.2 && cabin_length_fraction < 1.0,
                 "CarShape: cabin_length_fraction must be in (0.2, 1)");
    const double cabin_len = cabin_length_fraction * length;
    DINEMO_CHECK(windshield_slope >= 0 && rear_slope >= 0 &&
                     windshield_slope + rear_slope < 0.9 * cabin_len,
                 "CarShape: the roof must keep a positive length");
    DINEMO_CHECK(std::abs(cabin_offset) + 0.5 * cabin_len <= 0.5 * length,
                 "CarShape: the cabin must stay on the body");
    DINEMO_CHECK(cabin_width_fraction > 0 && cabin_width_fraction <= 1 && roof_width_fraction > 0 &&
                     roof_width_fraction <= cabin_width_fraction,
                 "CarShape: need 0 < roof_width_fraction <= cabin_width_fraction <= 1");
    DINEMO_CHECK(2 * light_width + plate_width < width && light_height < body_height &&
                     plate_height < body_height,
                 "CarShape: lights and plate must fit on the body's front face");
  }
};

/// Per-instance variation: each CarShape field is the reference value times U[1 − j, 1 + j]
/// with j = `variation` (cabin offset: plus U[−j, j]·0.1). Retries until the shape passes Check().
[[nodiscard]] inline CarShape SampleCarShape(Rng& rng, double variation = 0.12) {
  DINEMO_CHECK(std::isfinite(variation) && variation >= 0 && variation <= 0.4,
               "SampleCarShape: variation must be in [0, 0.4], got ", variation);
  for (int attempt = 0; attempt < 100; ++attempt) {
    CarShape s;
    const auto j = [&](double& x) { x *= rng.Uniform(1.0 - variation, 1.0 + variation); };
    j(s.length); j(s.width); j(s.wheel_radius); j(s.wheel_width); j(s.wheelbase_fraction);
    j(s.body_bottom); j(s.body_height); j(s.cabin_height); j(s.cabin_length_fraction);
    j(s.windshield_slope); j(s.rear_slope); j(s.roof_width_fraction);
    j(s.light_width); j(s.light_height); j(s.plate_width); j(s.plate_height);
    s.cabin_offset += 0.1 * rng.Uniform(-variation, variation);
    s.roof_width_fraction = std::min(s.roof_width_fraction, s.cabin_width_fraction);
    try {
      s.Check();
      return s;
    } catch (const Error&) {
    }
  }
  Fail("SampleCarShape: no valid shape in 100 draws (variation ", variation, ")");
}

/// A coloured triangle mesh with a part label per face and 3-D keypoints.
struct CarModel {
  TriangleMesh<double> mesh;
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> colours;  ///< N×3, linear RGB in [0, 1]
  std::vector<CarPart> face_part;                                    ///< F
  std::array<Eigen::Vector3d, 12> keypoints;  ///< order of kCarKeypointNames, on the surface
};

namespace detail {
struct CarBuilder : PartMeshBuilder<CarPart> {
  double length = 1;

  CarBuilder() {
    colour = [this](CarPart p, const Eigen::Vector3d& x) {
      Eigen::Vector3f c = CarPartColour(p);
      // Front-to-back gradient on the painted parts (front lighter), independent of x.
      if (p == CarPart::kBody || p == CarPart::kRoof) c *= static_cast<float>(1.0 - 0.25 * (x.y() / length));
      return c;
    };
  }
  /// Wheel: cylinder along x from x0 to x1 (x1 is the outer side), centre (y, z), radius r.
  /// Returns the outer cap's centre.
  Eigen::Vector3d Wheel(double x0, double x1, double y, double z, double r, int segments) {
    const Eigen::Vector3d inside(0.5 * (x0 + x1), y, z);
    const auto ring = [&](double x, int k) {
      const double a = 2.0 * std::numbers::pi * k / segments;
      return Eigen::Vector3d(x, y + r * std::cos(a), z + r * std::sin(a));
    };
    for (int k = 0; k < segments; ++k)
      Quad({ring(x0, k), ring(x1, k), ring(x1, k + 1), ring(x0, k + 1)}, inside, CarPart::kTire);
    const Eigen::Vector3d outer(x1, y, z), inner(x0, y, z);
    for (const auto& [x, centre, p] : {std::tuple{x1, outer, CarPart::kHub}, std::tuple{x0, inner, CarPart::kTire}}) {
      const std::int32_t c = Vertex(centre, p);
      std::vector<std::int32_t> rim;
      // The hub's rim keeps the tyre colour: a dark ring around a light hub.
      for (int k = 0; k < segments; ++k) rim.push_back(Vertex(ring(x, k), CarPart::kTire));
      for (int k = 0; k < segments; ++k)
        Tri(c, rim[static_cast<std::size_t>(k)], rim[static_cast<std::size_t>((k + 1) % segments)], inside, p);
    }
    return outer;
  }
};
/// A point of a face moved from a corner towards the face's centre by `t` (keeps keypoints off
/// silhouette edges, where a depth test is ambiguous).
inline Eigen::Vector3d Inset(const Eigen::Vector3d& corner, const Eigen::Vector3d& face_centre, double t) {
  return corner + t * (face_centre - corner);
}
}  // namespace detail

/// Builds the car. `wheel_segments` is the number of sides of each wheel cylinder.
[[nodiscard]] inline CarModel BuildCar(const CarShape& s, int wheel_segments = 16) {
  s.Check();
  DINEMO_CHECK(wheel_segments >= 6 && wheel_segments <= 256, "BuildCar: wheel_segments must be in 6..256");
  detail::CarBuilder b;
  b.length = s.length;
  using V = Eigen::Vector3d;
  using P = CarPart;
  const double hl = 0.5 * s.length, hw = 0.5 * s.width;
  const double zb = s.ground + s.body_bottom, zt = zb + s.body_height, zr = zt + s.cabin_height;
  CarModel car;
  // Body.
  b.Box(V(-hw, -hl, zb), V(hw, hl, zt), {P::kBody, P::kBody, P::kBody, P::kBody, P::kUnderside, P::kBody});
  // Cabin: a frustum whose roof is narrower and shorter than its base.
  const double cl = 0.5 * s.cabin_length_fraction * s.length, cy = s.cabin_offset;
  const double cw = s.cabin_width_fraction * hw, rw = s.roof_width_fraction * hw;
  const double y0 = cy - cl, y1 = cy + cl, ry0 = y0 + s.windshield_slope, ry1 = y1 - s.rear_slope;
  std::array<V, 8> cab;
  for (int i = 0; i < 8; ++i) {
    const bool top = i & 4;
    const double x = (top ? rw : cw) * ((i & 1) ? 1 : -1);
    const double y = (i & 2) ? (top ? ry1 : y1) : (top ? ry0 : y0);
    cab[static_cast<std::size_t>(i)] = V(x, y, top ? zr : zt);
  }
  b.Hexa(cab, {P::kSideWindow, P::kSideWindow, P::kWindshield, P::kRearWindow, P::kUnderside, P::kRoof});
  // Paired parts, built once per side with x ↦ sx x (exact mirror images).
  const double axle = 0.5 * s.wheelbase_fraction * s.length, wz = s.ground + s.wheel_radius;
  const double eps = 0.004;  // how far lights and plates stand out of the body
  std::array<V, 4> wheels;
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1.0 : -1.0;  // side 0 = left (+x)
    // Wheels stick out of the body by a fifth of their width.
    const double xo = sx * (hw + 0.2 * s.wheel_width), xi = sx * (hw - 0.8 * s.wheel_width);
    wheels[static_cast<std::size_t>(2 * side + 0)] = b.Wheel(xi, xo, -axle, wz, s.wheel_radius, wheel_segments);
    wheels[static_cast<std::size_t>(2 * side + 1)] = b.Wheel(xi, xo, axle, wz, s.wheel_radius, wheel_segments);
    const double lx0 = sx * (hw - 0.02), lx1 = sx * (hw - 0.02 - s.light_width);
    const double lz1 = zt - 0.015, lz0 = lz1 - s.light_height;
    b.Box(V(std::min(lx0, lx1), -hl - eps, lz0), V(std::max(lx0, lx1), -hl + eps, lz1),
          {P::kHeadlight, P::kHeadlight, P::kHeadlight, P::kHeadlight, P::kHeadlight, P::kHeadlight});
    b.Box(V(std::min(lx0, lx1), hl - eps, lz0), V(std::max(lx0, lx1), hl + eps, lz1),
          {P::kTaillight, P::kTaillight, P::kTaillight, P::kTaillight, P::kTaillight, P::kTaillight});
    const double lxc = 0.5 * (lx0 + lx1), lzc = 0.5 * (lz0 + lz1);
    car.keypoints[static_cast<std::size_t>(8 + side)] = V(lxc, -hl - eps, lzc);  // *_front_light
    // Keypoints on the cabin and the body, inset from their corners.
    const V ws_centre = 0.25 * (cab[0] + cab[1] + cab[4] + cab[5]);
    const V rw_centre = 0.25 * (cab[2] + cab[3] + cab[6] + cab[7]);
    car.keypoints[static_cast<std::size_t>(4 + side)] = detail::Inset(V(sx * rw, ry0, zr), ws_centre, 0.08);
    car.keypoints[static_cast<std::size_t>(6 + side)] = detail::Inset(V(sx * rw, ry1, zr), rw_centre, 0.08);
    const V back_centre(0, hl, 0.5 * (zb + zt));
    car.keypoints[static_cast<std::size_t>(10 + side)] = detail::Inset(V(sx * hw, hl, zt), back_centre, 0.06);
  }
  const double pz1 = zt - 0.02 - s.light_height - 0.01, pz0 = pz1 - s.plate_height;
  const double pw = 0.5 * s.plate_width;
  b.Box(V(-pw, -hl - eps, pz0), V(pw, -hl + eps, pz1),
        {P::kFrontPlate, P::kFrontPlate, P::kFrontPlate, P::kFrontPlate, P::kFrontPlate, P::kFrontPlate});
  b.Box(V(-pw, hl - eps, pz0), V(pw, hl + eps, pz1),
        {P::kBackPlate, P::kBackPlate, P::kBackPlate, P::kBackPlate, P::kBackPlate, P::kBackPlate});
  // Wheels: left front, left back, right front, right back (front is −y).
  car.keypoints[0] = wheels[0];
  car.keypoints[1] = wheels[1];
  car.keypoints[2] = wheels[2];
  car.keypoints[3] = wheels[3];

  b.Finish(car.mesh, car.colours);
  car.face_part = std::move(b.part);
  return car;
}

}  // namespace dinemo::synth
