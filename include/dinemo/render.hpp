#pragma once
/// \file Umbrella header of the render room (Eigen only): rasteriser, visibility, interpolation.
#include "dinemo/render/rasterizer.hpp"
