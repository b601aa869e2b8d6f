#pragma once
/// \file
/// PoseEstimator: render-and-compare pose estimation of a neural mesh on one image's feature map
/// (docs/method.md §5).
///
/// Per image: the clutter scores once; the viewpoint grid ranked (grid ranking, likelihood/);
/// the best `num_refine` hypotheses refined (vertex-score refinement, ceres/vertex_score_refiner.hpp;
/// or Ceres on dense or featuremetric residuals, ceres/dense_refiner.hpp; or NeMo's Adam,
/// ceres/adam.hpp); optionally the winner polished on the exact loss (ceres/dense_polish.hpp);
/// and its covariance (ceres/covariance.hpp). The hypothesis with the lowest final loss wins.
///
/// This header needs Eigen only. The definitions are in pose_estimator.ipp: included here
/// header-only, compiled into dinemo::ceres_static (for `PoseEstimator<float, Eigen::Dynamic>`)
/// otherwise (core/config.hpp).

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <vector>

#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/core/camera.hpp"
#include "dinemo/core/config.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/feature_map.hpp"

namespace dinemo {

/// PoseEstimator<Scalar, Dim>: Scalar is the feature type (float: FeatureMap<float>,
/// NeuralMesh<float, Dim>); geometry and optimisation run in double. Dim is the feature
/// dimension, fixed or Eigen::Dynamic. One estimator serves one thread; its workspaces are
/// reused across images and allocate only when a size grows.
template <typename Scalar = float, int Dim = Eigen::Dynamic>
class PoseEstimator {
  static_assert(std::is_same_v<Scalar, float>, "PoseEstimator: features are float");

 public:
  using Options = PoseEstimatorOptions;

  explicit PoseEstimator(Options options = {});
  /// Copies share nothing but the options (workspaces are per estimator).
  PoseEstimator(const PoseEstimator& other);
  PoseEstimator& operator=(const PoseEstimator& other);
  PoseEstimator(PoseEstimator&&) noexcept;
  PoseEstimator& operator=(PoseEstimator&&) noexcept;
  ~PoseEstimator();

  [[nodiscard]] const Options& options() const { return options_; }

  /// The pose of `nmesh` in the image whose features are `features`, seen by `camera` (the
  /// feature-map camera: same size as the map). `mask`: H·W, nonzero = object (DINeMo's fixed
  /// Z); ignored by the kNemo likelihood; may be null.
  PoseEstimate Estimate(const NeuralMesh<Scalar, Dim>& nmesh, const FeatureMap<Scalar>& features,
                        const PinholeCamera<double>& camera, const std::vector<std::uint8_t>* mask = nullptr);

  /// Vertex-score pyramid levels used on a feature map of `camera`'s size (≥ 1).
  [[nodiscard]] int PyramidLevelsFor(const PinholeCamera<double>& camera) const {
    int levels = options_.pyramid_levels;
    while (levels > 1 && (std::min(camera.width, camera.height) >> (levels - 1)) < options_.min_level_size) --levels;
    return levels;
  }

 private:
  struct Workspace;
  Options options_;
  std::unique_ptr<Workspace> ws_;
};

}  // namespace dinemo

#if defined(DINEMO_STATIC_LIBRARY)
namespace dinemo {
extern template class PoseEstimator<float, Eigen::Dynamic>;
}  // namespace dinemo
#else
#include "dinemo/ceres/pose_estimator.ipp"
#endif
