// dinemo train: zero-shot neural mesh learning on a folder of images (SynthCars or any image
// dataset in the interchange layout), with checkpoints, resume and a loss curve.
#include <algorithm>
#include <map>
#include <cctype>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "backbone.hpp"
#include "cli_util.hpp"
#include "command.hpp"
#include "progress.hpp"
#include "shown_reads.hpp"
#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/features/mask.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/checkpoint_io.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/record_input.hpp"
#include "dinemo/render/textured_shading.hpp"
#include "dinemo/train/zero_shot.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_train {
namespace fs = std::filesystem;

struct Args {
  std::string dataset, out, labels = "bidirectional", template_mesh, size = "336,128", category;
  std::vector<std::string> references;
  dinemo::cli::BackboneArgs backbone;
  int epochs = 20, batch = 16, views = 12, background = 32, bins = 12, limit = 0, threads = 1;
  double lr = 0.01, penalty = 1.0;
  double max_opposite_vote = dinemo::train::PseudoLabelOptions{}.max_opposite_vote;
  unsigned seed = 1;
  bool resume = false, no_mirror = false, rematch = false, force = false;
};

// A folder of unlabeled images without annotations.jsonl (e.g. Stanford Cars): every .jpg, .jpeg
// and .png in it (sorted by name), masks from masks/<stem>.png where present, each resized to
// `size` (W, H) with NeMo's framing assumed for the camera (f = 3000 · W / 672, centred).
std::vector<dinemo::train::ZeroShotImage> LoadImageFolder(const fs::path& dir, int limit, const std::string& size,
                                                          dinemo::AnyExtractor& extractor) {
  const auto wh = dinemo::cli::ParseDoubles(size, 2, "train --size");
  const int W = static_cast<int>(wh[0]), H = static_cast<int>(wh[1]);
  DINEMO_CHECK(wh[0] == W && wh[1] == H && W >= 8 && H >= 8 && W <= 8192 && H <= 8192,
               "train --size: expected two integers W,H in 8..8192, got '", size, "'");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return std::tolower(ch); });
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  DINEMO_CHECK(!files.empty(), dir.string(), ": no annotations.jsonl and no .jpg, .jpeg or .png images");
  if (limit > 0 && files.size() > static_cast<std::size_t>(limit)) files.resize(static_cast<std::size_t>(limit));
  const dinemo::PinholeCamerad camera{3000.0 * W / 672.0, 3000.0 * W / 672.0, 0.5 * W, 0.5 * H, W, H};
  std::vector<dinemo::train::ZeroShotImage> images;
  dinemo::cli::ProgressBar bar("features", files.size());
  for (std::size_t i = 0; i < files.size(); ++i) {
    auto img = dinemo::cli::ReadImageShown(files[i], 3);
    if (img.width != W || img.height != H) img = dinemo::io::ResizeImage(img, W, H);
    dinemo::train::ZeroShotImage z;
    z.id = files[i].stem().string();
    z.camera = camera;
    z.features = extractor.Extract(img.View());
    const fs::path mask = dir / "masks" / (files[i].stem().string() + ".png");
    if (fs::exists(mask)) {
      auto m = dinemo::cli::ReadImageShown(mask, 1);
      if (m.width != W || m.height != H) m = dinemo::io::ResizeImage(m, W, H);
      for (auto& px : m.pixels) px = px >= 128 ? 255 : 0;
      z.mask = dinemo::MaskToFeatureMap(m.pixels, W, H, z.features.width(), z.features.height());
    }
    images.push_back(std::move(z));
    bar.Update(i + 1);
  }
  return images;
}

std::vector<dinemo::train::ZeroShotImage> LoadImages(const fs::path& dir, int limit, const std::string& size,
                                                      dinemo::AnyExtractor& extractor) {
  if (!fs::exists(dir / "annotations.jsonl")) return LoadImageFolder(dir, limit, size, extractor);
  const auto ds = dinemo::io::ReadDataset(dir);
  dinemo::io::ProtectDatasetInputs(ds);  // no output of this run may replace them
  const std::size_t n = limit > 0 ? std::min<std::size_t>(ds.records.size(), limit) : ds.records.size();
  DINEMO_CHECK(n > 0, dir.string(), ": the dataset has no records");
  auto input_options = dinemo::cli::ExtractorInputOptions(extractor);
  input_options.require_image = true;
  std::vector<dinemo::train::ZeroShotImage> images;
  dinemo::cli::ProgressBar bar("features", n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& r = ds.records[i];
    auto in = dinemo::io::LoadRecordInput(ds, r, input_options);
    dinemo::train::ZeroShotImage z;
    z.id = r.id;
    z.camera = r.Camera();
    z.features = std::move(in.features);
    if (in.mask) z.mask = std::move(*in.mask);
    if (r.has_pose) z.T_cam_obj = r.T_cam_obj();
    images.push_back(std::move(z));
    bar.Update(i + 1);
  }
  return images;
}

