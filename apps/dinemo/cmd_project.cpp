// dinemo project: PASCAL3D+ projection of a mesh's vertices with an annotation.
#include <filesystem>
#include <iostream>
#include <limits>

#include "cli_util.hpp"
#include "command.hpp"
#include "shown_reads.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/mesh_io.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_project {

struct ProjectArgs {
  std::string mesh;
  std::string annotation;
  std::vector<int> image_size;
  std::string out;
  bool no_points = false;
};

void Run(const ProjectArgs& a) {
  const auto mesh = dinemo::cli::ReadMeshShown(a.mesh);
  const std::string ext = std::filesystem::path(a.annotation).extension().string();
  DINEMO_CHECK(ext == ".json" || ext == ".npz", "project --annotation: ", a.annotation,
               " is neither a NeMo .json nor a .npz annotation");
  const dinemo::io::NemoAnnotation obj = ext == ".npz" ? dinemo::io::ReadNemoAnnotationNpz(a.annotation)
                                                       : dinemo::io::ReadNemoAnnotationJson(a.annotation);
  int width = obj.width, height = obj.height;
  if (!a.image_size.empty()) {
    DINEMO_CHECK(a.image_size.size() == 2 && a.image_size[0] > 0 && a.image_size[1] > 0,
                 "project --image-size: expected two positive integers W H");
    width = a.image_size[0];
    height = a.image_size[1];
  }
  const dinemo::Pascal3DViewpointd vp{obj.azimuth, obj.elevation, obj.theta, obj.distance};
  const auto T_cam_obj = dinemo::ViewpointToPose(vp);
  DINEMO_CHECK(width > 0 && height > 0, "project: ", a.annotation,
               " has no image size (width, height); pass --image-size W H");
  const auto cam = obj.Camera(width, height);
  nlohmann::json points = nlohmann::json::array();
  double x1 = std::numeric_limits<double>::infinity(), y1 = x1, x2 = -x1, y2 = -x1;
  int behind = 0;
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector3d p_cam = T_cam_obj * mesh.Vertex(i);
    if (p_cam.z() <= 0) {
      ++behind;
      continue;
    }
    const Eigen::Vector2d uv = cam.Project(p_cam);
    x1 = std::min(x1, uv.x());
    y1 = std::min(y1, uv.y());
    x2 = std::max(x2, uv.x());
    y2 = std::max(y2, uv.y());
    if (!a.no_points) points.push_back({uv.x(), uv.y()});
  }
  DINEMO_CHECK(behind < mesh.NumVertices(), "project: every vertex of ", a.mesh,
               " is behind the camera of ", a.annotation);
  nlohmann::json out;
  out["mesh"] = a.mesh;
  out["annotation"] = a.annotation;
  out["image_size"] = {width, height};
  out["viewpoint"] = {{"azimuth", vp.azimuth}, {"elevation", vp.elevation}, {"theta", vp.theta},
                      {"distance", vp.distance}};
  out["bbox"] = {x1, y1, x2, y2};
  out["behind_camera"] = behind;
  if (!a.no_points) out["points"] = std::move(points);
  const std::string text = out.dump(1) + "\n";
  if (a.out.empty()) {
    std::cout << text;
  } else {
    dinemo::io::WriteFileAtomic(a.out, text);
  }
}

void Setup(CLI::App& sub) {
  auto args = std::make_shared<ProjectArgs>();
  sub.add_option("--mesh", args->mesh, "Mesh (.off .obj .gltf .glb)")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--annotation", args->annotation, "NeMo annotation (.json or .npz)")
      ->required()
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--image-size", args->image_size, "Image size W H (default: from the annotation)")
      ->expected(2)->check(dinemo::cli::IntegerIn(1, 65536));
  sub.add_option("--out", args->out, "Output .json file (default: stdout); an existing file is replaced")
      ->check(dinemo::cli::kOutputFile);
  sub.add_flag("--no-points", args->no_points, "Only the bounding box, not every projected vertex");
  sub.callback([args] { Run(*args); });
}

const dinemo::cli::Registrar kRegistrar{
    "project", "Project a mesh with a PASCAL3D+ annotation: bbox and points as JSON", &Setup};
}  // namespace dinemo::cli::cmd_project
