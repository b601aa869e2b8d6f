// dinemo info FILE: counts, bounding box, degenerate faces, and features of a neural mesh.
#include <filesystem>
#include <iostream>

#include "cli_util.hpp"
#include "command.hpp"
#include "shown_reads.hpp"
#include "dinemo/io/neural_mesh_io.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_info {

struct InfoArgs {
  std::string file;
  bool json = false;
};

void Run(const InfoArgs& a) {
  const std::filesystem::path path(a.file);
  nlohmann::json out;
  out["file"] = a.file;
  // One read: a .glb/.gltf that carries dinemo's extras is a neural mesh, anything else a plain mesh.
  const auto file = dinemo::cli::ReadMeshFileShown(path);
  const auto& mesh = file.mesh;
  const bool has_features = file.neural_mesh.has_value();
  if (has_features) {
    out["category"] = file.neural_mesh->category;
    out["feature_dim"] = file.neural_mesh->FeatureDim();
    out["background_features"] = file.neural_mesh->NumBackground();
  }
  const auto report = mesh.Check(a.file);
  const auto [lo, hi] = mesh.BoundingBox();
  out["vertices"] = mesh.NumVertices();
  out["faces"] = mesh.NumFaces();
  out["degenerate_faces"] = report.num_degenerate_faces;
  out["bbox_min"] = dinemo::cli::ToJson(lo);
  out["bbox_max"] = dinemo::cli::ToJson(hi);
  out["surface_area"] = mesh.FaceAreas().sum();
  if (a.json) {
    std::cout << out.dump(2) << "\n";
    return;
  }
  std::cout << a.file << ": " << mesh.NumVertices() << " vertices, " << mesh.NumFaces() << " faces ("
            << report.num_degenerate_faces << " degenerate)\n"
            << "  bbox min " << lo.transpose() << "\n  bbox max " << hi.transpose() << "\n"
            << "  surface area " << out["surface_area"].get<double>() << "\n";
  if (has_features) {
    std::cout << "  neural mesh '" << out["category"].get<std::string>() << "': feature dim "
              << out["feature_dim"] << ", " << out["background_features"] << " background features\n";
  }
}

void Setup(CLI::App& sub) {
  auto args = std::make_shared<InfoArgs>();
  sub.add_option("file", args->file, "Mesh (.off .obj .gltf .glb) or neural mesh (.glb .gltf)")
      ->required()
      ->check(dinemo::cli::kInputFile);
  sub.add_flag("--json", args->json, "Print JSON instead of text");
  sub.callback([args] { Run(*args); });
}

const dinemo::cli::Registrar kRegistrar{"info", "Print counts, bounding box and features of a mesh file",
                                        &Setup};
}  // namespace dinemo::cli::cmd_info
