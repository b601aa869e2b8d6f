#pragma once
/// \file
/// The training loop of a neural mesh: minibatches of images with (pseudo-)labelled vertex
/// positions, the part-contrastive loss, Adam on the banks (and head) or NeMo's momentum update.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <span>
#include <type_traits>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/train/contrastive_types.hpp"
#include "dinemo/train/optimizers.hpp"
#include "dinemo/train/part_contrastive_loss.hpp"
#include "dinemo/train/pseudo_labels.hpp"

namespace dinemo::train {

/// One training image held in memory: its frozen features and its labels.
struct TrainingExample {
  FeatureMap<float> features;                 ///< h×w×D_in
  std::vector<float> vertex_xy;               ///< 2N image-pixel positions (NaN = unlabelled)
  std::vector<std::uint8_t> visible;          ///< N, 1 = positive in this image
  std::vector<std::int32_t> background_pixels;  ///< feature pixels off the object

  [[nodiscard]] ContrastiveSample<float> Sample() const {
    return {features.View(), features.stride() > 0 ? features.stride() : 8, vertex_xy, visible,
            background_pixels};
  }
};

/// Labels of an example from pseudo-labels: every labelled vertex is a positive.
inline void SetLabels(TrainingExample& ex, const PseudoLabels& labels) {
  ex.vertex_xy = labels.positions;
  ex.visible.resize(labels.scores.size());
  for (std::size_t j = 0; j < labels.scores.size(); ++j) ex.visible[j] = std::isfinite(labels.scores[j]);
}

/// `count` feature pixels off the object (mask byte 0), drawn without replacement, seeded.
[[nodiscard]] inline std::vector<std::int32_t> SampleBackgroundPixels(const std::vector<std::uint8_t>& mask,
                                                                      int count, std::uint32_t seed) {
  std::vector<std::int32_t> bg;
  for (std::size_t p = 0; p < mask.size(); ++p)
    if (!mask[p]) bg.push_back(static_cast<std::int32_t>(p));
  std::mt19937 rng(seed);
  std::shuffle(bg.begin(), bg.end(), rng);
  if (static_cast<int>(bg.size()) > count) bg.resize(static_cast<std::size_t>(count));
  std::sort(bg.begin(), bg.end());
  return bg;
}

struct TrainingOptions {
  int epochs = 20;
  int batch_size = 16;
  PartContrastiveOptions loss;
  AdamOptions adam{.learning_rate = 0.01};
  /// NeMo's momentum update of the banks instead of gradients (Adam then trains only a head).
  bool momentum_update = false;
  MomentumOptions momentum;
  std::uint32_t seed = 1;  ///< minibatch order

  void Check() const {
    DINEMO_CHECK(epochs >= 0, "TrainingOptions::epochs must be >= 0, got ", epochs);
    DINEMO_CHECK(batch_size >= 1, "TrainingOptions::batch_size must be >= 1, got ", batch_size);
    loss.Check("TrainingOptions::loss");
    adam.Check("TrainingOptions::adam");
    momentum.Check("TrainingOptions::momentum");
    DINEMO_CHECK(!momentum_update || loss.bank_gradients == false,
                 "TrainingOptions: momentum_update needs loss.bank_gradients = false");
  }
};

/// One optimiser step's record (for loss curves).
struct TrainingStep {
  int epoch = 0;
  int step = 0;  ///< global step, from 0
  LossTerms terms;
};

/// Trains `params` in place, epochs [first_epoch, options.epochs). `on_step(const TrainingStep&)`
/// or `on_step(const TrainingStep&, const ContrastiveParameters<float>&)` is called after every
/// step (log, progress bar, checkpoint); returning false stops training early. Resuming at
/// `first_epoch` restarts Adam's moments (they are not part of a checkpoint).
template <typename OnStep>
void Train(ContrastiveParameters<float>& params, std::span<const TrainingExample> data,
           const TrainingOptions& options, OnStep&& on_step, int first_epoch = 0) {
  options.Check();
  params.Check("Train");
  DINEMO_CHECK(!data.empty(), "Train: no training examples");
  PartContrastiveLoss<float> loss(options.loss);
  AdamOptimizer<float> adam(options.adam);
  MomentumBankUpdate<float> momentum(options.momentum);
  ContrastiveGradients<float> grads;
  std::vector<std::size_t> order(data.size());
  std::vector<ContrastiveSample<float>> batch;
  batch.reserve(static_cast<std::size_t>(options.batch_size));
  int step = first_epoch * static_cast<int>((data.size() + options.batch_size - 1) / options.batch_size);
  for (int epoch = first_epoch; epoch < options.epochs; ++epoch) {
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::mt19937 rng(options.seed + static_cast<std::uint32_t>(epoch));
    std::shuffle(order.begin(), order.end(), rng);
    for (std::size_t b = 0; b < order.size(); b += static_cast<std::size_t>(options.batch_size)) {
      batch.clear();
      for (std::size_t k = b; k < std::min(order.size(), b + static_cast<std::size_t>(options.batch_size)); ++k)
        batch.push_back(data[order[k]].Sample());
      TrainingStep rec{epoch, step++, loss.Evaluate(params, batch, &grads)};
      if (options.momentum_update) momentum.Update(params, batch, loss);
      adam.Step(params, grads);
      bool go = true;
      if constexpr (std::is_invocable_v<OnStep, const TrainingStep&, const ContrastiveParameters<float>&>) {
        go = on_step(static_cast<const TrainingStep&>(rec), static_cast<const ContrastiveParameters<float>&>(params));
      } else {
        go = on_step(static_cast<const TrainingStep&>(rec));
      }
      if (!go) return;
    }
  }
}

/// The untrained baseline: each vertex's feature is the normalised mean of its template-view
/// features over the views where it is visible (zero rows stay zero for never-seen vertices
/// and are replaced by the mean of all seen vertices, so every row is a unit vector).
[[nodiscard]] inline RowMatrixf BaselineVertexFeatures(const TemplateFeatures& templ) {
  const Eigen::Index N = templ.num_vertices, D = templ.Dim();
  RowMatrixf out = RowMatrixf::Zero(N, D);
  for (int v = 0; v < templ.NumViews(); ++v)
    for (Eigen::Index i = 0; i < N; ++i)
      if (templ.visible[static_cast<std::size_t>(v) * N + i]) out.row(i) += templ.features.row(v * N + i);
  Eigen::RowVectorXf mean = out.colwise().sum();
  DINEMO_CHECK(mean.norm() > 0, "BaselineVertexFeatures: no vertex is visible in any view");
  mean.normalize();
  for (Eigen::Index i = 0; i < N; ++i) {
    const float n = out.row(i).norm();
    out.row(i) = n > 0 ? Eigen::RowVectorXf(out.row(i) / n) : mean;
  }
  return out;
}

}  // namespace dinemo::train
