#pragma once
/// \file
/// SynthChairs geometry: a procedural chair of boxes (seat, four legs, a back that is a solid
/// panel or an open frame of two posts and rails, optional arms), a category whose shape and
/// topology differ from the car's (thin parts, holes), with per-vertex part colours and the ten
/// PASCAL3D+ chair keypoints as 3-D surface points.
///
/// CAD frame as the car's (docs/conventions.md): x = width, y = depth with the front (the
/// sitter's side) at −y, z = up, the legs standing on z = ground. The chair's left is +x. Every
/// part is left/right symmetric, so appearance alone cannot tell left from right; the back
/// tells the front from the back.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/synth/part_mesh.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

/// PASCAL3D+ chair keypoint names, in this order everywhere. "upper" seat corners are at the
/// back (under the backrest), "lower" ones at the front; leg keypoints are the feet, "upper" the
/// back legs'.
inline constexpr std::array<std::string_view, 10> kChairKeypointNames = {
    "back_upper_left", "back_upper_right", "seat_upper_left", "seat_upper_right", "seat_lower_left",
    "seat_lower_right", "leg_upper_left",  "leg_upper_right", "leg_lower_left",   "leg_lower_right"};

enum class ChairPart : std::uint8_t { kSeat, kSeatEdge, kLeg, kBackPanel, kBackFrame, kArm, kUnderside };
inline constexpr int kNumChairParts = 7;

/// The fixed colour of a part kind (linear RGB in [0, 1]): a wooden frame with a blue fabric seat
/// and back.
[[nodiscard]] inline Eigen::Vector3f ChairPartColour(ChairPart p) {
  switch (p) {
    case ChairPart::kSeat: return {0.10f, 0.20f, 0.55f};
    case ChairPart::kSeatEdge: return {0.30f, 0.16f, 0.07f};
    case ChairPart::kLeg: return {0.22f, 0.11f, 0.05f};
    case ChairPart::kBackPanel: return {0.12f, 0.24f, 0.60f};
    case ChairPart::kBackFrame: return {0.26f, 0.13f, 0.06f};
    case ChairPart::kArm: return {0.34f, 0.18f, 0.08f};
    case ChairPart::kUnderside: return {0.08f, 0.06f, 0.05f};
  }
  Fail("ChairPartColour: invalid part");
}

/// Proportions of one chair (CAD units, about the size of NeMo's chair cuboid).
struct ChairShape {
  double width = 0.42;          ///< seat width along x
  double depth = 0.40;          ///< seat depth along y
  double ground = -0.40;        ///< z of the feet
  double seat_height = 0.40;    ///< seat bottom above ground
  double seat_thickness = 0.05;
  double leg_thickness = 0.04;
  double back_height = 0.42;    ///< above the seat top
  double back_thickness = 0.035;
  double back_tilt = 0.05;      ///< how far the back's top leans backwards (+y)
  bool open_back = false;       ///< two posts and two rails instead of a panel
  bool arms = false;
  double arm_height = 0.20;     ///< above the seat top

  void Check() const {
    const auto pos = [](double x) { return std::isfinite(x) && x > 0; };
    DINEMO_CHECK(pos(width) && pos(depth) && pos(seat_height) && pos(seat_thickness) && pos(leg_thickness) &&
                     pos(back_height) && pos(back_thickness) && pos(arm_height) && std::isfinite(ground) &&
                     std::isfinite(back_tilt) && back_tilt >= 0,
                 "ChairShape: sizes must be finite and positive");
    DINEMO_CHECK(4 * leg_thickness < width && 4 * leg_thickness < depth && back_thickness < 0.5 * depth,
                 "ChairShape: legs and back must fit the seat");
    DINEMO_CHECK(arm_height < back_height, "ChairShape: the arms must be lower than the back");
    DINEMO_CHECK(back_thickness >= 0.03, "ChairShape: back_thickness must be >= 0.03 (twice the keypoint depth "
                 "tolerance of DefaultChairSceneOptions), got ", back_thickness);
  }
};

/// A coloured chair with a part label per face and its ten keypoints.
struct ChairModel {
  TriangleMesh<double> mesh;
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> colours;  ///< N×3, linear RGB in [0, 1]
  std::vector<ChairPart> face_part;                                  ///< F
  std::array<Eigen::Vector3d, 10> keypoints;  ///< order of kChairKeypointNames, on the surface
};

/// Per-instance variation: each size times U[1 − j, 1 + j] (j = `variation`), the back open
/// with probability 1/2 and arms with probability 1/3. Retries until the shape passes Check().
[[nodiscard]] inline ChairShape SampleChairShape(Rng& rng, double variation = 0.12) {
  DINEMO_CHECK(std::isfinite(variation) && variation >= 0 && variation <= 0.4,
               "SampleChairShape: variation must be in [0, 0.4], got ", variation);
  for (int attempt = 0; attempt < 100; ++attempt) {
    ChairShape s;
    const auto j = [&](double& x) { x *= rng.Uniform(1.0 - variation, 1.0 + variation); };
    j(s.width); j(s.depth); j(s.seat_height); j(s.seat_thickness); j(s.leg_thickness);
    j(s.back_height); j(s.back_thickness); j(s.back_tilt); j(s.arm_height);
    s.open_back = rng.Uniform() < 0.5;
    s.arms = rng.Uniform() < 1.0 / 3.0;
    try {
      s.Check();
      return s;
    } catch (const Error&) {
    }
  }
  Fail("SampleChairShape: no valid shape in 100 draws (variation ", variation, ")");
}

