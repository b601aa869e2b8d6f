#pragma once
/// \file
/// Umbrella header of the synth room (Eigen only): simulated feature datasets and SynthCars.
#include "dinemo/synth/car_model.hpp"
#include "dinemo/synth/chair_model.hpp"
#include "dinemo/synth/feature_dataset.hpp"
#include "dinemo/synth/occluder.hpp"
#include "dinemo/synth/part_mesh.hpp"
#include "dinemo/synth/pose_distribution.hpp"
#include "dinemo/synth/random.hpp"
#include "dinemo/synth/symmetric_features.hpp"
#include "dinemo/synth/synth_cars.hpp"
#include "dinemo/synth/synth_chairs.hpp"
#include "dinemo/synth/synth_dataset.hpp"
