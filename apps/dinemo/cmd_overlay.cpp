// dinemo overlay: pictures of estimated poses: image + projected mesh + estimated vs true axes.
#include <iostream>
#include <map>

#include "cli_util.hpp"
#include "command.hpp"
#include "interrupt.hpp"
#include "shown_reads.hpp"
#include "dinemo/eval/draw.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/predictions_io.hpp"
#include "dinemo/render/rasterizer.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_overlay {
namespace fs = std::filesystem;

struct Args {
  std::string dataset, predictions, mesh, out;
  int limit = 8;
  bool force = false;
};

void Run(const Args& a) {
  dinemo::io::CheckOutputFolder(a.out, a.force, "overlay --out", {"pose_*.png"});
  const auto ds = dinemo::io::ReadDataset(a.dataset);
  dinemo::io::ProtectDatasetInputs(ds);  // no output of this run may replace them
  std::map<std::string, dinemo::io::PosePrediction> preds;
  for (auto& p : dinemo::io::ReadPredictions(a.predictions)) preds.emplace(p.id, p);
  const auto mesh = dinemo::cli::LoadNeuralMeshShown(a.mesh).mesh.Cast<double>();
  // Drawn into a staging folder that replaces --out at the end: an interrupted or failed run
  // leaves the previous overlays as they were.
  int drawn = 0;
  dinemo::io::WriteFolderAtomic(a.out, [&](const fs::path& staging) {
    dinemo::RasterBuffers raster;
    std::vector<std::uint8_t> face_visible;
    for (const auto& r : ds.records) {
      dinemo::cli::ThrowIfInterrupted();
      if (drawn >= a.limit) break;
      const auto it = preds.find(r.id);
      if (it == preds.end() || r.image.empty() || !std::isfinite(it->second.viewpoint.azimuth)) continue;
      const auto img = dinemo::cli::ReadImageShown(ds.Resolve(r.image), 3);
      const auto cam = r.Camera();
      dinemo::Canvas canvas(img.width, img.height, img.pixels);
      const dinemo::Rigid3d T_est = dinemo::ViewpointToPose(it->second.viewpoint);
      // Wireframe of the faces the estimate sees, then the axes: true dimmed, estimate bright.
      dinemo::Rasterize(mesh, T_est, cam, dinemo::RasterOptions{.barycentrics = false}, raster);
      face_visible.assign(static_cast<std::size_t>(mesh.NumFaces()), 0);
      for (const std::int32_t f : raster.face_id)
        if (f >= 0) face_visible[static_cast<std::size_t>(f)] = 1;
      dinemo::DrawWireframe(canvas, mesh, T_est, cam, {80, 255, 255}, 0.45f, &face_visible);
      dinemo::DrawAxes(canvas, r.T_cam_obj(), cam, 0.3, 0.45);
      dinemo::DrawAxes(canvas, T_est, cam, 0.3, 1.0);
      dinemo::io::WritePng(staging / ("pose_" + r.id + ".png"), dinemo::io::Image{img.width, img.height, 3, canvas.rgb});
      ++drawn;
    }
  });
  std::cout << "wrote " << drawn << " overlays to " << a.out << "\n";
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--dataset", a->dataset, "Image dataset folder")->required()->check(CLI::ExistingDirectory);
  sub.add_option("--predictions", a->predictions, "predictions.jsonl")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--mesh", a->mesh, "Neural mesh (.glb) whose mesh is drawn")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--out", a->out, "Output folder (new or empty): pose_ID.png per drawn record")->required();
  sub.add_flag("--force", a->force, "Replace the overlays already in --out");
  sub.add_option("--limit", a->limit, "At most N pictures")->check(dinemo::cli::IntegerIn(1, 1 << 20))->capture_default_str();
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"overlay", "Draw estimated poses (mesh + estimated vs true axes) on images",
                                        &Setup};
}  // namespace dinemo::cli::cmd_overlay
