// dinemo::ceres_static: PoseEstimator for float features of any dimension.
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/ceres/pose_estimator.ipp"

namespace dinemo {
template class PoseEstimator<float, Eigen::Dynamic>;
}  // namespace dinemo
