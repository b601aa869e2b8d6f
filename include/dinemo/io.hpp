#pragma once
/// \file
/// Umbrella header of dinemo::io (link the dinemo::io target).
#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/checkpoint_io.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/io/file_digest.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/limits.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/io/predictions_io.hpp"
#include "dinemo/io/record_input.hpp"