// What a checkpoint of this run records, flag -> value: every setting that changes the model
// (not --epochs, which a resume may extend, nor --threads, which changes only the last bits and
// is recorded beside). The backbone's identity includes its weights' digest.
std::map<std::string, std::string> Provenance(const Args& a, const std::string& backbone) {
  const auto path = [](const std::string& p) { return p.empty() ? p : fs::absolute(p).lexically_normal().string(); };
  std::string references;
  for (const auto& r : a.references) references += (references.empty() ? "" : " ") + path(r);
  const auto num = [](double v) {
    std::ostringstream os;
    os << std::setprecision(17) << v;
    return os.str();
  };
  return {{"--dataset", path(a.dataset)},
          {"--labels", a.labels},
          {"--reference", references},
          {"--template", path(a.template_mesh)},
          {"--category", a.category},
          {"--backbone", backbone},
          {"--batch", std::to_string(a.batch)},
          {"--lr", num(a.lr)},
          {"--views", std::to_string(a.views)},
          {"--background", std::to_string(a.background)},
          {"--bins", std::to_string(a.bins)},
          {"--penalty", num(a.penalty)},
          {"--size", a.size},
          {"--limit", std::to_string(a.limit)},
          {"--seed", std::to_string(a.seed)},
          {"--max-opposite-vote", num(a.max_opposite_vote)},
          {"--no-mirror", a.no_mirror ? "on" : "off"},
          {"--rematch", a.rematch ? "on" : "off"}};
}

const std::initializer_list<std::string_view> kOutputMarkers = {"train.json", "checkpoint.json", "neural_mesh.glb"};

void RunTraining(const Args& a);

// --resume continues the run that owns the folder; otherwise the run needs it to itself. The
// folder is checked first and emptied only when training starts (RunTraining), so that bad input
// costs no previous model; a folder this run created is removed again if it fails before
// writing into it.
void Run(const Args& a) {
  const fs::path out(a.out);
  if (!a.resume) dinemo::io::CheckOutputFolder(out, a.force, "train --out", kOutputMarkers);
  std::error_code ec;
  const bool created = !fs::exists(out, ec);
  try {
    RunTraining(a);
  } catch (...) {
    if (created && fs::is_directory(out, ec) && fs::is_empty(out, ec)) fs::remove(out, ec);
    throw;
  }
}

