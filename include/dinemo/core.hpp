#pragma once
/// \file
/// Umbrella header of the core room (Eigen only).
#include "dinemo/core/camera.hpp"
#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/gemm.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/rotation_metrics.hpp"
#include "dinemo/core/scalar.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"
