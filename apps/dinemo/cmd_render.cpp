// dinemo render: rasterise a mesh at a PASCAL3D+ viewpoint (from an annotation or given angles)
// and write face ids, depth, barycentrics, mask, shading and vertex visibility.
#include <filesystem>
#include <iostream>
#include <optional>
#include <limits>
#include <numbers>
#include <span>
#include <system_error>
#include <unistd.h>

#include "cli_util.hpp"
#include "command.hpp"
#include "interrupt.hpp"
#include "progress.hpp"
#include "shown_reads.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/render/shading.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_render {

namespace fs = std::filesystem;

struct RenderArgs {
  std::string mesh, annotation, camera, out, visibility = "faces";
  std::optional<double> azimuth;  // given or not; a NaN given is refused as a value
  double elevation = 0, theta = 0, distance = 5;
  bool degrees = false, cull = false, force = false;
  double near = 1e-3, rel_tol = 1e-2;
  int threads = 0;
  long long max_pixels = 1LL << 26;  // 8192 x 8192
};

void Run(const RenderArgs& a) {
  const bool have_angles = a.azimuth.has_value();
  DINEMO_CHECK(a.annotation.empty() != !have_angles,
               "render: give either --annotation or --azimuth (with --elevation, --theta, --distance)");
  // The output folder is checked before the work and replaced only when the results are ready.
  dinemo::io::CheckOutputFolder(a.out, a.force, "render --out", {"face_id.npy", "mask.png"});
  const auto mesh = dinemo::cli::ReadMeshShown(a.mesh);
  DINEMO_CHECK(mesh.NumFaces() > 0, "render --mesh: ", a.mesh, " has no faces");
  dinemo::Pascal3DViewpointd vp;
  dinemo::PinholeCamerad cam;
  bool have_camera = false;
  if (!a.annotation.empty()) {
    const std::string ext = fs::path(a.annotation).extension().string();
    DINEMO_CHECK(ext == ".json" || ext == ".npz", "render --annotation: ", a.annotation,
                 " is neither a NeMo .json nor a .npz annotation");
    const auto obj = ext == ".npz" ? dinemo::io::ReadNemoAnnotationNpz(a.annotation)
                                   : dinemo::io::ReadNemoAnnotationJson(a.annotation);
    vp = obj.Viewpoint();
    if (obj.width > 0 && obj.height > 0) {
      cam = obj.Camera(obj.width, obj.height);
      have_camera = true;
    }
  } else {
    const double s = a.degrees ? std::numbers::pi / 180.0 : 1.0;
    vp = {*a.azimuth * s, a.elevation * s, a.theta * s, a.distance};
    DINEMO_CHECK(std::isfinite(vp.azimuth) && std::isfinite(vp.elevation) && std::isfinite(vp.theta) &&
                     std::isfinite(vp.distance) && vp.distance > 0,
                 "render: --azimuth, --elevation and --theta must be finite and --distance > 0");
  }
  if (!a.camera.empty()) {
    auto c = dinemo::cli::ParseCamera(a.camera, "render --camera");
    if (c.width == 0) {  // intrinsics alone: the size is the annotation's image
      DINEMO_CHECK(have_camera, "render --camera: '", a.camera,
                   "' has no size; give fx,fy,cx,cy,W,H (only an --annotation with an image size supplies W,H)");
      c.width = cam.width;
      c.height = cam.height;
    }
    cam = c;
    have_camera = true;
  }
  DINEMO_CHECK(have_camera, "render: no camera; pass --camera fx,fy,cx,cy,W,H (the annotation has no image size)");
  cam.Check("render --camera");
  // Checked before the buffers are allocated (several bytes per pixel each).
  DINEMO_CHECK(static_cast<long long>(cam.width) * cam.height <= a.max_pixels, "render --camera: ", cam.width, "x",
               cam.height, " pixels is more than --max-pixels ", a.max_pixels);
  DINEMO_CHECK(a.visibility == "faces" || a.visibility == "depth",
               "render --visibility: expected 'faces' or 'depth', got '", a.visibility, "'");

  // A large render takes seconds per stage (rasterise, shade, visibility, six files): a progress
  // bar then, none for the usual small one.
  std::optional<dinemo::cli::ProgressBar> bar;
  if (static_cast<long long>(cam.width) * cam.height >= (1LL << 22)) bar.emplace("render", 9);
  std::size_t stages_done = 0;
  const auto step = [&] {
    if (bar) bar->Update(++stages_done);
    else dinemo::cli::ThrowIfInterrupted();
  };
  const auto T_cam_obj = dinemo::ViewpointToPose(vp);
  dinemo::RasterOptions opt;
  opt.cull_backfaces = a.cull;
  opt.near = a.near;
  opt.num_threads = a.threads;
  dinemo::RasterBuffers raster;
  dinemo::Rasterize(mesh, T_cam_obj, cam, opt, raster);
  step();

  // Everything is computed before anything is written.
  const std::size_t H = static_cast<std::size_t>(cam.height), W = static_cast<std::size_t>(cam.width);
  std::vector<float> depth = raster.depth;
  for (std::size_t p = 0; p < depth.size(); ++p)
    if (raster.face_id[p] < 0) depth[p] = std::numeric_limits<float>::quiet_NaN();
  std::vector<std::uint8_t> mask, visible;
  dinemo::SilhouetteMask(raster, mask);
  std::vector<float> shade;
  dinemo::LambertianHeadlight(raster, mesh, T_cam_obj, cam, {}, shade);
  dinemo::io::Image mask_png{cam.width, cam.height, 1, mask};
  dinemo::io::Image shaded_png{cam.width, cam.height, 1, std::vector<std::uint8_t>(H * W, 0)};
  for (std::size_t p = 0; p < H * W; ++p)
    shaded_png.pixels[p] = static_cast<std::uint8_t>(std::lround(255.0f * std::clamp(shade[p], 0.0f, 1.0f)));
  step();
  if (a.visibility == "faces") {
    dinemo::VisibleVerticesByFaces(raster, mesh, visible);
  } else {
    dinemo::VisibleVerticesByDepth(raster, mesh, T_cam_obj, cam, a.rel_tol, visible, a.near);
  }
  step();

  // Written into a staging folder beside --out, which then takes its place: a failure or an
  // interruption leaves the previous output (or none), never a part of each.
  const fs::path out(a.out);
  dinemo::io::WriteFolderAtomic(out, [&](const fs::path& staging) {
    dinemo::io::WriteNpy<std::int32_t>(staging / "face_id.npy", raster.face_id, {H, W});
    step();
    dinemo::io::WriteNpy<float>(staging / "depth.npy", depth, {H, W});
    step();
    dinemo::io::WriteNpy<float>(staging / "bary.npy", raster.bary, {H, W, 3});
    step();
    dinemo::io::WriteNpy<std::uint8_t>(staging / "vertex_visibility.npy", visible, {visible.size()});
    step();
    dinemo::io::WritePng(staging / "mask.png", mask_png);
    step();
    dinemo::io::WritePng(staging / "shaded.png", shaded_png);
    step();
  });
  if (bar) bar->Finish();
  std::size_t covered = 0, nvis = 0;
  for (auto id : raster.face_id) covered += id >= 0;
  for (auto v : visible) nvis += v;
  std::cout << "render: " << cam.width << "x" << cam.height << ", " << covered << " pixels covered, "
            << nvis << "/" << visible.size() << " vertices visible -> " << out.string() << "\n";
}