void RunTraining(const Args& a) {
  const fs::path out(a.out);
  if (a.resume) fs::create_directories(out);
  dinemo::train::ZeroShotOptions o;
  o.labels = dinemo::train::ParseLabelSource(a.labels);
  o.pseudo.num_azimuth_bins = a.bins;
  o.pseudo.invisible_penalty = static_cast<float>(a.penalty);
  o.pseudo.mirror_complete = !a.no_mirror;
  o.pseudo.max_opposite_vote = static_cast<float>(a.max_opposite_vote);
  o.pseudo.rematch_ambiguous = a.rematch;
  o.training.epochs = a.epochs;
  o.training.batch_size = a.batch;
  o.training.adam.learning_rate = a.lr;
  o.training.seed = a.seed;
  // 0 = every core, as --threads means for render and estimate.
  o.training.loss.num_threads = a.threads > 0 ? a.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  o.num_background = a.background;
  o.seed = a.seed;
  o.Check();

  DINEMO_CHECK(!a.references.empty() || !a.template_mesh.empty(),
               "train: give the category's CAD model(s) with --reference MESH..., or a --template");
  dinemo::AnyExtractor extractor = dinemo::cli::MakeBackbone(a.backbone);
  const auto images = LoadImages(a.dataset, a.limit, a.size, extractor);
  if (const auto empty = dinemo::train::ImagesWithoutObject(images); !empty.empty() && empty.size() < images.size())
    std::cerr << "warning: train: " << empty.size() << " of " << images.size()
              << " images have no object pixel in their mask at the feature maps' resolution (the first: '"
              << empty.front()->id << "'); they add no labels\n";
  // The crop's exclusion radius scales with the image (NeMo's 48 px at 672 px width).
  o.training.loss.exclusion_radius_px = 48.0 * images.front().camera.width / 672.0;

  // The references (CAD models of the category, in its CAD frame) are rendered from the
  // template views for the template features; their 99% box gives the cuboid template unless
  // --template names one. Without any, the template itself is rendered, shaded and untextured.
  std::vector<dinemo::TexturedMesh> references;
  for (const auto& r : a.references) {
    references.push_back(dinemo::cli::ReadTexturedMeshShown(r));
    DINEMO_CHECK(references.back().mesh.NumVertices() > 0 && references.back().mesh.NumFaces() > 0,
                 "train --reference ", r, ": the model has no triangles to render");
  }
  std::vector<dinemo::TriangleMesh<double>> shapes;
  for (const auto& r : references) shapes.push_back(r.mesh);
  const dinemo::TriangleMesh<double> templ = a.template_mesh.empty()
                                                 ? dinemo::BuildCuboidTemplate(dinemo::CoverageBox(shapes), 1000)
                                                 : dinemo::cli::ReadMeshShown(a.template_mesh);
  if (references.empty()) {
    std::cerr << "warning: train: no --reference; the template views render the template itself, shaded and "
                 "untextured, whose features carry little of the category's appearance\n";
    references.push_back(dinemo::TexturedMesh{templ, {}, {}, {}, {}, {}});
  }
  for (std::size_t i = 0; i < a.references.size(); ++i)
    if (!references[i].HasAppearance())
      std::cerr << "warning: train: " << a.references[i] << " has no colours or textures; it renders shaded white\n";
  std::vector<dinemo::TexturedMeshRenderer> renderers;
  for (const auto& r : references) renderers.emplace_back(r);
  const auto tf = dinemo::train::BuildTemplateFeatures(templ, dinemo::train::DefaultTemplateViews(a.views),
                                                       images.front().camera, extractor,
                                                       std::span<dinemo::TexturedMeshRenderer>(renderers));
  const std::string category =
      !a.category.empty() ? a.category
                          : !a.references.empty() ? fs::path(a.references.front()).stem().string() : std::string("object");

  nlohmann::json report = {{"labels", a.labels}, {"images", images.size()}, {"template_vertices", templ.NumVertices()},
                           {"template_views", tf.NumViews()}, {"feature_dim", tf.Dim()},
                           {"backbone", extractor.Identity()}, {"references", a.references},
                           {"category", category}};
  const bool has_truth = std::any_of(images.begin(), images.end(), [](const auto& z) { return z.T_cam_obj.has_value(); });
  if (!has_truth && o.labels != dinemo::train::LabelSource::kOracle)
    std::cout << "note: the records have no poses, so the quality of the pseudo-labels is not measured\n";
  if (has_truth && (o.labels == dinemo::train::LabelSource::kRaw || o.labels == dinemo::train::LabelSource::kBidirectional)) {
    const auto q = dinemo::train::MeasurePseudoLabels(images, templ, tf, o.pseudo);
    const auto acc = [](const dinemo::train::PseudoLabelQuality& x) { return x.Accuracy(); };
    report["pseudo_labels_within_8px"] = {{"raw", acc(q.raw)}, {"bidirectional", acc(q.bidirectional)},
                                          {"raw_side_views", acc(q.raw_side)},
                                          {"bidirectional_side_views", acc(q.bidirectional_side)},
                                          {"images", q.images}, {"side_view_images", q.side_images}};
    const double per_image = q.images ? static_cast<double>(q.bidirectional.mirrored) / q.images : 0.0;
    const double mirrored_close =
        q.bidirectional.mirrored ? static_cast<double>(q.bidirectional.mirrored_close) / q.bidirectional.mirrored : 0.0;
    report["mirror_completed_labels"] = {{"per_image", per_image}, {"within_8px", mirrored_close}};
    report["orientation_vote"] = {{"correct_bin", q.vote_correct}, {"adjacent_bin", q.vote_adjacent},
                                  {"opposite_bin", q.vote_flipped}, {"bins", o.pseudo.num_azimuth_bins},
                                  {"images", q.images}, {"ambiguous", q.vote_ambiguous},
                                  {"ambiguous_opposite_bin", q.vote_ambiguous_flipped},
                                  {"ambiguous_decided_by", o.pseudo.rematch_ambiguous ? "rematch" : "raw matches kept"},
                                  {"overruled", q.vote_overruled}};
    std::cout << std::fixed << std::setprecision(3) << "pseudo-labels within 8 px: raw " << acc(q.raw)
              << ", bidirectional " << acc(q.bidirectional) << " (side views " << q.side_images << ": raw "
              << acc(q.raw_side) << ", bidirectional " << acc(q.bidirectional_side) << ")\n"
              << "orientation vote (" << o.pseudo.num_azimuth_bins << " azimuth bins): right bin " << q.vote_correct
              << ", neighbouring bin " << q.vote_adjacent << ", opposite bin " << q.vote_flipped << " of " << q.images
              << " images; front/back-ambiguous " << q.vote_ambiguous
              << (o.pseudo.rematch_ambiguous ? " (decided by the re-match, " + std::to_string(q.vote_overruled) + " overruled)"
                                             : std::string(" (raw matches kept)"))
              << ", " << q.vote_ambiguous_flipped << " of them opposite\n"
              << "mirror-completed labels: " << per_image << " per image, " << mirrored_close
              << " within 8 px of their true projection\n";
  }

  // Resume from the last checkpoint when asked and present.
  std::optional<dinemo::train::TrainingState> resume;
  int first_epoch = 0;
  std::string loss_csv = "step,epoch,loss,cross_entropy,clutter_similarity\n";
  const auto run = Provenance(a, extractor.Identity());
  const int steps_per_epoch = dinemo::train::StepsPerEpoch(images.size(), a.batch);
  const fs::path state_path = dinemo::io::CheckpointPaths(out).state;
  // A run killed while writing leaves temporaries beside its files; the resumed run owns them.
  if (a.resume)
    if (const auto n = dinemo::io::RemoveStaleTemporaries(
            out, {"checkpoint.json", "checkpoint.glb", "neural_mesh.glb", "loss.csv", "loss.png", "train.json"}))
      std::cout << "removed " << n << " temporaries of the interrupted run\n";
  if (const auto c = a.resume ? dinemo::io::ReadTrainingCheckpoint(out) : std::nullopt) {
    dinemo::io::CheckCheckpointContinues(*c, run, steps_per_epoch, out, "train --resume");
    resume = dinemo::train::ImportTrainingState({c->tensors, c->counters}, c->epoch, c->step, state_path.string());
    first_epoch = c->epoch;
    if (c->loss_csv) loss_csv = *c->loss_csv;
    std::cout << "resuming after epoch " << first_epoch << " from " << state_path.string() << "\n";
    // The loss sums its images' terms per thread, so the last bits of the model depend on it.
    if (c->threads > 0 && c->threads != o.training.loss.num_threads)
      std::cout << "note: train --resume: the checkpoint was written with --threads " << c->threads << ", this run has "
                << o.training.loss.num_threads << "; the model may differ in its last bits from an uninterrupted run "
                << "(give --threads " << c->threads << " to match it)\n";
  }
  if (!a.resume) dinemo::io::PrepareOutputFolder(out, a.force, "train --out", kOutputMarkers);
  dinemo::cli::ProgressBar bar("train", static_cast<std::size_t>(std::max(0, a.epochs - first_epoch) * steps_per_epoch));
  int done = 0;
  const auto on_step = [&](const dinemo::train::TrainingStep& s, const dinemo::train::TrainingState& state) {
    std::ostringstream row;
    row << s.step << "," << s.epoch << "," << s.terms.loss << "," << s.terms.cross_entropy << ","
        << s.terms.clutter_similarity << "\n";
    loss_csv += row.str();
    bar.Update(static_cast<std::size_t>(++done));
    if (state.step == state.epoch * steps_per_epoch) {  // end of an epoch
      auto mesh = dinemo::train::NeuralMeshFromBanks(templ, state.params, category);
      mesh.backbone = extractor.Identity();
      dinemo::io::TrainingCheckpoint c;
      c.epoch = state.epoch;
      c.step = state.step;
      c.loss_csv = loss_csv;
      c.run = run;
      c.threads = o.training.loss.num_threads;
      auto fields = dinemo::train::ExportTrainingState(state);
      c.tensors = std::move(fields.tensors);
      c.counters = std::move(fields.counters);
      dinemo::io::WriteTrainingCheckpoint(out, mesh, c);
    }
    return true;
  };
  auto nm = dinemo::train::LearnNeuralMesh(images, templ, tf, o, on_step, category, resume ? &*resume : nullptr);
  nm.backbone = extractor.Identity();
  bar.Finish();
  dinemo::io::SaveNeuralMesh(out / "neural_mesh.glb", nm);
  dinemo::io::WriteFileAtomic(out / "train.json", report.dump(1) + "\n");
  if (o.labels != dinemo::train::LabelSource::kBaseline) {
    dinemo::io::WriteFileAtomic(out / "loss.csv", loss_csv);
    // A curve needs a step: with --epochs 0 (the pseudo-labels' mesh untrained) there is none.
    const auto rows = std::count(loss_csv.begin(), loss_csv.end(), '\n') - 1;
    // One step gives an empty x range, which gnuplot widens with a warning on stderr: widen it here.
    const std::string xrange = rows == 1 ? "set xrange [0:2];" : "";
    if (rows >= 1)
      dinemo::cli::GnuplotPng(out / "loss.png",
                              "set datafile separator ','; set grid; set xlabel 'step'; set ylabel 'loss';" + xrange +
                                  "plot " + dinemo::cli::GnuplotQuoted(out / "loss.csv") +
                                  " using 1:3 skip 1 with lines lw 2 title 'loss', '' using 1:4 skip 1 with lines "
                                  "title 'cross-entropy'");
    else
      std::cout << "no loss curve: no training step was run\n";
  }
  std::cout << "trained (" << a.labels << ") on " << images.size() << " images -> " << (out / "neural_mesh.glb").string()
            << "\n";
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--dataset", a->dataset,
                 "Image dataset folder: annotations.jsonl with 'image' and 'mask', or a plain folder of "
                 ".jpg/.png images (masks/<stem>.png optional)")
      ->required()
      ->check(CLI::ExistingDirectory);
  sub.add_option("--out", a->out, "Output folder (new or empty, or the run to --resume): neural_mesh.glb, loss.csv, loss.png, checkpoints")->required();
  sub.add_option("--labels", a->labels, "bidirectional (DINeMo) | raw | oracle (true poses) | baseline")
      ->capture_default_str();
  sub.add_option("--reference", a->references,
                 "CAD model(s) of the category in its CAD frame (x width, y length, z up): OFF (vertex colours), "
                 "OBJ + MTL (Kd, map_Kd), glTF/GLB (base colour, textures, COLOR_0); rendered for the template features")
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--template", a->template_mesh, "Template mesh (default: cuboid of the references' 99% box)")
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--category", a->category, "Category name stored in the neural mesh (default: the first reference's file stem)");
  dinemo::cli::AddBackboneOptions(sub, a->backbone, /*estimating=*/false);
  sub.add_option("--epochs", a->epochs, "Epochs")->check(CLI::Range(0, 100000))->capture_default_str();
  sub.add_option("--batch", a->batch, "Images per step")->check(CLI::Range(1, 100000))->capture_default_str();
  sub.add_option("--lr", a->lr, "Adam learning rate")->check(dinemo::cli::kPositive)->capture_default_str();
  sub.add_option("--views", a->views, "Template azimuths (x 3 elevations)")->check(CLI::Range(1, 360))->capture_default_str();
  sub.add_option("--background", a->background, "Background bank size")->check(CLI::Range(1, 100000))->capture_default_str();
  sub.add_option("--bins", a->bins, "Azimuth bins of the orientation vote")->check(CLI::Range(1, 360))->capture_default_str();
  sub.add_option("--penalty", a->penalty, "Score penalty of vertices invisible from the voted orientation")
      ->check(dinemo::cli::NumberIn(0, 1e30))->capture_default_str();
  sub.add_option("--size", a->size, "W,H the images of a plain folder are resized to (camera: f = 3000 W / 672)")
      ->capture_default_str();
  sub.add_option("--limit", a->limit, "Only the first N records (default: all)")->check(dinemo::cli::IntegerIn(1, 1 << 30));
  sub.add_option("--threads", a->threads, "Loss threads (0: every core)")->check(dinemo::cli::kThreads)->capture_default_str();
  sub.add_option("--seed", a->seed, "Seed")->check(dinemo::cli::kSeed)->capture_default_str();
  sub.add_option("--max-opposite-vote", a->max_opposite_vote,
                 "Bidirectional: a vote is front/back-ambiguous where the opposite azimuth bin gets more than "
                 "this fraction of the winning bin's vote (1: never)")
      ->check(dinemo::cli::NumberIn(0, 1))->capture_default_str();
  sub.add_flag("--no-mirror", a->no_mirror, "Bidirectional: no labels for unmatched vertices from their mirror partners");
  sub.add_flag("--rematch", a->rematch,
               "Bidirectional: an image whose vote is front/back-ambiguous takes the bin (the winner or its "
               "opposite) whose re-match scores higher, instead of keeping its raw matches");
  auto* resume = sub.add_flag("--resume", a->resume,
                              "Continue the run in OUT from its last checkpoint (OUT/checkpoint.json) when present: the "
                              "same model, bit for bit, as the run that was not stopped");
  sub.add_flag("--force", a->force,
               "Replace the model already in --out: its files are deleted when training starts, after the images, "
               "the references and the labels have been read")
      ->excludes(resume);
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"train", "Learn a neural mesh zero-shot from unlabeled images", &Setup};
}  // namespace dinemo::cli::cmd_train
