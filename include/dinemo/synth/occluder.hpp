#pragma once
/// \file
/// Image-space occluders that cover a prescribed fraction of an object, OccludedPASCAL3D+ style.
///
/// Levels (docs/method.md §6): L0 none, L1 20–40 %, L2 40–60 %, L3 60–80 % of the object's pixels.
/// Occluders are 1..max_shapes ellipses and rotated rectangles centred on random object pixels.
/// Their common size factor s is found by bisection so that the covered fraction hits a target
/// drawn uniformly from the level's range (shrunk by `margin`); growing every shape about its own
/// centre makes the covered set monotone in s, so the bisection is well posed. The result is always
/// inside the level's closed range or Generate throws (an object of very few pixels may not allow
/// it).

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

/// Occlusion levels of OccludedPASCAL3D+.
enum class OcclusionLevel : int { kL0 = 0, kL1 = 1, kL2 = 2, kL3 = 3 };

/// The foreground-occlusion range of a level: L0 [0, 0], L1 [0.2, 0.4], L2 [0.4, 0.6], L3 [0.6, 0.8].
[[nodiscard]] inline std::array<double, 2> LevelRange(OcclusionLevel level) {
  switch (level) {
    case OcclusionLevel::kL0: return {0.0, 0.0};
    case OcclusionLevel::kL1: return {0.2, 0.4};
    case OcclusionLevel::kL2: return {0.4, 0.6};
    case OcclusionLevel::kL3: return {0.6, 0.8};
  }
  Fail("LevelRange: invalid occlusion level ", static_cast<int>(level));
}

/// "L0".."L3" (also "0".."3", case-insensitive L) → level; dinemo::Error naming `source` otherwise.
[[nodiscard]] inline OcclusionLevel ParseOcclusionLevel(std::string_view text,
                                                        std::string_view source = "level") {
  std::string_view t = text;
  if (!t.empty() && (t.front() == 'L' || t.front() == 'l')) t.remove_prefix(1);
  if (t.size() == 1 && t[0] >= '0' && t[0] <= '3') return static_cast<OcclusionLevel>(t[0] - '0');
  Fail(source, ": occlusion level must be L0, L1, L2 or L3, got '", text, "'");
}

[[nodiscard]] inline std::string LevelName(OcclusionLevel level) {
  // Built char by char: GCC 12 warns falsely (-Wrestrict) about "L" + std::string.
  std::string s(2, 'L');
  s[1] = static_cast<char>('0' + static_cast<int>(level));
  return s;
}

struct OccluderOptions {
  int max_shapes = 3;          ///< 1..max_shapes occluders per image
  double margin = 0.03;        ///< target drawn from [lo + margin, hi − margin]
  double min_aspect = 0.3;     ///< shape semi-axis ratio drawn from [min_aspect, 1]
  int max_attempts = 16;       ///< fresh shape sets tried before giving up

  void Check() const {
    DINEMO_CHECK(max_shapes >= 1 && max_shapes <= 64, "OccluderOptions: max_shapes must be in 1..64, got ",
                 max_shapes);
    DINEMO_CHECK(std::isfinite(margin) && margin >= 0 && margin < 0.1,
                 "OccluderOptions: margin must be in [0, 0.1), got ", margin);
    DINEMO_CHECK(std::isfinite(min_aspect) && min_aspect > 0 && min_aspect <= 1,
                 "OccluderOptions: min_aspect must be in (0, 1], got ", min_aspect);
    DINEMO_CHECK(max_attempts >= 1, "OccluderOptions: max_attempts must be >= 1");
  }
};

/// One occluder shape in continuous pixel coordinates (pixel centres at +0.5).
struct OccluderShape {
  bool ellipse = true;          ///< false: rotated rectangle
  Eigen::Vector2d centre{0, 0}; ///< (u, v)
  double semi_u = 1, semi_v = 1;///< semi-axes before scaling, along the rotated axes
  double angle = 0;             ///< rotation, radians
  double scale = 1;             ///< common size factor (found by bisection)
  double cos_angle = 1, sin_angle = 0;  ///< cos, sin of `angle` (SetAngle keeps them in step)

  void SetAngle(double a) {
    angle = a;
    cos_angle = std::cos(a);
    sin_angle = std::sin(a);
  }

  /// Whether the pixel centre (u, v) is inside the scaled shape.
  [[nodiscard]] bool Contains(double u, double v) const {
    const double c = cos_angle, s = sin_angle;
    const double du = u - centre.x(), dv = v - centre.y();
    const double x = (c * du + s * dv) / (scale * semi_u);
    const double y = (-s * du + c * dv) / (scale * semi_v);
    return ellipse ? x * x + y * y <= 1.0 : std::abs(x) <= 1.0 && std::abs(y) <= 1.0;
  }
};

/// Occluders of one image: per-pixel label (H·W, −1 free, k = first shape covering the pixel) and
/// the fraction of object pixels they cover.
struct Occlusion {
  int width = 0, height = 0;
  std::vector<OccluderShape> shapes;
  std::vector<std::int16_t> label;  ///< H·W, row-major
  double fraction = 0.0;            ///< covered object pixels / object pixels
  std::size_t object_pixels = 0;

  [[nodiscard]] bool Occluded(std::size_t pixel) const { return !label.empty() && label[pixel] >= 0; }
};

