// Training checkpoints (ReadTrainingCheckpoint): the input is checkpoint.json, then (after a line
// "--8<--") checkpoint.glb, then loss.csv; a part not given is absent from the folder.
#include "dinemo/io/checkpoint_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto parts = fuzz::SplitParts(fuzz::AsText(data, size));
  const auto folder = fuzz::ScratchDir() / "checkpoint";
  std::filesystem::create_directories(folder);
  fuzz::WriteParts(parts, 0,
                   {"checkpoint/checkpoint.json", "checkpoint/checkpoint.glb", "checkpoint/loss.csv"});
  fuzz::Refusable([&] { (void)io::ReadTrainingCheckpoint(folder); });
  return 0;
}
