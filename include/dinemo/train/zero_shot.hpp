#pragma once
/// \file
/// Zero-shot neural mesh learning (DINeMo): labels for every training image from the template
/// views (raw or bidirectional pseudo-correspondences), from true poses (the oracle), or none (the
/// template-view baseline), then part-contrastive training.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/train/contrastive_types.hpp"
#include "dinemo/train/pseudo_labels.hpp"
#include "dinemo/train/trainer.hpp"

namespace dinemo::train {

enum class LabelSource {
  kBaseline,       ///< no training: vertex features straight from the template views
  kRaw,            ///< raw nearest-vertex pseudo-labels
  kBidirectional,  ///< DINeMo: orientation vote + invisible-vertex penalty
  kOracle,         ///< projections under the true pose (an upper bound)
};

[[nodiscard]] inline LabelSource ParseLabelSource(std::string_view s) {
  if (s == "baseline") return LabelSource::kBaseline;
  if (s == "raw") return LabelSource::kRaw;
  if (s == "bidirectional" || s == "dinemo") return LabelSource::kBidirectional;
  if (s == "oracle") return LabelSource::kOracle;
  Fail("labels: expected baseline, raw, bidirectional or oracle, got '", s, "'");
}

/// One unlabeled training image at feature resolution.
struct ZeroShotImage {
  std::string id;
  FeatureMap<float> features;            ///< h×w×D from the frozen extractor
  std::vector<std::uint8_t> mask;        ///< h·w, 1 = object (empty: every pixel is a candidate)
  PinholeCamerad camera;                 ///< of the image (pixels); features at camera.FeatureMap(stride)
  std::optional<Rigid3d> T_cam_obj;      ///< truth, only for the oracle and for measuring labels
};

struct ZeroShotOptions {
  LabelSource labels = LabelSource::kBidirectional;
  PseudoLabelOptions pseudo;
  TrainingOptions training;
  int num_background = 32;     ///< size K of the background bank
  int background_per_image = 5;
  std::uint32_t seed = 1;