/// Reference chairs that stand in for a category's CAD models: the default shape with a solid
/// back, one with an open back, one with arms.
[[nodiscard]] inline std::vector<ChairShape> ReferenceChairShapes() {
  ChairShape solid, open, arms;
  open.open_back = true;
  open.width = 0.40;
  arms.arms = true;
  arms.width = 0.46;
  arms.back_height = 0.38;
  return {solid, open, arms};
}

/// Builds the chair.
[[nodiscard]] inline ChairModel BuildChair(const ChairShape& s) {
  s.Check();
  using V = Eigen::Vector3d;
  using P = ChairPart;
  PartMeshBuilder<ChairPart> b;
  b.colour = [](ChairPart p, const V&) { return ChairPartColour(p); };
  const double hw = 0.5 * s.width, hd = 0.5 * s.depth, lt = s.leg_thickness;
  const double z0 = s.ground, zs = z0 + s.seat_height, zt = zs + s.seat_thickness;
  ChairModel chair;
  // Seat: fabric on top, wooden edges, dark underside.
  b.Box(V(-hw, -hd, zs), V(hw, hd, zt), {P::kSeatEdge, P::kSeatEdge, P::kSeatEdge, P::kSeatEdge, P::kUnderside, P::kSeat});
  // Back: a panel, or two posts with a top and a middle rail, leaning back by back_tilt.
  const double yb1 = hd, yb0 = hd - s.back_thickness, zb = zt + s.back_height, tilt = s.back_tilt;
  const auto leaning_box = [&](double x0, double x1, double za, double zc, P p) {
    std::array<V, 8> c;
    for (int i = 0; i < 8; ++i) {
      const double z = (i & 4) ? zc : za;
      const double dy = tilt * (z - zt) / s.back_height;
      c[static_cast<std::size_t>(i)] = V((i & 1) ? x1 : x0, ((i & 2) ? yb1 : yb0) + dy, z);
    }
    b.Hexa(c, {p, p, p, p, p, p});
  };
  if (s.open_back) {
    const double post = 1.2 * lt, rail = 0.18 * s.back_height;
    leaning_box(-hw, -hw + post, zt, zb, P::kBackFrame);
    leaning_box(hw - post, hw, zt, zb, P::kBackFrame);
    leaning_box(-hw + post, hw - post, zb - rail, zb, P::kBackPanel);
    leaning_box(-hw + post, hw - post, zt + 0.45 * s.back_height, zt + 0.45 * s.back_height + 0.6 * rail,
                P::kBackFrame);
  } else {
    leaning_box(-hw, hw, zt, zb, P::kBackPanel);
  }
  // Legs at the corners (front at −y).
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1.0 : -1.0;  // side 0 = left (+x)
    const double xa = sx > 0 ? hw - lt : -hw, xb = sx > 0 ? hw : -hw + lt;
    b.Box(V(xa, -hd, z0), V(xb, -hd + lt, zs), P::kLeg);  // front leg
    b.Box(V(xa, hd - lt, z0), V(xb, hd, zs), P::kLeg);    // back leg
    if (s.arms) {
      const double za = zt + s.arm_height;
      b.Box(V(xa, -hd + 2 * lt, zt), V(xb, -hd + 3 * lt, za), P::kArm);                        // arm post
      b.Box(V(sx > 0 ? hw - 1.5 * lt : -hw - 0.5 * lt, -hd + lt, za), V(sx > 0 ? hw + 0.5 * lt : -hw + 1.5 * lt, hd, za + lt),
            P::kArm);                                                                           // arm rest
    }
    const auto k = static_cast<std::size_t>(side);
    // Keypoints inset from the corners, on faces a camera sees: the back's top edge (front face),
    // the seat's top corners, the feet (outer faces).
    const double inset = 0.6 * lt;
    chair.keypoints[0 + k] = V(sx * (hw - inset), yb0 + tilt * (zb - inset - zt) / s.back_height, zb - inset);
    chair.keypoints[2 + k] = V(sx * (hw - inset), yb0 - inset, zt);
    chair.keypoints[4 + k] = V(sx * (hw - inset), -hd + inset, zt);
    chair.keypoints[6 + k] = V(sx * (hw - 0.5 * lt), hd, z0 + inset);
    chair.keypoints[8 + k] = V(sx * (hw - 0.5 * lt), -hd, z0 + inset);
  }
  b.Finish(chair.mesh, chair.colours);
  chair.face_part = std::move(b.part);
  return chair;
}

/// Paints `chair` with a random colour per part kind and a stripe texture on the fabric
/// (RecolourParts). Deterministic in `rng`.
inline void RecolourChair(ChairModel& chair, Rng& rng) {
  RecolourParts<ChairPart>(chair.mesh, chair.face_part, kNumChairParts,
                           [](ChairPart p) { return p == ChairPart::kSeat || p == ChairPart::kBackPanel; },
                           chair.colours, rng);
}

}  // namespace dinemo::synth