namespace detail {
inline void RasterizeOccluders(Occlusion& occ) {
  occ.label.assign(static_cast<std::size_t>(occ.width) * occ.height, std::int16_t(-1));
  for (int r = 0; r < occ.height; ++r) {
    for (int c = 0; c < occ.width; ++c) {
      for (std::size_t k = 0; k < occ.shapes.size(); ++k) {
        if (occ.shapes[k].Contains(c + 0.5, r + 0.5)) {
          occ.label[static_cast<std::size_t>(r) * occ.width + c] = static_cast<std::int16_t>(k);
          break;
        }
      }
    }
  }
}
inline double CoveredFraction(const Occlusion& occ, const std::vector<std::uint8_t>& object_mask) {
  std::size_t covered = 0;
  for (std::size_t p = 0; p < object_mask.size(); ++p) covered += (object_mask[p] && occ.label[p] >= 0);
  return occ.object_pixels ? static_cast<double>(covered) / static_cast<double>(occ.object_pixels) : 0.0;
}
}  // namespace detail

/// Occluders for an object mask (H·W, nonzero = object) at `level`. L0 gives no shapes and an
/// all-free label. Throws when the mask is empty (for L1–L3) or the level cannot be reached.
[[nodiscard]] inline Occlusion GenerateOcclusion(const std::vector<std::uint8_t>& object_mask,
                                                 int width, int height, OcclusionLevel level,
                                                 const OccluderOptions& options, Rng& rng) {
  options.Check();
  DINEMO_CHECK(width > 0 && height > 0 &&
                   object_mask.size() == static_cast<std::size_t>(width) * height,
               "GenerateOcclusion: mask has ", object_mask.size(), " values for ", width, "x", height);
  Occlusion occ;
  occ.width = width;
  occ.height = height;
  std::vector<std::size_t> object_pixels;
  int r0 = height, r1 = -1, c0 = width, c1 = -1;
  for (std::size_t p = 0; p < object_mask.size(); ++p) {
    if (!object_mask[p]) continue;
    object_pixels.push_back(p);
    const int r = static_cast<int>(p / width), c = static_cast<int>(p % width);
    r0 = std::min(r0, r); r1 = std::max(r1, r); c0 = std::min(c0, c); c1 = std::max(c1, c);
  }
  occ.object_pixels = object_pixels.size();
  if (level == OcclusionLevel::kL0) {
    occ.label.assign(object_mask.size(), std::int16_t(-1));
    return occ;
  }
  DINEMO_CHECK(!object_pixels.empty(), "GenerateOcclusion: the object covers no pixel, cannot occlude it at ",
               LevelName(level));
  const auto [lo, hi] = LevelRange(level);
  const double box_w = c1 - c0 + 1, box_h = r1 - r0 + 1;
  for (int attempt = 0; attempt < options.max_attempts; ++attempt) {
    const double target = rng.Uniform(lo + options.margin, hi - options.margin);
    const int n = 1 + static_cast<int>(rng.UniformInt(static_cast<std::uint32_t>(options.max_shapes)));
    occ.shapes.assign(static_cast<std::size_t>(n), {});
    for (auto& s : occ.shapes) {
      s.ellipse = rng.Bernoulli(0.5);
      const std::size_t p = object_pixels[rng.UniformInt(static_cast<std::uint32_t>(object_pixels.size()))];
      s.centre = {static_cast<double>(p % width) + rng.Uniform(), static_cast<double>(p / width) + rng.Uniform()};
      const double size = 0.5 * std::max(box_w, box_h) * rng.Uniform(0.3, 1.0);
      const double aspect = rng.Uniform(options.min_aspect, 1.0);
      const double minor = size * aspect;
      const bool swap = rng.Bernoulli(0.5);
      s.semi_u = std::max(0.5, swap ? minor : size);
      s.semi_v = std::max(0.5, swap ? size : minor);
      s.SetAngle(rng.Uniform(0.0, std::numbers::pi));
    }
    // Bisection on the common scale (large enough covers the whole image). Only object pixels
    // matter for the fraction, so the full label image is drawn once, at the end.
    const auto covered_fraction = [&] {
      std::size_t covered = 0;
      for (std::size_t p : object_pixels) {
        const double u = static_cast<double>(p % static_cast<std::size_t>(width)) + 0.5;
        const double v = static_cast<double>(p / static_cast<std::size_t>(width)) + 0.5;
        covered += std::any_of(occ.shapes.begin(), occ.shapes.end(), [&](const auto& s) { return s.Contains(u, v); });
      }
      return static_cast<double>(covered) / static_cast<double>(object_pixels.size());
    };
    double s_lo = 0.0, s_hi = 4.0 * (width + height);
    double best_scale = -1, best_err = 1e9;
    for (int it = 0; it < 40; ++it) {
      const double mid = 0.5 * (s_lo + s_hi);
      for (auto& s : occ.shapes) s.scale = mid;
      const double f = covered_fraction();
      if (f >= lo && f <= hi && std::abs(f - target) < best_err) {
        best_err = std::abs(f - target);
        best_scale = mid;
      }
      (f < target ? s_lo : s_hi) = mid;
    }
    if (best_scale > 0) {
      for (auto& s : occ.shapes) s.scale = best_scale;
      detail::RasterizeOccluders(occ);
      occ.fraction = detail::CoveredFraction(occ, object_mask);
      return occ;
    }
  }
  Fail("GenerateOcclusion: could not cover ", lo * 100, "–", hi * 100, "% of an object of ",
       object_pixels.size(), " pixels in ", options.max_attempts, " attempts");
}

}  // namespace dinemo::synth