void Setup(CLI::App& sub) {
  auto args = std::make_shared<RenderArgs>();
  sub.add_option("--mesh", args->mesh, "Mesh (.off .obj .gltf .glb)")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--annotation", args->annotation, "NeMo annotation (.json or .npz): viewpoint and camera")
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--azimuth", args->azimuth, "Viewpoint azimuth (radians, or degrees with --degrees)")
      ->check(dinemo::cli::kFinite);
  sub.add_option("--elevation", args->elevation, "Viewpoint elevation")->check(dinemo::cli::kFinite);
  sub.add_option("--theta", args->theta, "In-plane rotation")->check(dinemo::cli::kFinite);
  sub.add_option("--distance", args->distance, "Camera distance (CAD units)")->check(dinemo::cli::kPositive);
  sub.add_flag("--degrees", args->degrees, "Angles are in degrees");
  sub.add_option("--camera", args->camera, "Pinhole camera fx,fy,cx,cy[,W,H] (default: the annotation's; W,H default to its image size)");
  sub.add_option("--out", args->out,
                 "Output folder (new or empty): face_id.npy, depth.npy, bary.npy, vertex_visibility.npy, mask.png, "
                 "shaded.png")
      ->required();
  sub.add_flag("--force", args->force, "Replace the render already in --out");
  sub.add_flag("--cull-backfaces", args->cull, "Skip back faces");
  sub.add_option("--near", args->near, "Near clipping plane (camera z)")->check(dinemo::cli::kPositive)
      ->capture_default_str();
  sub.add_option("--threads", args->threads, "Threads (0: every core)")->check(dinemo::cli::kThreads)
      ->capture_default_str();
  sub.add_option("--visibility", args->visibility,
                 "Vertex visibility rule: 'faces' (a face of the vertex wins a pixel) or 'depth'");
  sub.add_option("--max-pixels", args->max_pixels,
                 "Refuse a camera of more pixels than this, before its buffers (several per pixel) are allocated")
      ->check(dinemo::cli::IntegerIn(1, 1LL << 32))->capture_default_str();
  sub.add_option("--depth-tolerance", args->rel_tol, "Relative depth tolerance of --visibility depth")
      ->check(dinemo::cli::kNonNegative)->capture_default_str();
  sub.callback([args] { Run(*args); });
}

const dinemo::cli::Registrar kRegistrar{
    "render", "Rasterise a mesh: face ids, depth, barycentrics, mask, shading, vertex visibility", &Setup};
}  // namespace dinemo::cli::cmd_render
