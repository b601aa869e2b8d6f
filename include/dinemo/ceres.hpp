#pragma once
/// \file
/// Umbrella header of the Ceres room: PoseEstimator, its options and, header-only, the
/// refinement stages, parameterisations and cost functions it is built from. In static mode
/// (core/config.hpp) those stages, which parse Ceres' own headers, are included by name, so a
/// consumer of the compiled estimator parses nothing of Ceres.
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#if !defined(DINEMO_STATIC_LIBRARY)
#include "dinemo/ceres/adam.hpp"
#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/covariance.hpp"
#include "dinemo/ceres/dense_polish.hpp"
#include "dinemo/ceres/dense_refiner.hpp"
#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_loss_gradient.hpp"
#include "dinemo/ceres/vertex_score_refiner.hpp"
#endif
