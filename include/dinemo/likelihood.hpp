#pragma once
/// \file
/// Umbrella header of the likelihood room (Eigen only).
#include "dinemo/likelihood/init_grid.hpp"
#include "dinemo/likelihood/options.hpp"
#include "dinemo/likelihood/pose_loss.hpp"
#include "dinemo/likelihood/vertex_score.hpp"
#include "dinemo/likelihood/vmf.hpp"
