// dinemo estimate: render-and-compare pose estimation for one image or a dataset.
#include <iostream>
#include <utility>

#include "backbone.hpp"
#include "cli_util.hpp"
#include "command.hpp"
#include "progress.hpp"
#include "shown_reads.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/predictions_io.hpp"
#include "dinemo/io/record_input.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_estimate {
namespace fs = std::filesystem;
using Estimator = dinemo::PoseEstimator<float, Eigen::Dynamic>;

struct Args {
  std::string mesh, features, image, mask, camera, dataset, out;
  bool channels_first = false, no_mask = false, linear_gain = false, refine_confusions = false;
  bool polish_all = false;
  std::string likelihood = "dinemo", optimizer = "ceres", cost = "vertex-score", init = "vertex-score";
  std::string vs_minimizer = "bfgs";
  int threads = 1, refine = 1, limit = 0, levels = 3, polish = Estimator::Options{}.dense_polish_iterations;
  int init_stride = Estimator::Options{}.init_vertex_stride;
  int polish_top = Estimator::Options{}.polished_hypotheses;
  int polish_stall = Estimator::Options{}.runner_up_stall_limit;
  double probe = Estimator::Options{}.viewpoint_probe_degrees;
  int probe_rounds = Estimator::Options{}.viewpoint_probe_rounds;
  double distance_reset = Estimator::Options{}.distance_reset_factor;
  bool polish_silhouette = Estimator::Options{}.silhouette_polish;
  int descent = Estimator::Options{}.coarse_descent_steps;
  double descent_step = Estimator::Options{}.coarse_descent_degrees;
  dinemo::cli::BackboneArgs backbone;
};

// Features from a .npy (camera in feature pixels) or from an image through the --backbone
// extractor (camera in image pixels), masks brought to the feature map.
dinemo::io::FeatureInputOptions InputOptions(const Args& a, dinemo::AnyExtractor& extractor) {
  auto o = dinemo::cli::ExtractorInputOptions(extractor);
  o.use_mask = !a.no_mask;
  o.channels_first = a.channels_first;
  return o;
}

Estimator::Options MakeOptions(const Args& a) {
  Estimator::Options o;
  if (a.likelihood == "nemo") o.likelihood.variant = dinemo::LikelihoodVariant::kNemo;
  else if (a.likelihood == "dinemo") o.likelihood.variant = dinemo::LikelihoodVariant::kDinemo;
  else dinemo::Fail("estimate --likelihood: expected nemo or dinemo, got '", a.likelihood, "'");
  if (a.optimizer == "ceres") o.optimizer = dinemo::Optimizer::kCeres;
  else if (a.optimizer == "adam") o.optimizer = dinemo::Optimizer::kAdam;
  else dinemo::Fail("estimate --optimizer: expected ceres or adam, got '", a.optimizer, "'");
  if (a.cost == "vertex-score") o.cost = dinemo::RefinementCost::kVertexScore;
  else if (a.cost == "dense") o.cost = dinemo::RefinementCost::kDense;
  else if (a.cost == "vertex-feature") o.cost = dinemo::RefinementCost::kVertexFeature;
  else dinemo::Fail("estimate --cost: expected vertex-score, dense or vertex-feature, got '", a.cost, "'");
  if (a.init == "vertex-score") o.init_scoring = dinemo::InitScoring::kVertexScore;
  else if (a.init == "dense") o.init_scoring = dinemo::InitScoring::kDense;
  else dinemo::Fail("estimate --init: expected vertex-score or dense, got '", a.init, "'");
  o.pyramid_levels = a.levels;
  o.num_threads = a.threads;
  o.num_refine = a.refine;
  o.dense_polish_iterations = a.polish;
  o.refine_confusions = a.refine_confusions;
  o.polished_hypotheses = a.polish_all ? a.refine : a.polish_top;
  o.runner_up_stall_limit = a.polish_stall;
  o.viewpoint_probe_degrees = a.probe;
  o.viewpoint_probe_rounds = a.probe_rounds;
  o.distance_reset_factor = a.distance_reset;
  o.silhouette_polish = a.polish_silhouette;
  o.coarse_descent_steps = a.descent;
  o.coarse_descent_degrees = a.descent_step;
  o.init_vertex_stride = a.init_stride;
  o.clamp_unmasked_gain = !a.linear_gain;
  if (a.vs_minimizer == "bfgs") o.vertex_score_minimizer = dinemo::VertexScoreMinimizer::kBfgs;
  else if (a.vs_minimizer == "lm") o.vertex_score_minimizer = dinemo::VertexScoreMinimizer::kLevenbergMarquardt;
  else dinemo::Fail("estimate --vs-minimizer: expected bfgs or lm, got '", a.vs_minimizer, "'");
  return o;
}

