#pragma once
/// \file
/// The progress callback of one forward pass of a native backbone (CnnGraph, Dinov2Model).

#include <functional>

namespace dinemo::backbone {

/// Called on the calling thread with done = 0 before the first step and done = 1 … total after
/// each step (a DINOv2 block, a CNN operation after folding). It may throw to abandon the pass;
/// the exception leaves Forward, and the model stays usable: the next Forward is computed afresh.
using ForwardProgress = std::function<void(int done, int total)>;

}  // namespace dinemo::backbone
