#pragma once
/// \file
/// Umbrella header of the training room: pseudo-labels, part-contrastive loss, Adam,
/// momentum bank update.
#include "dinemo/train/contrastive_types.hpp"
#include "dinemo/train/optimizers.hpp"
#include "dinemo/train/part_contrastive_loss.hpp"
#include "dinemo/train/pseudo_labels.hpp"
#include "dinemo/train/trainer.hpp"
#include "dinemo/train/zero_shot.hpp"
