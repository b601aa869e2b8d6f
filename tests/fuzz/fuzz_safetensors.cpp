// .safetensors checkpoints: ReadSafetensorsBytes.
#include "fuzz_limits.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  fuzz::Refusable([&] {
    (void)backbone::ReadSafetensorsBytes({data, size}, "fuzz.safetensors", fuzz::FuzzCheckpointLimits());
  });
  return 0;
}
