// dinemo template: NeMo's cuboid template from a box, a built-in category box, or CAD meshes.
#include <filesystem>
#include <iostream>

#include "cli_util.hpp"
#include "command.hpp"
#include "shown_reads.hpp"
#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io/mesh_io.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_template {

struct TemplateArgs {
  std::vector<std::string> from;
  std::string box;
  bool car = false;
  double coverage = 0.99;
  int vertices = 1000;
  std::string out;
};

void Run(const TemplateArgs& a) {
  const int sources = (a.from.empty() ? 0 : 1) + (a.box.empty() ? 0 : 1) + (a.car ? 1 : 0);
  DINEMO_CHECK(sources == 1, "template: give exactly one of --from CAD..., --box or --car");
  DINEMO_CHECK(a.vertices >= 8 && a.vertices <= 1000000, "template --vertices: need 8 to 1000000, got ", a.vertices);
  dinemo::Box3 box;
  std::string source;
  if (a.car) {
    box = dinemo::CarBox();
    source = "built-in car box";
  } else if (!a.box.empty()) {
    const auto v = dinemo::cli::ParseDoubles(a.box, 6, "template --box");
    box.min = {v[0], v[1], v[2]};
    box.max = {v[3], v[4], v[5]};
    box.Check("template --box");
    source = "--box";
  } else {
    std::vector<dinemo::TriangleMesh<double>> cads;
    for (const auto& f : a.from) cads.push_back(dinemo::cli::ReadMeshShown(f));
    box = dinemo::CoverageBox(cads, a.coverage);
    source = std::to_string(cads.size()) + " CAD mesh(es), " + std::to_string(a.coverage * 100) + "% box";
  }
  const Eigen::Vector3i n = dinemo::CuboidGridSize(box, a.vertices);
  const auto mesh = dinemo::BuildCuboidTemplate(box, n);
  dinemo::io::WriteMesh(a.out, mesh);
  std::cout << "template from " << source << "\n"
            << "  box min " << box.min.transpose() << "  max " << box.max.transpose() << "\n"
            << "  grid (" << n.x() << ", " << n.y() << ", " << n.z() << "): " << mesh.NumVertices()
            << " vertices, " << mesh.NumFaces() << " faces\n"
            << "  wrote " << a.out << "\n";
}

void Setup(CLI::App& sub) {
  auto args = std::make_shared<TemplateArgs>();
  sub.add_option("--from", args->from, "CAD meshes of the category (.off .obj .gltf .glb)")
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--box", args->box, "Box as xmin,ymin,zmin,xmax,ymax,zmax (CAD frame)");
  sub.add_flag("--car", args->car, "Use NeMo's car box");
  sub.add_option("--coverage", args->coverage, "Fraction of CAD vertex coordinates the box covers per axis")
      ->check(dinemo::cli::NumberIn(0.5, 1));
  sub.add_option("--vertices", args->vertices, "Target vertex count")->check(dinemo::cli::IntegerIn(8, 1000000))
      ->capture_default_str();
  sub.add_option("--out", args->out, "Output mesh (.off, .glb or .gltf); an existing file is replaced")->required()
      ->check(dinemo::cli::kOutputFile);
  sub.callback([args] { Run(*args); });
}

const dinemo::cli::Registrar kRegistrar{"template", "Build NeMo's cuboid template mesh", &Setup};
}  // namespace dinemo::cli::cmd_template