dinemo::io::PosePrediction ToPrediction(const std::string& id, const dinemo::PoseEstimate& e) {
  return {id,           e.viewpoint,    e.score, {e.covariance[0], e.covariance[1], e.covariance[2]},
          e.iterations, e.milliseconds, std::string(dinemo::ToString(e.status))};
}

// An estimate the inputs did not determine is kept, flagged in its "status", and named here.
void WarnIfDegenerate(const dinemo::io::PosePrediction& p) {
  if (p.status != "ok")
    std::cerr << "dinemo estimate: warning: " << p.id << ": " << p.status
              << ": the inputs do not determine the pose (its \"status\" says so)\n";
}

// --descent and --polish-silhouette run only where a mask is given
// (PoseEstimatorOptions::coarse_descent_steps, silhouette_polish): say so where one was asked
// for and could not run.
void WarnIfMaskOnlyUnmasked(const Args& a, std::size_t unmasked, std::size_t total) {
  if (unmasked == 0) return;
  const std::pair<bool, const char*> mask_only[] = {{a.descent > 0, "--descent"},
                                                    {a.polish_silhouette, "--polish-silhouette"}};
  for (const auto& [asked, flag] : mask_only)
    if (asked)
      std::cerr << "dinemo estimate: warning: " << flag << " runs only with a mask, and " << unmasked << " of " << total
                << (total == 1 ? " input has" : " inputs have") << " none" << (a.no_mask ? " (--no-mask)" : "")
                << ": there the estimate is the one without it\n";
}

// The map must have the mesh's feature dimension; the estimator would say so without naming the
// file or the mesh.
void CheckFeatureDim(const dinemo::FeatureMap<float>& features, const dinemo::NeuralMesh<float>& nm,
                     const std::string& features_source, const std::string& mesh) {
  DINEMO_CHECK(features.dim() == nm.FeatureDim(), features_source, ": features of dimension ", features.dim(),
               ", but the neural mesh ", mesh, " has dimension ", nm.FeatureDim(),
               " (features from another backbone, or --channels-first wrong?)");
}

void RunOne(const Args& a, const dinemo::PinholeCamerad& cam, Estimator& estimator, const dinemo::NeuralMesh<float>& nm, const std::string& mesh,
            dinemo::AnyExtractor& extractor) {
  // Without W,H the size is the map's or the image's; with them, it must be.
  const auto in = dinemo::io::LoadFeatureInput({a.features, a.image, a.mask}, cam, InputOptions(a, extractor),
                                               "estimate --camera");
  CheckFeatureDim(in.features, nm, a.image.empty() ? a.features : a.image + " (through --backbone)", mesh);
  const auto est = estimator.Estimate(nm, in.features, in.feature_camera, in.mask ? &*in.mask : nullptr);
  const auto p = ToPrediction(fs::path(a.image.empty() ? a.features : a.image).stem().string(), est);
  WarnIfDegenerate(p);
  WarnIfMaskOnlyUnmasked(a, in.mask ? 0 : 1, 1);
  if (a.out.empty()) std::cout << dinemo::io::SerializePrediction(p) << "\n";
  else {
    if (fs::path(a.out).has_parent_path()) fs::create_directories(fs::path(a.out).parent_path());
    dinemo::io::WritePredictions(a.out, std::span(&p, 1));
  }
}

void RunDataset(const Args& a, Estimator& estimator, const dinemo::NeuralMesh<float>& nm, const std::string& mesh,
                dinemo::AnyExtractor& extractor, const dinemo::Dataset& ds) {
  const fs::path dir(a.dataset);
  std::vector<dinemo::io::PosePrediction> out;
  const std::size_t n = a.limit > 0 ? std::min<std::size_t>(ds.records.size(), a.limit) : ds.records.size();
  auto options = InputOptions(a, extractor);
  options.channels_first = false;  // the layout's feature files are (H, W, D)
  dinemo::cli::ProgressBar bar("estimate", n);
  std::size_t unmasked = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& r = ds.records[i];
    const auto in = dinemo::io::LoadRecordInput(ds, r, options);
    CheckFeatureDim(in.features, nm,
                    r.features.empty() ? ds.Resolve(r.image).string() + " (through --backbone)"
                                       : ds.Resolve(r.features).string(),
                    mesh);
    const auto est = estimator.Estimate(nm, in.features, in.feature_camera, in.mask ? &*in.mask : nullptr);
    unmasked += !in.mask;
    out.push_back(ToPrediction(r.id, est));
    WarnIfDegenerate(out.back());
    bar.Update(i + 1);
  }
  bar.Finish();
  WarnIfMaskOnlyUnmasked(a, unmasked, n);
  const fs::path dst = a.out.empty() ? dir / "predictions.jsonl" : fs::path(a.out);
  if (dst.has_parent_path()) fs::create_directories(dst.parent_path());
  dinemo::io::WritePredictions(dst, out);
  double ms = 0;
  for (const auto& p : out) ms += p.time_ms;
  std::cout << "estimated " << out.size() << " poses (" << (out.empty() ? 0.0 : ms / out.size())
            << " ms/image) -> " << dst.string() << "\n";
}

