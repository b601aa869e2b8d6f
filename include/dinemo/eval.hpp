#pragma once
/// \file
/// Umbrella header of the eval room.
#include "dinemo/eval/dataset.hpp"
#include "dinemo/eval/draw.hpp"
#include "dinemo/eval/pose_evaluation.hpp"
