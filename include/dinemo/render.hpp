#pragma once
/// \file
/// Umbrella header of the render room (Eigen only): rasteriser, visibility, interpolation,
/// fixed-face pose derivatives.
#include "dinemo/render/interpolate.hpp"
#include "dinemo/render/pose_jacobian.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/render/shading.hpp"
#include "dinemo/render/textured_shading.hpp"