void Run(const Args& a) {
  const bool batch = !a.dataset.empty();
  DINEMO_CHECK(batch != (!a.features.empty() || !a.image.empty()),
               "estimate: give either --dataset DIR or one of --features F.npy / --image IMG");
  DINEMO_CHECK(a.features.empty() || a.image.empty(), "estimate: give --features or --image, not both");
  DINEMO_CHECK(batch || !a.camera.empty(), "estimate: --camera fx,fy,cx,cy[,W,H] is required for one image");
  DINEMO_CHECK(!batch || (a.camera.empty() && a.mask.empty() && !a.channels_first),
               "estimate: --camera, --mask and --channels-first are for one image; with --dataset every record ",
               "names its camera, mask and (H, W, D) features");
  // Parsed before the mesh is read.
  const auto camera = batch ? dinemo::PinholeCamerad{} : dinemo::cli::ParseCamera(a.camera, "estimate --camera");
  std::string mesh = a.mesh;
  if (mesh.empty() && batch) mesh = (fs::path(a.dataset) / "neural_mesh.glb").string();
  DINEMO_CHECK(!mesh.empty(), "estimate: --mesh N.glb is required");
  // The output target is checked before any pose is computed.
  if (!a.out.empty()) dinemo::io::CheckOutputFile(a.out, "estimate --out");
  else if (batch) dinemo::io::CheckOutputFile(fs::path(a.dataset) / "predictions.jsonl", "estimate --dataset");
  const auto nm = dinemo::cli::LoadNeuralMeshShown(mesh);
  Estimator estimator(MakeOptions(a));
  dinemo::AnyExtractor extractor = dinemo::cli::MakeBackbone(a.backbone);
  dinemo::Dataset ds;
  if (batch) {
    ds = dinemo::io::ReadDataset(a.dataset);
    dinemo::io::ProtectDatasetInputs(ds);
    // Again, now that the dataset's files are known inputs: none of them may be the output.
    dinemo::io::CheckOutputFile(a.out.empty() ? fs::path(a.dataset) / "predictions.jsonl" : fs::path(a.out),
                                a.out.empty() ? "estimate --dataset" : "estimate --out");
  }
  // Features the backbone computes must be the mesh's kind; precomputed .npy maps are the
  // user's responsibility.
  const bool from_images = !a.image.empty() || std::any_of(ds.records.begin(), ds.records.end(),
                                                            [](const auto& r) { return r.features.empty(); });
  if (from_images) dinemo::CheckBackboneMatch(nm.backbone, extractor.Identity(), a.backbone.allow_mismatch, mesh);
  if (batch) RunDataset(a, estimator, nm, mesh, extractor, ds);
  else RunOne(a, camera, estimator, nm, mesh, extractor);
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--mesh", a->mesh, "Neural mesh (.glb); default DIR/neural_mesh.glb with --dataset");
  sub.add_option("--features", a->features, "Feature map .npy, (H, W, D) or (D, H, W) with --channels-first")
      ->check(dinemo::cli::kInputFile);
  sub.add_flag("--channels-first", a->channels_first, "The .npy is (D, H, W)");
  sub.add_option("--image", a->image, "Image (PNG/JPEG): features from --backbone")
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--mask", a->mask, "Object mask PNG (feature or image resolution)")->check(dinemo::cli::kInputFile);
  sub.add_option("--camera", a->camera, "Pinhole camera fx,fy,cx,cy[,W,H] in the pixels of --features (or of --image); W,H, when given, must be its size");
  sub.add_option("--dataset", a->dataset, "Dataset folder with annotations.jsonl")->check(CLI::ExistingDirectory);
  sub.add_option("--out", a->out, "Predictions .jsonl (default: stdout, or DIR/predictions.jsonl); an existing file is replaced")
      ->check(dinemo::cli::kOutputFile);
  sub.add_flag("--no-mask", a->no_mask, "Ignore masks");
  sub.add_option("--likelihood", a->likelihood, "nemo | dinemo")->capture_default_str();
  sub.add_option("--optimizer", a->optimizer, "ceres | adam (NeMo's 300-step baseline)")->capture_default_str();
  sub.add_option("--threads", a->threads, "Rasteriser threads")->check(dinemo::cli::kThreads)->capture_default_str();
  sub.add_option("--cost", a->cost, "Ceres refinement cost: vertex-score | dense | vertex-feature")
      ->capture_default_str();
  sub.add_option("--init", a->init, "Grid ranking: vertex-score | dense")->capture_default_str();
  sub.add_option("--levels", a->levels, "Vertex-score pyramid levels")->check(CLI::Range(1, 8))->capture_default_str();
  sub.add_option("--refine", a->refine, "Best grid hypotheses refined")->check(CLI::Range(1, 144))->capture_default_str();
  sub.add_option("--vs-minimizer", a->vs_minimizer, "Vertex-score cost: Ceres minimiser, bfgs | lm")
      ->capture_default_str();
  sub.add_option("--init-stride", a->init_stride, "Vertex-score grid ranking with every N-th template vertex")
      ->check(CLI::Range(1, 64))->capture_default_str();
  sub.add_flag("--linear-gain", a->linear_gain,
               "Vertex score without a mask: the silhouette Z's linear gain instead of the clamped one");
  sub.add_option("--polish", a->polish, "Vertex-score cost: BFGS iterations on the exact likelihood from each polished hypothesis (0: none)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  auto* top = sub.add_option("--polish-top", a->polish_top,
                              "Vertex-score cost: polish the N refined hypotheses of the best vertex scores; the "
                              "lowest exact loss wins")
                   ->check(CLI::Range(1, 144))->capture_default_str();
  sub.add_flag("--polish-all", a->polish_all, "Vertex-score cost: polish every refined hypothesis (--polish-top N of --refine N)")
      ->excludes(top);
  sub.add_option("--polish-stall", a->polish_stall,
                 "Vertex-score cost: the polishes after the vertex-score winner's end after N line searches that use "
                 "all their evaluations (0: never)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  sub.add_option("--probe", a->probe,
                 "Vertex-score cost: after the polishes, the exact loss at the winner's azimuth, elevation and "
                 "in-plane rotation moved by +-DEG degrees; a lower one is polished and wins (0: none)")
      ->check(CLI::Range(0.0, 89.0))->capture_default_str();
  sub.add_option("--probe-rounds", a->probe_rounds, "Vertex-score cost: probe rounds while a probe lowers the loss")
      ->check(CLI::Range(0, 100))->capture_default_str();
  sub.add_option("--distance-reset", a->distance_reset,
                 "Vertex-score cost: where the winner's distance is beyond F times the grid's (or below 1/F of it), "
                 "the winner moved to the grid's distance is polished and wins if its loss is lower (0: never)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const auto f = dinemo::cli::ParseFinite(text);
            return f && (*f == 0 || *f > 1) ? std::string() : "must be 0 or a finite number > 1, got " + text;
          },
          "0 or > 1"))
      ->capture_default_str();
  sub.add_flag("--polish-silhouette", a->polish_silhouette,
               "Vertex-score cost, with a mask: after each polish, a second one on the silhouette-smoothed loss, whose gradient "
               "sees the pixels the silhouette covers or uncovers; its pose is kept where the exact loss is lower");
  sub.add_option("--descent", a->descent,
                 "Vertex-score cost, with a mask: after the distance reset, up to N steps of a descent on the exact "
                 "loss by differences of --descent-step degrees (and log-distance); its pose is polished and wins if "
                 "its loss is lower (0: none)")
      ->check(CLI::Range(0, 1000))->capture_default_str();
  sub.add_option("--descent-step", a->descent_step, "Vertex-score cost: the --descent differences' first scale, degrees")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const auto f = dinemo::cli::ParseFinite(text);
            return f && *f > 0 && *f < 90 ? std::string() : "must be a number in (0, 90), got " + text;
          },
          "in (0, 90)"))
      ->capture_default_str();
  sub.add_flag("--refine-confusions", a->refine_confusions,
               "Vertex-score cost: also polish the winner's front/back and left/right confused viewpoints, "
               "as they are and refined on the vertex score; the lowest exact loss wins");
  sub.add_option("--limit", a->limit, "Only the first N records of --dataset (default: all)")
      ->check(dinemo::cli::IntegerIn(1, 1 << 30));
  dinemo::cli::AddBackboneOptions(sub, a->backbone, /*estimating=*/true);
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"estimate", "Estimate object poses by render-and-compare", &Setup};
}  // namespace dinemo::cli::cmd_estimate
