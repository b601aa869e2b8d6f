#pragma once
/// \file Umbrella header of the likelihood room (Eigen only).
#include "dinemo/likelihood/feature_map.hpp"
