#pragma once
/// \file
/// Umbrella header of the eval room.
#include "dinemo/eval/pose_evaluation.hpp"
