#pragma once
/// \file
/// The likelihood's and the viewpoint grid's options (vmf.hpp, init_grid.hpp), apart from the
/// code, so that configuring an estimator costs a consumer nothing but these few lines.

#include <cmath>
#include <cstddef>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo {

enum class LikelihoodVariant {
  kNemo,    ///< per-pixel one-hot Z, clutter from the normalised mean background feature
  kDinemo,  ///< Z fixed from a mask, clutter max over the background bank
};

struct LikelihoodOptions {
  LikelihoodVariant variant = LikelihoodVariant::kDinemo;
  double kappa = 1.0;  ///< vMF concentration (scales the kDinemo loss; the minimiser is unchanged)

  void Check(std::string_view source = "LikelihoodOptions") const {
    DINEMO_CHECK(std::isfinite(kappa) && kappa > 0, source, ".kappa must be finite and > 0, got ",
                 kappa);
  }
};

struct ViewpointGridOptions {
  int num_azimuths = 12;
  std::vector<double> elevations_deg{-30.0, 0.0, 30.0, 60.0};
  std::vector<double> thetas_deg{-30.0, 0.0, 30.0};
  double distance = 5.0;

  void Check(std::string_view source = "ViewpointGridOptions") const {
    DINEMO_CHECK(num_azimuths > 0, source, ".num_azimuths must be > 0, got ", num_azimuths);
    DINEMO_CHECK(!elevations_deg.empty() && !thetas_deg.empty(), source,
                 ": elevations_deg and thetas_deg must not be empty");
    for (double e : elevations_deg)
      DINEMO_CHECK(std::isfinite(e) && std::abs(e) <= 90.0, source,
                   ".elevations_deg must lie in [−90, 90], got ", e);
    for (double t : thetas_deg)
      DINEMO_CHECK(std::isfinite(t), source, ".thetas_deg must be finite");
    DINEMO_CHECK(std::isfinite(distance) && distance > 0, source,
                 ".distance must be finite and > 0, got ", distance);
  }
  [[nodiscard]] std::size_t Size() const {
    return static_cast<std::size_t>(num_azimuths) * elevations_deg.size() * thetas_deg.size();
  }
};

}  // namespace dinemo