  void Check() const {
    pseudo.Check();
    training.Check();
    DINEMO_CHECK(num_background >= 1, "ZeroShotOptions::num_background must be >= 1");
    DINEMO_CHECK(background_per_image >= 0, "ZeroShotOptions::background_per_image must be >= 0");
  }
};

/// Labels of one image as a TrainingExample.
[[nodiscard]] inline TrainingExample LabelImage(const ZeroShotImage& im, const TriangleMesh<double>& template_mesh,
                                                const PseudoLabeller* labeller, PseudoLabelWorkspace& ws,
                                                const ZeroShotOptions& o, std::uint32_t seed,
                                                PseudoLabels* labels_out = nullptr) {
  TrainingExample ex;
  ex.features = im.features;
  const std::vector<std::uint8_t>* mask = im.mask.empty() ? nullptr : &im.mask;
  if (o.labels == LabelSource::kOracle) {
    DINEMO_CHECK(im.T_cam_obj.has_value(), "LabelImage: the oracle needs the true pose of image '", im.id, "'");
    const int stride = im.features.stride() > 0 ? im.features.stride() : 8;
    RasterBuffers raster;
    Rasterize(template_mesh, *im.T_cam_obj, im.camera.FeatureMap(stride), RasterOptions{.barycentrics = false}, raster);
    VisibleVerticesByFaces(raster, template_mesh, ex.visible);
    ex.vertex_xy.resize(2 * static_cast<std::size_t>(template_mesh.NumVertices()));
    const int fw = im.features.width(), fh = im.features.height();
    for (Eigen::Index i = 0; i < template_mesh.NumVertices(); ++i) {
      const Eigen::Vector2d uv = im.camera.Project(Eigen::Vector3d(*im.T_cam_obj * template_mesh.Vertex(i)));
      ex.vertex_xy[2 * static_cast<std::size_t>(i)] = static_cast<float>(uv.x());
      ex.vertex_xy[2 * static_cast<std::size_t>(i) + 1] = static_cast<float>(uv.y());
      // The cuboid is larger than the object in places: a vertex whose projection lands off the
      // object (mask) would teach its feature the background, so it is no positive.
      const int c = static_cast<int>(std::floor(uv.x() / stride)), r = static_cast<int>(std::floor(uv.y() / stride));
      const bool on_object = c >= 0 && r >= 0 && c < fw && r < fh &&
                             (im.mask.empty() || im.mask[static_cast<std::size_t>(r) * fw + c]);
      if (!on_object) ex.visible[static_cast<std::size_t>(i)] = 0;
    }
  } else {
    DINEMO_CHECK(labeller != nullptr, "LabelImage: pseudo-labels need a labeller");
    const PseudoLabels labels = labeller->Label(im.features, mask, ws);
    SetLabels(ex, labels);
    if (labels_out) *labels_out = labels;
  }
  if (mask) ex.background_pixels = SampleBackgroundPixels(im.mask, o.background_per_image, seed);
  return ex;
}

/// The images whose mask has no object pixel (at the feature map's resolution): they add no label
/// to training. An image without a mask counts every pixel as a candidate and is not among them.
/// A mask of another size than its feature map is refused.
[[nodiscard]] inline std::vector<const ZeroShotImage*> ImagesWithoutObject(const std::vector<ZeroShotImage>& images) {
  std::vector<const ZeroShotImage*> out;
  for (const auto& im : images) {
    DINEMO_CHECK(im.mask.empty() || im.mask.size() == im.features.NumPixels(), "ImagesWithoutObject: the mask of image '",
                 im.id, "' has ", im.mask.size(), " pixels, its feature map ", im.features.NumPixels());
    if (!im.mask.empty() && std::all_of(im.mask.begin(), im.mask.end(), [](std::uint8_t m) { return m == 0; }))
      out.push_back(&im);
  }
  return out;
}

/// The background bank: `count` unit features from off-object pixels of the images (seeded).
[[nodiscard]] inline RowMatrixf SampleBackgroundBank(const std::vector<ZeroShotImage>& images, int count,
                                                     std::uint32_t seed) {
  DINEMO_CHECK(!images.empty(), "SampleBackgroundBank: no images");
  std::mt19937 rng(seed);
  const Eigen::Index D = images.front().features.dim();
  RowMatrixf bank(count, D);
  for (int k = 0; k < count; ++k) {
    const auto& im = images[rng() % images.size()];
    std::vector<std::size_t> bg;
    for (std::size_t p = 0; p < im.features.NumPixels(); ++p)
      if (im.mask.empty() || !im.mask[p]) bg.push_back(p);
    DINEMO_CHECK(!bg.empty(), "SampleBackgroundBank: image '", im.id, "' has no background pixel");
    const auto row = im.features.Matrix().row(static_cast<Eigen::Index>(bg[rng() % bg.size()]));
    const float n = row.norm();
    bank.row(k) = n > 0 ? Eigen::RowVectorXf(row / n) : Eigen::RowVectorXf::Unit(D, k % D);
  }
  return bank;
}

/// Pseudo-label quality against the true poses (images without truth are skipped).
struct LabelQualityReport {
  PseudoLabelQuality raw, bidirectional;            ///< all images
  PseudoLabelQuality raw_side, bidirectional_side;  ///< near-side views: |azimuth − 90°| or |azimuth − 270°| < 30°
  int images = 0, side_images = 0;
  int vote_correct = 0;   ///< images whose voted azimuth bin is the true pose's bin
  int vote_adjacent = 0;  ///< … or a neighbouring bin
  int vote_flipped = 0;   ///< … or the opposite bin (front/back confusion)
  int vote_ambiguous = 0;          ///< images whose vote was front/back-ambiguous (PseudoLabels::orientation_ambiguous)
  int vote_ambiguous_flipped = 0;  ///< … of those, ending in the opposite bin (after the re-match's decision)
  int vote_overruled = 0;          ///< … of those, where the re-match took the bin opposite the vote's winner
};

/// Measures raw vs bidirectional pseudo-labels on `images` (8 px tolerance in image pixels).
[[nodiscard]] inline LabelQualityReport MeasurePseudoLabels(const std::vector<ZeroShotImage>& images,
                                                            const TriangleMesh<double>& template_mesh,
                                                            const TemplateFeatures& templ,
                                                            const PseudoLabelOptions& options,
                                                            double tolerance_px = 8.0) {
  PseudoLabelOptions raw_o = options, bi_o = options;
  raw_o.bidirectional = false;
  bi_o.bidirectional = true;
  const PseudoLabeller raw(templ, raw_o), bi(templ, bi_o);
  PseudoLabelWorkspace ws;
  LabelQualityReport r;
  const auto add = [](PseudoLabelQuality& a, const PseudoLabelQuality& b) {
    a.labelled += b.labelled;
    a.correct += b.correct;
    a.mirrored += b.mirrored;
    a.mirrored_close += b.mirrored_close;
  };
  for (const auto& im : images) {
    if (!im.T_cam_obj) continue;
    const std::vector<std::uint8_t>* mask = im.mask.empty() ? nullptr : &im.mask;
    const int stride = im.features.stride() > 0 ? im.features.stride() : 8;
    const auto q_raw = EvaluatePseudoLabels(raw.Label(im.features, mask, ws), template_mesh, *im.T_cam_obj,
                                            im.camera, stride, tolerance_px);
    const PseudoLabels bi_labels = bi.Label(im.features, mask, ws);
    const auto q_bi = EvaluatePseudoLabels(bi_labels, template_mesh, *im.T_cam_obj, im.camera, stride, tolerance_px);
    const int B = options.num_azimuth_bins;
    const int d = ((bi_labels.voted_bin - bi.AzimuthBin(PoseToViewpoint(*im.T_cam_obj).azimuth)) % B + B) % B;
    const bool flipped = B % 2 == 0 && d == B / 2;
    r.vote_correct += d == 0;
    r.vote_adjacent += d == 1 || d == B - 1;
    r.vote_flipped += flipped;
    r.vote_ambiguous += bi_labels.orientation_ambiguous;
    r.vote_ambiguous_flipped += bi_labels.orientation_ambiguous && flipped;
    r.vote_overruled += bi_labels.vote_overruled;
    add(r.raw, q_raw);
    add(r.bidirectional, q_bi);
    ++r.images;
    const double az = PoseToViewpoint(*im.T_cam_obj).azimuth * 180.0 / std::numbers::pi;
    if (std::abs(az - 90.0) < 30.0 || std::abs(az - 270.0) < 30.0) {
      add(r.raw_side, q_raw);
      add(r.bidirectional_side, q_bi);
      ++r.side_images;
    }
  }
  return r;
}

/// The neural mesh of trained `params` on `template_mesh`: the banks as unit rows
/// (WriteBanksToNeuralMesh). What LearnNeuralMesh returns, and what a training checkpoint holds.
[[nodiscard]] inline NeuralMesh<float> NeuralMeshFromBanks(const TriangleMesh<double>& template_mesh,
                                                           const ContrastiveParameters<float>& params,
                                                           std::string category) {
  NeuralMesh<float> nm;
  nm.mesh = template_mesh.Cast<float>();
  nm.category = std::move(category);
  WriteBanksToNeuralMesh(params, nm);
  return nm;
}

/// Learns a neural mesh from `images`. `on_step` as in Train (not called for the baseline).
/// `resume` (the TrainingState of an interrupted run with the same images and options, taken at
/// the end of an epoch, e.g. restored from a checkpoint) continues that run: the result is bit for
/// bit the one of the run that never stopped.
template <typename OnStep>
[[nodiscard]] NeuralMesh<float> LearnNeuralMesh(const std::vector<ZeroShotImage>& images,
                                                const TriangleMesh<double>& template_mesh,
                                                const TemplateFeatures& templ, const ZeroShotOptions& o,
                                                OnStep&& on_step, std::string category = "object",
                                                const TrainingState* resume = nullptr) {
  o.Check();
  DINEMO_CHECK(!images.empty(), "LearnNeuralMesh: no images");
  DINEMO_CHECK(templ.num_vertices == template_mesh.NumVertices(), "LearnNeuralMesh: template features are for ",
               templ.num_vertices, " vertices, the mesh has ", template_mesh.NumVertices());
  // Without a single object pixel in any mask there is nothing to learn from: refused, rather
  // than a run that trains nothing and reports success.
  const auto empty = ImagesWithoutObject(images);
  DINEMO_CHECK(empty.empty() || empty.size() < images.size(), "LearnNeuralMesh: the masks of all ", images.size(),
               " images have no object pixel at the feature maps' resolution (the first: '", images.front().id, "')");
  TrainingState state;
  if (resume) {
    const auto& p = resume->params;
    DINEMO_CHECK(p.NumVertices() == template_mesh.NumVertices() && p.FeatureDim() == templ.Dim() &&
                     p.NumBackground() == o.num_background && !p.HasHead(),
                 "LearnNeuralMesh: the state to resume has ", p.NumVertices(), " vertices of D = ", p.FeatureDim(),
                 ", a background bank of ", p.NumBackground(), p.HasHead() ? " and a head" : "", "; expected ",
                 template_mesh.NumVertices(), " of D = ", templ.Dim(), " and ", o.num_background, " without a head");
    // With bank gradients Adam steps both banks at every step: a state without their moments
    // would continue with fresh ones, which is another run.
    if (o.labels != LabelSource::kBaseline && o.training.loss.bank_gradients && resume->step > 0)
      for (std::size_t slot = 0; slot < (p.NumBackground() > 0 ? 2u : 1u); ++slot)
        DINEMO_CHECK(slot < resume->adam.size() && resume->adam[slot].step == resume->step,
                     "LearnNeuralMesh: the state to resume has taken ", resume->step, " steps, but Adam's state of the ",
                     slot == 0 ? "vertex" : "background", " bank has taken ",
                     slot < resume->adam.size() ? resume->adam[slot].step : 0, " (no optimiser state: another run)");
    state = *resume;
  } else {
    state.params.vertex_bank = BaselineVertexFeatures(templ);
    state.params.background_bank = SampleBackgroundBank(images, o.num_background, o.seed);
  }
  if (o.labels != LabelSource::kBaseline) {
    PseudoLabelOptions po = o.pseudo;
    po.bidirectional = o.labels == LabelSource::kBidirectional;
    std::optional<PseudoLabeller> labeller;
    if (o.labels != LabelSource::kOracle) labeller.emplace(templ, po);
    PseudoLabelWorkspace ws;
    std::vector<TrainingExample> examples;
    examples.reserve(images.size());
    // Labels and background samples are seeded per image, so a resume draws the same ones.
    for (std::size_t i = 0; i < images.size(); ++i)
      examples.push_back(LabelImage(images[i], template_mesh, labeller ? &*labeller : nullptr, ws, o,
                                    o.seed + static_cast<std::uint32_t>(i)));
    Train(state, examples, o.training, on_step);
  }
  return NeuralMeshFromBanks(template_mesh, state.params, std::move(category));
}

}  // namespace dinemo::train
