#pragma once
/// \file
/// Umbrella header of dinemo::io (link the dinemo::io target).
#include "dinemo/io/annotation_io.hpp"  // IWYU pragma: export
#include "dinemo/io/atomic_file.hpp"     // IWYU pragma: export
#include "dinemo/io/image_io.hpp"        // IWYU pragma: export
#include "dinemo/io/mesh_io.hpp"         // IWYU pragma: export
#include "dinemo/io/neural_mesh_io.hpp"  // IWYU pragma: export
#include "dinemo/io/npy.hpp"             // IWYU pragma: export
