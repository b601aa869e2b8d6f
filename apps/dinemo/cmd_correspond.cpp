// dinemo correspond: semantic correspondence through the neural mesh on SPair-style pairs,
// against nearest-neighbour matching of the raw features; PCK@alpha and pictures.
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "backbone.hpp"
#include "cli_util.hpp"
#include "command.hpp"
#include "progress.hpp"
#include "shown_reads.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/correspond/semantic_correspondence.hpp"
#include "dinemo/eval/draw.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/record_input.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_correspond {
namespace fs = std::filesystem;

struct Args {
  std::string dataset, mesh, out;
  int limit = 0, draw = 6;
  double alpha = 0.1;
  bool force = false;
  dinemo::cli::BackboneArgs backbone;
};

struct View {
  dinemo::io::Image image;
  dinemo::FeatureMap<float> features;
  dinemo::PinholeCamerad camera;  // image pixels
  dinemo::Rigid3d T_cam_obj;      // estimated
};

const std::initializer_list<std::string_view> kOutputs = {"correspondence.md", "correspondence.json", "pair_*.png"};

void Run(const Args& a) {
  if (!a.out.empty()) dinemo::io::CheckOutputFolder(a.out, a.force, "correspond --out", kOutputs);
  const fs::path dir(a.dataset);
  const auto ds = dinemo::io::ReadDataset(dir);
  dinemo::io::ProtectDatasetInputs(ds);  // no output of this run may replace them
  std::map<std::string, const dinemo::DatasetRecord*> by_id;
  for (const auto& r : ds.records) by_id[r.id] = &r;
  std::vector<fs::path> pair_files;
  DINEMO_CHECK(fs::is_directory(dir / "pairs"), dir.string(), ": no pairs/ folder (SPair-style pair files)");
  for (const auto& e : fs::directory_iterator(dir / "pairs"))
    if (e.path().extension() == ".json") pair_files.push_back(e.path());
  std::sort(pair_files.begin(), pair_files.end());
  if (a.limit > 0 && pair_files.size() > static_cast<std::size_t>(a.limit)) pair_files.resize(static_cast<std::size_t>(a.limit));
  DINEMO_CHECK(!pair_files.empty(), dir.string(), ": pairs/ holds no .json pair file");

  const auto nm = dinemo::cli::LoadNeuralMeshShown(a.mesh);
  const dinemo::TriangleMesh<double> mesh = nm.mesh.Cast<double>();
  dinemo::PoseEstimator<float, Eigen::Dynamic> estimator;
  dinemo::AnyExtractor extractor = dinemo::cli::MakeBackbone(a.backbone);
  dinemo::CheckBackboneMatch(nm.backbone, extractor.Identity(), a.backbone.allow_mismatch, a.mesh);
  const int stride = extractor.Stride();
  auto input_options = dinemo::cli::ExtractorInputOptions(extractor);
  input_options.require_image = true;
  input_options.keep_image = true;
  std::map<std::string, View> views;
  const auto view = [&](const std::string& id) -> const View& {
    if (auto it = views.find(id); it != views.end()) return it->second;
    const auto rit = by_id.find(id);
    DINEMO_CHECK(rit != by_id.end(), dir.string(), ": a pair names record '", id, "' that annotations.jsonl lacks");
    const auto& r = *rit->second;
    auto in = dinemo::io::LoadRecordInput(ds, r, input_options);
    View v;
    v.image = std::move(*in.image);
    v.camera = r.Camera();
    v.features = std::move(in.features);
    v.T_cam_obj =
        estimator.Estimate(nm, v.features, in.feature_camera, in.mask ? &*in.mask : nullptr).T_cam_obj;
    return views.emplace(id, std::move(v)).first->second;
  };

  dinemo::PckCounter mesh_pck{a.alpha}, nn_pck{a.alpha};
  nlohmann::json per_pair = nlohmann::json::array();
  // The outputs go to a staging folder that replaces --out at the end (io::WriteFolderAtomic):
  // an interrupted or failed run leaves the previous results as they were.
  const auto run = [&](const fs::path& dest) {
    dinemo::cli::ProgressBar bar("correspond", pair_files.size());
    for (std::size_t i = 0; i < pair_files.size(); ++i) {
      const auto pair = dinemo::io::ReadKeypointPair(pair_files[i]);
      const View& s = view(pair.src_id);
      const View& t = view(pair.trg_id);
      const dinemo::MeshTransfer transfer(mesh, s.T_cam_obj, s.camera, t.T_cam_obj, t.camera);
      std::vector<Eigen::Vector2d> pred_mesh, pred_nn, truth;
      for (std::size_t k = 0; k < pair.src_kps.size(); ++k) {
        const Eigen::Vector2d src(pair.src_kps[k][0], pair.src_kps[k][1]);
        pred_mesh.push_back(transfer.Transfer(src).target);
        pred_nn.push_back(dinemo::NearestFeatureMatch(s.features, t.features, src, stride));
        truth.emplace_back(pair.trg_kps[k][0], pair.trg_kps[k][1]);
      }
      mesh_pck.AddPair(pred_mesh, truth, pair.trg_bndbox);
      nn_pck.AddPair(pred_nn, truth, pair.trg_bndbox);
      per_pair.push_back({{"pair", pair.id}, {"keypoints", truth.size()}});
      if (!a.out.empty() && static_cast<int>(i) < a.draw) {
        // Source | target side by side; mesh transfer in green (correct) / red (wrong), truth as dots.
        const int W = s.image.width + t.image.width, H = std::max(s.image.height, t.image.height);
        dinemo::Canvas canvas(W, H, std::vector<std::uint8_t>(static_cast<std::size_t>(W) * H * 3, 0));
        for (int r = 0; r < H; ++r)
          for (int c = 0; c < W; ++c) {
            const bool left = c < s.image.width;
            const auto& im = left ? s.image : t.image;
            const int cc = left ? c : c - s.image.width;
            if (r >= im.height) continue;
            for (int k = 0; k < 3; ++k)
              canvas.rgb[(static_cast<std::size_t>(r) * W + c) * 3 + k] = im.pixels[(static_cast<std::size_t>(r) * im.width + cc) * 3 + k];
          }
        const Eigen::Vector2d shift(s.image.width, 0);
        for (std::size_t k = 0; k < truth.size(); ++k) {
          const Eigen::Vector2d src(pair.src_kps[k][0], pair.src_kps[k][1]);
          const bool ok = mesh_pck.Correct(pred_mesh[k], truth[k], pair.trg_bndbox);
          const dinemo::Colour colour = ok ? dinemo::Colour{60, 230, 60} : dinemo::Colour{240, 50, 50};
          canvas.Dot(src, 2, {255, 255, 0});
          canvas.Dot(truth[k] + shift, 2, {255, 255, 0});
          if (pred_mesh[k].allFinite()) canvas.Line(src, pred_mesh[k] + shift, colour, 0.85f);
        }
        dinemo::io::Image img{W, H, 3, canvas.rgb};
        dinemo::io::WritePng(dest / ("pair_" + pair.id + ".png"), img);
      }
      bar.Update(i + 1);
    }
    bar.Finish();
    std::ostringstream table;
    table << std::fixed << std::setprecision(1) << "| method | PCK@" << a.alpha << " per point | per image |\n|---|---|---|\n"
          << "| neural mesh (pose of both images) | " << 100 * mesh_pck.PerPoint() << " | " << 100 * mesh_pck.PerImage()
          << " |\n| nearest neighbour of raw features | " << 100 * nn_pck.PerPoint() << " | " << 100 * nn_pck.PerImage()
          << " |\n";
    std::cout << pair_files.size() << " pairs, " << mesh_pck.points << " keypoints\n" << table.str();
    if (!a.out.empty()) {
      dinemo::io::WriteFileAtomic(dest / "correspondence.md", table.str());
      const nlohmann::json summary = {{"pairs", pair_files.size()}, {"keypoints", mesh_pck.points}, {"alpha", a.alpha},
                                      {"mesh_per_point", mesh_pck.PerPoint()}, {"mesh_per_image", mesh_pck.PerImage()},
                                      {"nn_per_point", nn_pck.PerPoint()}, {"nn_per_image", nn_pck.PerImage()}};
      dinemo::io::WriteFileAtomic(dest / "correspondence.json", summary.dump(1) + "\n");
    }
  };
  if (a.out.empty()) run({});
  else dinemo::io::WriteFolderAtomic(a.out, run);
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--dataset", a->dataset, "Image dataset with pairs/*.json (e.g. from synth-cars)")
      ->required()
      ->check(CLI::ExistingDirectory);
  sub.add_option("--mesh", a->mesh, "Neural mesh (.glb)")->required()->check(dinemo::cli::kInputFile);
  sub.add_option("--alpha", a->alpha, "PCK threshold as a fraction of the target box")->check(dinemo::cli::NumberIn(0, 1))
      ->capture_default_str();
  sub.add_option("--limit", a->limit, "Only the first N pairs (default: all)")->check(dinemo::cli::IntegerIn(1, 1 << 30));
  sub.add_option("--out", a->out, "Output folder (new or empty): correspondence.json, correspondence.md, pair_ID.png");
  sub.add_flag("--force", a->force, "Replace the results already in --out");
  sub.add_option("--draw", a->draw, "Pictures of the first N pairs")->check(dinemo::cli::IntegerIn(0, 1 << 30))->capture_default_str();
  dinemo::cli::AddBackboneOptions(sub, a->backbone, /*estimating=*/true);
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"correspond", "Semantic correspondence through the neural mesh (PCK)", &Setup};
}  // namespace dinemo::cli::cmd_correspond
