// dinemo neural-mesh: assemble a neural mesh from a mesh and feature arrays.
#include <iostream>

#include "cli_util.hpp"
#include "command.hpp"
#include "shown_reads.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/npy.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_neural_mesh {

struct Args {
  std::string mesh, features, background, out, category = "object";
  bool normalize = false;
};

dinemo::FeatureMatrix<float, Eigen::Dynamic> ReadMatrix(const std::string& path, const char* what) {
  std::vector<std::size_t> shape;
  const auto values = dinemo::io::ReadNpyAs<float>(path, &shape);
  DINEMO_CHECK(shape.size() == 2, path, ": ", what, " must be a 2-D array (rows x D), got ", shape.size(),
               " dimensions");
  dinemo::FeatureMatrix<float, Eigen::Dynamic> m(static_cast<Eigen::Index>(shape[0]),
                                                 static_cast<Eigen::Index>(shape[1]));
  std::copy(values.begin(), values.end(), m.data());
  return m;
}

void Run(const Args& a) {
  dinemo::NeuralMesh<float> nm;
  nm.mesh = dinemo::cli::ReadMeshShown(a.mesh).Cast<float>();
  nm.vertex_features = ReadMatrix(a.features, "vertex features");
  if (!a.background.empty()) {
    nm.background_features = ReadMatrix(a.background, "background features");
    DINEMO_CHECK(nm.background_features.cols() == nm.vertex_features.cols(), a.background, ": background features have D = ",
                 nm.background_features.cols(), " but the vertex features of ", a.features, " have D = ",
                 nm.vertex_features.cols());
  } else {
    nm.background_features.resize(0, nm.vertex_features.cols());
  }
  nm.category = a.category;
  // Each bank's problems name the file it came from.
  if (a.normalize) nm.Normalize(a.features, a.background);
  nm.Check(a.features, 1e-4, a.background);
  dinemo::io::SaveNeuralMesh(a.out, nm);
  std::cout << "neural mesh '" << nm.category << "': " << nm.NumVertices() << " vertices, D = "
            << nm.FeatureDim() << ", " << nm.NumBackground() << " background features -> " << a.out << "\n";
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--mesh", a->mesh, "Template mesh (.off .obj .gltf .glb)")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--features", a->features, "Vertex features, N x D .npy")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--background", a->background, "Background features, K x D .npy")->check(dinemo::cli::kInputFile);
  sub.add_option("--category", a->category, "Category name")->capture_default_str();
  sub.add_flag("--normalize", a->normalize, "L2-normalise the feature rows (otherwise they must be unit)");
  sub.add_option("--out", a->out, "Output neural mesh (.glb or .gltf); an existing file is replaced")->required()
      ->check(dinemo::cli::kOutputFile);
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"neural-mesh", "Assemble a neural mesh (.glb) from a mesh and .npy features",
                                        &Setup};
}  // namespace dinemo::cli::cmd_neural_mesh
