// torch.save zip checkpoints (.pth): ReadTorchCheckpointBytes.
#include "fuzz_limits.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  fuzz::Refusable([&] {
    (void)backbone::ReadTorchCheckpointBytes({data, size}, "fuzz.pth", fuzz::FuzzCheckpointLimits());
  });
  return 0;
}
