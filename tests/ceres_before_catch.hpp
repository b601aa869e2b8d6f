#pragma once
// The Ceres headers the likelihood tests use, included before Catch. glog (through Ceres) defines
// CHECK and Catch's must win, so glog's is undefined here, once: in a unity build, where several
// test files share one TU, a per-file #undef after Catch would remove Catch's CHECK instead.
#include <ceres/cubic_interpolation.h>
#include <ceres/jet.h>
#include <ceres/rotation.h>
#undef CHECK
