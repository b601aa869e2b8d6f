#pragma once
/// \file
/// A PASCAL3D+-like distribution of car viewpoints for the simulators.
///
/// PASCAL3D+ car photos are taken from street level: every azimuth occurs, elevations cluster
/// between slightly below the car and a few tens of degrees above it, the in-plane angle is small
/// and NeMo's crops bring every object to distance 5. The defaults follow that picture:
///   azimuth   ~ U[0, 2π)
///   elevation ~ U[−10°, 40°] with probability 1 − wide_elevation_prob, else U[−30°, 60°]
///               (the range of NeMo's initialisation grid, so the tails are still reachable)
///   theta     ~ N(0, 4°) truncated to ±15°
///   distance  ~ 5 · U[1 − 0.1, 1 + 0.1]

#include <cmath>
#include <numbers>

#include "dinemo/core/error.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

struct PoseDistributionOptions {
  double elevation_min_deg = -10.0;
  double elevation_max_deg = 40.0;
  double wide_elevation_prob = 0.1;      ///< probability of the wide elevation range
  double wide_elevation_min_deg = -30.0;
  double wide_elevation_max_deg = 60.0;
  double theta_sd_deg = 4.0;
  double theta_max_deg = 15.0;           ///< |theta| bound of the truncated normal
  double distance = 5.0;                 ///< CAD units
  double distance_jitter = 0.1;          ///< relative half-width of the uniform distance factor

  void Check() const {
    const auto in = [](double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; };
    DINEMO_CHECK(in(elevation_min_deg, -90, 90) && in(elevation_max_deg, -90, 90) &&
                     elevation_min_deg <= elevation_max_deg,
                 "PoseDistributionOptions: elevation range [", elevation_min_deg, ", ",
                 elevation_max_deg, "] deg must be ordered and inside [-90, 90]");
    DINEMO_CHECK(in(wide_elevation_min_deg, -90, 90) && in(wide_elevation_max_deg, -90, 90) &&
                     wide_elevation_min_deg <= wide_elevation_max_deg,
                 "PoseDistributionOptions: wide elevation range must be ordered and inside [-90, 90]");
    DINEMO_CHECK(in(wide_elevation_prob, 0, 1),
                 "PoseDistributionOptions: wide_elevation_prob must be in [0, 1], got ",
                 wide_elevation_prob);
    DINEMO_CHECK(in(theta_sd_deg, 0, 180) && in(theta_max_deg, 0, 180),
                 "PoseDistributionOptions: theta_sd_deg and theta_max_deg must be in [0, 180]");
    DINEMO_CHECK(std::isfinite(distance) && distance > 0,
                 "PoseDistributionOptions: distance must be > 0, got ", distance);
    DINEMO_CHECK(in(distance_jitter, 0, 0.9),
                 "PoseDistributionOptions: distance_jitter must be in [0, 0.9], got ",
                 distance_jitter);
  }
};

/// One viewpoint from the distribution (radians, CAD units).
[[nodiscard]] inline Pascal3DViewpointd SampleViewpoint(const PoseDistributionOptions& o, Rng& rng) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  Pascal3DViewpointd vp;
  vp.azimuth = rng.Uniform(0.0, 2.0 * std::numbers::pi);
  const bool wide = rng.Bernoulli(o.wide_elevation_prob);
  vp.elevation = kDeg * (wide ? rng.Uniform(o.wide_elevation_min_deg, o.wide_elevation_max_deg)
                              : rng.Uniform(o.elevation_min_deg, o.elevation_max_deg));
  vp.theta = kDeg * rng.TruncatedNormal(0.0, o.theta_sd_deg, -o.theta_max_deg, o.theta_max_deg);
  vp.distance = o.distance * rng.Uniform(1.0 - o.distance_jitter, 1.0 + o.distance_jitter);
  return vp;
}

}  // namespace dinemo::synth
