// dinemo features: one image through any --backbone, the (h, w, D) float32 map written as .npy.
#include <iostream>

#include "backbone.hpp"
#include "command.hpp"
#include "shown_reads.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/npy.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_features {

struct Args {
  std::string image, out;
  dinemo::cli::BackboneArgs backbone;
};

void Run(const Args& a) {
  dinemo::io::CheckOutputFile(a.out, "features --out");
  dinemo::AnyExtractor extractor = dinemo::cli::MakeBackbone(a.backbone);
  const auto img = dinemo::cli::ReadImageShown(a.image, 3);
  const auto map = extractor.Extract({img.pixels, img.height, img.width});
  dinemo::io::WriteFeatureMapNpy(a.out, map);
  std::cout << a.out << ": " << map.height() << " x " << map.width() << " x " << map.dim() << " (stride "
            << map.stride() << ") from " << img.height << " x " << img.width << ", backbone "
            << extractor.Identity() << "\n";
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--image", a->image, "Image (PNG/JPEG)")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--out", a->out, "Output .npy: the (h, w, D) float32 feature map; an existing file is replaced")
      ->required()->check(dinemo::cli::kOutputFile);
  dinemo::cli::AddBackboneOptions(sub, a->backbone, /*estimating=*/false);
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"features", "Write the feature map of one image (any --backbone) as .npy",
                                        &Setup};
}  // namespace dinemo::cli::cmd_features
