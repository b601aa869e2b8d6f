#pragma once
/// \file
/// Pose initialisation: a grid of PASCAL3D+ viewpoints (NeMo's 144 by default), each rasterised and
/// scored with the likelihood; the best k are kept.

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/likelihood/options.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/likelihood/vmf.hpp"

namespace dinemo {

/// The hypotheses: `num_azimuths` azimuths in [0, 2π) (endpoint excluded) × elevations × thetas,
/// all at `distance`. Defaults are NeMo's 12 × {−30, 0, 30, 60}° × {−30, 0, 30}° at distance 5.
/// The grid, azimuth slowest, theta fastest.
[[nodiscard]] inline std::vector<Pascal3DViewpointd> ViewpointGrid(const ViewpointGridOptions& o) {
  o.Check();
  constexpr double kDeg = std::numbers::pi / 180.0;
  std::vector<Pascal3DViewpointd> grid;
  grid.reserve(o.Size());
  for (int a = 0; a < o.num_azimuths; ++a)
    for (double e : o.elevations_deg)
      for (double t : o.thetas_deg)
        grid.push_back({2.0 * std::numbers::pi * a / o.num_azimuths, e * kDeg, t * kDeg, o.distance});
  return grid;
}

struct ScoredViewpoint {
  Pascal3DViewpointd viewpoint;
  double loss = 0.0;  ///< likelihood loss (lower is better)
};

/// Scores every hypothesis and keeps the `k` lowest losses, best first, in `best` (resized).
/// `rasterize(const Rigid3d& T_cam_obj, Raster& out)` fills `raster` (a reused workspace) at the
/// image's size. Stable: ties keep grid order.
template <int Dim, typename Raster, typename RasterizeFn>
void ScoreViewpoints(const LikelihoodImage& image, const NeuralMesh<float, Dim>& nmesh,
                     const std::vector<Pascal3DViewpointd>& grid, std::size_t k,
                     RasterizeFn&& rasterize, Raster& raster, std::vector<ScoredViewpoint>& best) {
  DINEMO_CHECK(k > 0, "ScoreViewpoints: k must be > 0");
  best.clear();
  best.reserve(k + 1);
  for (const auto& vp : grid) {
    rasterize(ViewpointToPose(vp), raster);
    const double loss = EvaluateLoss<Dim>(image, raster, nmesh);
    if (best.size() < k || loss < best.back().loss) {
      ScoredViewpoint s{vp, std::isfinite(loss) ? loss : 1e300};
      auto it = std::upper_bound(best.begin(), best.end(), s,
                                 [](const auto& a, const auto& b) { return a.loss < b.loss; });
      best.insert(it, s);
      if (best.size() > k) best.pop_back();
    }
  }
}

}  // namespace dinemo
