// dinemo synth-cars / synth-chairs: SynthCars-style images of a procedural category with
// keypoints, SPair-style pairs and the category's reference CAD models.
#include <iostream>

#include "cli_util.hpp"
#include "command.hpp"
#include "progress.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/synth/synth_dataset.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_synth_cars {

enum class Category { kCar, kChair };

struct Args {
  std::string out;
  int count = 100;
  std::uint64_t seed = 0;
  std::string level = "L0", appearance = "fixed";
  int pairs = -1;
  bool force = false;
  dinemo::synth::SynthCarOptions options;
};

void Setup(CLI::App& app, Category category) {
  auto args = std::make_shared<Args>();
  if (category == Category::kChair) args->options = dinemo::synth::DefaultChairSceneOptions();
  auto& o = args->options;
  const std::string name = category == Category::kCar ? "synth-cars" : "synth-chairs";
  app.add_option("--out", args->out, "output dataset folder (new or empty)")->required();
  app.add_flag("--force", args->force, "replace the dataset already in --out");
  app.add_option("--count", args->count, "number of scenes (each written once per level)")
      ->check(dinemo::cli::IntegerIn(1, 1000000))->capture_default_str();
  app.add_option("--seed", args->seed, "random seed (same seed, same bytes)")
      ->check(dinemo::cli::kSeed)
      ->capture_default_str();
  app.add_option("--level", args->level, "occlusion level: L0, L1, L2, L3 or all")->capture_default_str();
  app.add_option("--pairs", args->pairs, "number of SPair-style pairs (default: --count)")
      ->check(dinemo::cli::IntegerIn(0, 1000000));
  app.add_option("--height", o.image_height, "image height (px)")->check(dinemo::cli::IntegerIn(8, 8192))
      ->capture_default_str();
  app.add_option("--width", o.image_width, "image width (px)")->check(dinemo::cli::IntegerIn(8, 8192))
      ->capture_default_str();
  app.add_option("--focal", o.focal, "focal length (px)")->check(dinemo::cli::kPositive)->capture_default_str();
  app.add_option("--shape-variation", o.shape_variation, "relative variation of the proportions")
      ->check(dinemo::cli::NumberIn(0, 0.4))->capture_default_str();
  app.add_option("--appearance", args->appearance,
                 "fixed: every instance in the reference model's part colours | varied: random colours and stripes "
                 "per instance, so colour does not identify a part")
      ->capture_default_str();
  app.add_option("--pixel-noise", o.pixel_noise, "Gaussian pixel noise sigma (linear units)")
      ->check(dinemo::cli::NumberIn(0, 1))->capture_default_str();
  app.callback([args, category, name] {
    args->options.seed = args->seed;
    args->options.appearance = dinemo::synth::ParseCarAppearance(args->appearance);
    const auto levels = dinemo::synth::ParseOcclusionLevels(args->level, "--level");
    DINEMO_CHECK(args->count >= 1, name, ": --count must be >= 1, got ", args->count);
    const int pairs = args->pairs >= 0 ? args->pairs : args->count;
    dinemo::io::CheckOutputFolder(args->out, args->force, name + " --out", {"annotations.jsonl", "dataset.json"});
    const auto records = dinemo::cli::WriteFolderStaged(args->out, name, [&](const auto& folder, const auto& progress) {
      const dinemo::io::DatasetWriter writer(folder);
      return category == Category::kCar
                 ? dinemo::synth::WriteSynthCarDataset(writer, args->options, args->count, levels, pairs, progress)
                 : dinemo::synth::WriteSynthChairDataset(writer, args->options, args->count, levels, pairs, progress);
    });
    std::cout << name << ": wrote " << records.size() << " records (" << args->count << " scenes x "
              << levels.size() << " levels) to " << args->out << "\n";
  });
}

const dinemo::cli::Registrar kRegCars{"synth-cars",
                                      "SynthCars: procedural cars with keypoints, occluders and SPair-style pairs",
                                      [](CLI::App& app) { Setup(app, Category::kCar); }};
const dinemo::cli::Registrar kRegChairs{
    "synth-chairs",
    "SynthChairs: procedural chairs (open or solid backs, arms) with keypoints, occluders, pairs and reference "
    "chairs",
    [](CLI::App& app) { Setup(app, Category::kChair); }};

}  // namespace dinemo::cli::cmd_synth_cars
