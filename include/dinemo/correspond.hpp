#pragma once
/// \file
/// Umbrella header of the correspond room.
#include "dinemo/correspond/semantic_correspondence.hpp"
