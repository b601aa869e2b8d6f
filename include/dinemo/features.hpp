#pragma once
/// \file
/// Umbrella header of the features room: the extractor concept and built-in extractors.
#include "dinemo/features/any_extractor.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/features/feature_extractor.hpp"
#include "dinemo/features/mask.hpp"
#include "dinemo/features/npy_features.hpp"
