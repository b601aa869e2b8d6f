#pragma once
/// \file
/// Umbrella header of the likelihood room (Eigen only).
#include "dinemo/likelihood/feature_map.hpp"
#include "dinemo/likelihood/init_grid.hpp"
#include "dinemo/likelihood/vmf.hpp"
