// The native backbones of dinemo::backbone as dinemo.Extractor: DINOv2 from its official
// checkpoint (.pth or .safetensors), optionally projected by a fitted PCA file.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common.hpp"
#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/backbone/feature_pca.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::python {

void BindBackbone(py::module_& m) {
  m.def(
      "dinov2_extractor",
      [](const std::filesystem::path& checkpoint, std::optional<std::vector<int>> blocks, int threads, bool normalize,
         std::optional<std::filesystem::path> pca, int heads) {
        backbone::Dinov2Options o;
        o.checkpoint_path = checkpoint.string();
        o.heads = heads;
        if (blocks) o.blocks = *blocks;
        o.threads = threads;
        o.normalize = normalize;
        std::shared_ptr<backbone::Dinov2Extractor> e;
        {
          py::gil_scoped_release nogil;
          e = std::make_shared<backbone::Dinov2Extractor>(o);
          if (pca) {
            // The CLI's --backbone-pca: the projection must have been fitted on these features.
            auto fitted = backbone::ReadFeaturePca(pca->string());
            DINEMO_CHECK(fitted.backbone == e->UnprojectedIdentity(), "dinov2_extractor: pca ", pca->string(),
                         ": fitted on the features of ", fitted.backbone, ", not of ", e->UnprojectedIdentity());
            e->SetPca(std::make_shared<const backbone::FeaturePca>(std::move(fitted.pca)));
          }
        }
        auto x = std::make_shared<PyExtractor>();
        x->any = std::make_shared<AnyExtractor>(e, e->Identity());
        x->serial = true;
        return x;
      },
      py::arg("checkpoint"), py::arg("blocks") = py::none(), py::arg("threads") = 1, py::arg("normalize") = true,
      py::arg("pca") = py::none(), py::arg("heads") = 0,
      "DINOv2 run natively from its official checkpoint (.pth or .safetensors): stride 14, the final-norm "
      "patch tokens of `blocks` (default: the last), unit rows unless normalize=False, projected by a `dinemo "
      "pca` file when `pca` is given; threads: 1 = the calling thread, 0 = one per core; heads: 0 = embed_dim / "
      "64 (every official model). The identity is the CLI's for --backbone dinov2:FILE[:BLOCKS].");
}

}  // namespace dinemo::python
