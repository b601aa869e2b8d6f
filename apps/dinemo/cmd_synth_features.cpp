// dinemo synth-features: simulated feature datasets in the interchange layout.
#include <iostream>

#include "cli_util.hpp"
#include "command.hpp"
#include "progress.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/synth/synth_dataset.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_synth_features {

struct Args {
  std::string out;
  int count = 100;
  std::uint64_t seed = 0;
  std::string level = "L0";
  bool force = false;
  dinemo::synth::SynthFeatureOptions options;
};

void Setup(CLI::App& app) {
  auto args = std::make_shared<Args>();
  auto& o = args->options;
  app.add_option("--out", args->out, "output dataset folder (new or empty)")->required();
  app.add_flag("--force", args->force, "replace the dataset already in --out");
  app.add_option("--count", args->count, "number of scenes (each written once per level)")
      ->check(dinemo::cli::IntegerIn(1, 1000000))->capture_default_str();
  app.add_option("--seed", args->seed, "random seed (same seed, same bytes)")
      ->check(dinemo::cli::kSeed)
      ->capture_default_str();
  app.add_option("--dim", o.features.dim, "feature dimension D")->check(dinemo::cli::IntegerIn(9, 65536))
      ->capture_default_str();
  app.add_option("--level", args->level, "occlusion level: L0, L1, L2, L3 or all")->capture_default_str();
  app.add_option("--front-back", o.features.front_back,
                 "front/back knob X in [0,1]: cosine between a vertex feature and its half-turn partner's")
      ->check(dinemo::cli::NumberIn(0, 1))->capture_default_str();
  app.add_option("--left-right", o.features.left_right,
                 "left/right knob Y in [0,1]: cosine between a vertex feature and its mirror partner's")
      ->check(dinemo::cli::NumberIn(0, 1))->capture_default_str();
  app.add_option("--noise", o.noise, "per-pixel noise sigma (cosine to clean ~ 1/sqrt(1+sigma^2))")
      ->check(dinemo::cli::NumberIn(0, 100))->capture_default_str();
  app.add_option("--background", o.features.num_background, "background bank size K")
      ->check(dinemo::cli::IntegerIn(1, 1 << 20))->capture_default_str();
  app.add_option("--smoothness", o.features.smoothness, "share of the smooth field in vertex features")
      ->check(dinemo::cli::NumberIn(0, 1))->capture_default_str();
  app.add_option("--clutter-cells", o.clutter_cells, "Voronoi cells of background clutter")
      ->check(dinemo::cli::IntegerIn(1, 100000))->capture_default_str();
  app.add_option("--distractor-prob", o.distractor_prob, "probability a clutter cell takes a vertex feature")
      ->check(dinemo::cli::NumberIn(0, 1))->capture_default_str();
  app.add_option("--shape-jitter", o.shape.scale_jitter, "per-axis scale jitter of the image object, in [0, 0.5)")
      ->check(dinemo::cli::NumberIn(0, 0.4999))->capture_default_str();
  app.add_option("--taper", o.shape.taper, "width taper bound, in [0, 0.5)")
      ->check(dinemo::cli::NumberIn(0, 0.4999))->capture_default_str();
  app.add_option("--slant", o.shape.slant, "height slant bound, in [0, 0.5)")
      ->check(dinemo::cli::NumberIn(0, 0.4999))->capture_default_str();
  app.add_option("--crop-height", o.crop_height, "crop height (image px, at least --stride)")
      ->check(dinemo::cli::IntegerIn(1, 16384))->capture_default_str();
  app.add_option("--crop-width", o.crop_width, "crop width (image px, at least --stride)")
      ->check(dinemo::cli::IntegerIn(1, 16384))->capture_default_str();
  app.add_option("--stride", o.stride, "feature stride")->check(dinemo::cli::IntegerIn(1, 16384))->capture_default_str();
  app.callback([args] {
    args->options.seed = args->seed;
    const auto levels = dinemo::synth::ParseOcclusionLevels(args->level, "--level");
    DINEMO_CHECK(args->count >= 1, "synth-features: --count must be >= 1, got ", args->count);
    dinemo::io::CheckOutputFolder(args->out, args->force, "synth-features --out",
                                  {"annotations.jsonl", "dataset.json"});
    const auto records =
        dinemo::cli::WriteFolderStaged(args->out, "synth-features", [&](const auto& folder, const auto& progress) {
          return dinemo::synth::WriteSynthFeatureDataset(dinemo::io::DatasetWriter(folder), args->options,
                                                         args->count, levels, progress);
        });
    std::cout << "synth-features: wrote " << records.size() << " records (" << args->count << " scenes x "
              << levels.size() << " levels) to " << args->out << "\n";
  });
}

const dinemo::cli::Registrar kReg{"synth-features",
                                  "simulated feature-map dataset (neural mesh, noise, clutter, occluders, knobs)",
                                  &Setup};

}  // namespace dinemo::cli::cmd_synth_features
