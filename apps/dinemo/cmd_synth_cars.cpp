// dinemo synth-cars: SynthCars images with keypoints and SPair-style pairs.
#include <iostream>

#include "command.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/synth/synth_dataset.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_synth_cars {

struct Args {
  std::string out;
  int count = 100;
  std::uint64_t seed = 0;
  std::string level = "L0";
  int pairs = -1;
  dinemo::synth::SynthCarOptions options;
};

void Setup(CLI::App& app) {
  auto args = std::make_shared<Args>();
  auto& o = args->options;
  app.add_option("--out", args->out, "output dataset folder")->required();
  app.add_option("--count", args->count, "number of scenes (each written once per level)")->capture_default_str();
  app.add_option("--seed", args->seed, "random seed (same seed, same bytes)")->capture_default_str();
  app.add_option("--level", args->level, "occlusion level: L0, L1, L2, L3 or all")->capture_default_str();
  app.add_option("--pairs", args->pairs, "number of SPair-style pairs (default: --count)");
  app.add_option("--height", o.image_height, "image height (px)")->capture_default_str();
  app.add_option("--width", o.image_width, "image width (px)")->capture_default_str();
  app.add_option("--focal", o.focal, "focal length (px); keep 3000*width/672 for NeMo framing")->capture_default_str();
  app.add_option("--shape-variation", o.shape_variation, "relative variation of the car proportions")
      ->capture_default_str();
  app.add_option("--pixel-noise", o.pixel_noise, "Gaussian pixel noise sigma (linear units)")->capture_default_str();
  app.callback([args] {
    args->options.seed = args->seed;
    const auto levels = dinemo::synth::ParseOcclusionLevels(args->level, "--level");
    DINEMO_CHECK(args->count >= 1, "synth-cars: --count must be >= 1, got ", args->count);
    const int pairs = args->pairs >= 0 ? args->pairs : args->count;
    const auto records = dinemo::synth::WriteSynthCarDataset(dinemo::io::DatasetWriter(args->out), args->options,
                                                             args->count, levels, pairs);
    std::cout << "synth-cars: wrote " << records.size() << " records (" << args->count << " scenes x "
              << levels.size() << " levels) to " << args->out << "\n";
  });
}

const dinemo::cli::Registrar kReg{"synth-cars",
                                  "SynthCars: procedural cars with keypoints, occluders and SPair-style pairs",
                                  &Setup};

}  // namespace dinemo::cli::cmd_synth_cars
