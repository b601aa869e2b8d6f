// dinemo pca: the principal directions of a backbone's features on the user's images, written as a
// .safetensors file that --backbone-pca then applies (dinov2: backbones).
#include <iostream>

#include "backbone.hpp"
#include "command.hpp"
#include "shown_reads.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/image_io.hpp"
#if DINEMO_CLI_WITH_BACKBONE
#include "dinemo/backbone/feature_pca.hpp"
#endif

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_pca {

struct Args {
  std::vector<std::string> images;
  std::string out;
  int dim = 0;
  dinemo::cli::BackboneArgs backbone;
};

void Run(const Args& a) {
#if DINEMO_CLI_WITH_BACKBONE
  DINEMO_CHECK(a.backbone.pca.empty(), "pca: --backbone-pca is not taken here (the PCA is fitted on the backbone's own features)");
  DINEMO_CHECK(a.backbone.spec.rfind("dinov2:", 0) == 0, "pca --backbone ", a.backbone.spec,
               ": only dinov2: backbones take a PCA (--backbone-pca)");
  dinemo::io::CheckOutputFile(a.out, "pca --out");
  dinemo::AnyExtractor extractor = dinemo::cli::MakeBackbone(a.backbone);
  std::vector<dinemo::FeatureMap<float>> maps;
  std::size_t pixels = 0;
  for (const auto& path : a.images) {
    const auto img = dinemo::cli::ReadImageShown(path, 3);
    maps.push_back(extractor.Extract({img.pixels, img.height, img.width}));
    pixels += maps.back().NumPixels();
  }
  DINEMO_CHECK(a.dim <= extractor.Dim(), "pca --dim ", a.dim, ": the backbone gives ", extractor.Dim(),
               " dimensions");
  const auto pca = dinemo::backbone::FitFeaturePca(maps, a.dim);
  dinemo::io::WriteFileAtomic(a.out, dinemo::backbone::SerializeFeaturePca(pca, extractor.Identity()));
  std::cout << a.out << ": " << pca.InputDim() << " -> " << pca.OutputDim() << " dimensions from " << pixels
            << " pixels of " << a.images.size() << " images (largest variance " << pca.variance[0]
            << ", smallest kept " << pca.variance[pca.OutputDim() - 1] << "), backbone " << extractor.Identity()
            << "\n";
#else
  (void)a;
  Fail("pca: this dinemo was built without dinemo::backbone");
#endif
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--image", a->images, "Images (PNG/JPEG) whose feature pixels are fitted; several allowed")
      ->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--dim", a->dim, "Directions kept (D_out)")->required()->check(CLI::Range(1, 1 << 16));
  sub.add_option("--out", a->out, "Output file (.safetensors) for --backbone-pca; an existing file is replaced")
      ->required()->check(dinemo::cli::kOutputFile);
  dinemo::cli::AddBackboneOptions(sub, a->backbone, /*estimating=*/false);
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{
    "pca", "Fit the principal directions of a dinov2: backbone's features on images (for --backbone-pca)", &Setup};
}  // namespace dinemo::cli::cmd_pca
