#pragma once
/// \file
/// Umbrella header of the Ceres room: parameterisations, cost functions, PoseEstimator.
#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
