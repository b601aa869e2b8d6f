#pragma once
/// \file
/// The training loop of a neural mesh: minibatches of images with (pseudo-)labelled vertex
/// positions, the part-contrastive loss, Adam on the banks (and head) or NeMo's momentum update.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numeric>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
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

/// Optimiser steps per epoch: one per minibatch of `batch_size` of `num_examples`, the last one
/// possibly short.
[[nodiscard]] inline int StepsPerEpoch(std::size_t num_examples, int batch_size) {
  DINEMO_CHECK(batch_size >= 1, "StepsPerEpoch: batch_size must be >= 1, got ", batch_size);
  return static_cast<int>((num_examples + static_cast<std::size_t>(batch_size) - 1) /
                          static_cast<std::size_t>(batch_size));
}

/// Everything training carries from one epoch into the next besides the examples and the
/// options: the parameters (bank rows raw, as Adam leaves them, not the unit rows of the mesh),
/// Adam's moments and step counts, the momentum update's next background row, and the epochs and
/// steps done. The minibatch order needs no state: epoch e is shuffled by a generator seeded with
/// options.seed + e. Train given a state from the end of an epoch (an on_step call that ends an
/// epoch, or Train's return) continues bit for bit as the run that never stopped.
struct TrainingState {
  ContrastiveParameters<float> params;
  /// AdamOptimizer::State(): slots 0..3 are vertex_bank, background_bank, head_weight, head_bias
  /// (a parameter without gradients keeps an empty slot); empty before the first step.
  std::vector<AdamSlotState<float>> adam;
  Eigen::Index momentum_next_background_row = 0;  ///< MomentumBankUpdate::next_background_row()
  int epoch = 0;                                  ///< epochs done
  int step = 0;                                   ///< optimiser steps done

  /// The parameters pass their Check, every Adam slot has the size of its parameter and at most
  /// `step` steps, and the counters are in range; otherwise dinemo::Error naming `source`.
  void Check(std::string_view source = "TrainingState") const {
    params.Check(source);
    DINEMO_CHECK(epoch >= 0 && step >= 0, source, ": epoch and step must be >= 0, got ", epoch, " and ", step);
    DINEMO_CHECK(adam.size() <= 4, source, ": Adam has ", adam.size(), " slots, the parameters 4");
    const Eigen::Index sizes[4] = {params.vertex_bank.size(), params.background_bank.size(), params.head_weight.size(),
                                   params.head_bias.size()};
    for (std::size_t i = 0; i < adam.size(); ++i) {
      const auto& s = adam[i];
      DINEMO_CHECK(s.step >= 0 && s.step <= step, source, ": Adam slot ", i, " has taken ", s.step, " steps of the ",
                   step, " done");
      DINEMO_CHECK(s.m.size() == s.v.size() && s.m.size() == (s.step > 0 ? sizes[i] : 0), source, ": Adam slot ", i,
                   " has ", s.m.size(), " and ", s.v.size(), " moments after ", s.step, " steps, its parameter ",
                   sizes[i], " values");
    }
    DINEMO_CHECK(momentum_next_background_row >= 0 &&
                     momentum_next_background_row < std::max<Eigen::Index>(params.NumBackground(), 1),
                 source, ": the next background row ", momentum_next_background_row, " is outside the bank of ",
                 params.NumBackground(), " rows");
  }
};

/// Trains `state` in place, epochs [state.epoch, options.epochs), from the parameters, moments and
/// counters it holds (a default state but for its parameters is a fresh run). state.step must be
/// state.epoch epochs of `data` in minibatches of options.batch_size. After every step `on_step`
/// is called (log, progress bar, checkpoint) as `on_step(const TrainingStep&)`,
/// `on_step(const TrainingStep&, const ContrastiveParameters<float>&)` or
/// `on_step(const TrainingStep&, const TrainingState&)`; the last form sees the whole state after
/// that step, a resumable one when the step ends an epoch (state.step == state.epoch · steps per
/// epoch). Returning false stops training; `state` then holds where it stopped.
template <typename OnStep>
void Train(TrainingState& state, std::span<const TrainingExample> data, const TrainingOptions& options,
           OnStep&& on_step) {
  options.Check();
  state.Check("Train");
  DINEMO_CHECK(!data.empty(), "Train: no training examples");
  const int steps_per_epoch = StepsPerEpoch(data.size(), options.batch_size);
  DINEMO_CHECK(state.step == state.epoch * steps_per_epoch, "Train: the state has ", state.epoch, " epochs and ",
               state.step, " steps done, but an epoch of ", data.size(), " examples in batches of ",
               options.batch_size, " is ", steps_per_epoch, " steps");
  ContrastiveParameters<float>& params = state.params;
  PartContrastiveLoss<float> loss(options.loss);
  AdamOptimizer<float> adam(options.adam);
  adam.SetState(state.adam);
  MomentumBankUpdate<float> momentum(options.momentum);
  momentum.set_next_background_row(state.momentum_next_background_row);
  // The optimisers own their state while training; it is copied back before the state is seen.
  const auto sync = [&] {
    state.adam = adam.State();
    state.momentum_next_background_row = momentum.next_background_row();
  };
  ContrastiveGradients<float> grads;
  std::vector<std::size_t> order(data.size());
  std::vector<ContrastiveSample<float>> batch;
  batch.reserve(static_cast<std::size_t>(options.batch_size));
  for (int epoch = state.epoch; epoch < options.epochs; ++epoch) {
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::mt19937 rng(options.seed + static_cast<std::uint32_t>(epoch));
    std::shuffle(order.begin(), order.end(), rng);
    for (std::size_t b = 0; b < order.size(); b += static_cast<std::size_t>(options.batch_size)) {
      batch.clear();
      for (std::size_t k = b; k < std::min(order.size(), b + static_cast<std::size_t>(options.batch_size)); ++k)
        batch.push_back(data[order[k]].Sample());
      TrainingStep rec{epoch, state.step, loss.Evaluate(params, batch, &grads)};
      if (options.momentum_update) momentum.Update(params, batch, loss);
      adam.Step(params, grads);
      // A diverged run must not end as a model: NaN features score every pose alike. Rows whose
      // squared norm overflows cannot be normalised either.
      DINEMO_CHECK(std::isfinite(rec.terms.loss) && params.vertex_bank.rowwise().squaredNorm().allFinite() &&
                       params.background_bank.rowwise().squaredNorm().allFinite() &&
                       params.head_weight.allFinite() && params.head_bias.allFinite(),
                   "Train: training diverged at step ", state.step, " (epoch ", epoch, "): ",
                   std::isfinite(rec.terms.loss) ? "the features" : "the loss", " became infinite or NaN; lower the "
                   "learning rate (", options.adam.learning_rate, ")");
      ++state.step;
      if (state.step == (epoch + 1) * steps_per_epoch) state.epoch = epoch + 1;
      bool go = true;
      if constexpr (std::is_invocable_v<OnStep, const TrainingStep&, const TrainingState&>) {
        sync();
        go = on_step(static_cast<const TrainingStep&>(rec), static_cast<const TrainingState&>(state));
      } else if constexpr (std::is_invocable_v<OnStep, const TrainingStep&, const ContrastiveParameters<float>&>) {
        go = on_step(static_cast<const TrainingStep&>(rec), static_cast<const ContrastiveParameters<float>&>(params));
      } else {
        go = on_step(static_cast<const TrainingStep&>(rec));
      }
      if (!go) {
        sync();
        return;
      }
    }
  }
  sync();
}

/// Trains `params` in place, epochs [first_epoch, options.epochs), with fresh Adam moments: the
/// TrainingState overload without the optimisers' state (a resume at `first_epoch` through this
/// one is not the uninterrupted run; one through a saved TrainingState is).
template <typename OnStep>
void Train(ContrastiveParameters<float>& params, std::span<const TrainingExample> data,
           const TrainingOptions& options, OnStep&& on_step, int first_epoch = 0) {
  DINEMO_CHECK(first_epoch >= 0, "Train: first_epoch must be >= 0, got ", first_epoch);
  DINEMO_CHECK(options.batch_size >= 1, "TrainingOptions::batch_size must be >= 1, got ", options.batch_size);
  TrainingState state;
  state.params = params;
  state.epoch = first_epoch;
  state.step = first_epoch * StepsPerEpoch(data.size(), options.batch_size);
  Train(state, data, options, std::forward<OnStep>(on_step));
  params = std::move(state.params);
}

/// A TrainingState as named tensors and counters, the form a training checkpoint stores
/// (docs/formats.md, "Training checkpoints"): tensors "vertex_bank", "background_bank",
/// "head_weight", "head_bias" (D×1) where not empty; for every parameter Adam has stepped,
/// tensors "adam.<parameter>.m" and "adam.<parameter>.v" (the parameter's shape) and counter
/// "adam.<parameter>.step"; counter "momentum.next_background_row". Epoch and step are not among
/// them (the checkpoint keeps them beside).
struct TrainingStateFields {
  std::map<std::string, RowMatrixf> tensors;
  std::map<std::string, std::int64_t> counters;
};

namespace trainer_detail {
inline constexpr const char* kParameterNames[4] = {"vertex_bank", "background_bank", "head_weight", "head_bias"};
}  // namespace trainer_detail

[[nodiscard]] inline TrainingStateFields ExportTrainingState(const TrainingState& state) {
  state.Check("ExportTrainingState");
  TrainingStateFields f;
  const ContrastiveParameters<float>& p = state.params;
  const RowMatrixf bias = p.head_bias;  // D×1
  const RowMatrixf* params[4] = {&p.vertex_bank, &p.background_bank, &p.head_weight, &bias};
  for (int i = 0; i < 4; ++i) {
    const std::string name = trainer_detail::kParameterNames[i];
    if (params[i]->size() > 0) f.tensors[name] = *params[i];
    if (static_cast<std::size_t>(i) >= state.adam.size() || state.adam[static_cast<std::size_t>(i)].step == 0) continue;
    const auto& s = state.adam[static_cast<std::size_t>(i)];
    f.tensors["adam." + name + ".m"] =
        Eigen::Map<const RowMatrixf>(s.m.data(), params[i]->rows(), params[i]->cols());
    f.tensors["adam." + name + ".v"] =
        Eigen::Map<const RowMatrixf>(s.v.data(), params[i]->rows(), params[i]->cols());
    f.counters["adam." + name + ".step"] = s.step;
  }
  f.counters["momentum.next_background_row"] = state.momentum_next_background_row;
  return f;
}

/// The TrainingState of `fields` after `epoch` epochs and `step` steps: the inverse of
/// ExportTrainingState. A field it does not know, a missing one ("vertex_bank", and the three of
/// an Adam slot together), a shape that differs from its parameter's, a non-finite value, a
/// negative second moment or a counter out of range raises dinemo::Error naming `source` (the
/// file) and the field.
[[nodiscard]] inline TrainingState ImportTrainingState(const TrainingStateFields& fields, int epoch, int step,
                                                       std::string_view source) {
  using trainer_detail::kParameterNames;
  const auto known = [](const std::string& name, bool counter) {
    for (const char* p : kParameterNames) {
      const std::string n = p;
      if (counter ? name == "adam." + n + ".step" : (name == n || name == "adam." + n + ".m" || name == "adam." + n + ".v"))
        return true;
    }
    return counter && name == "momentum.next_background_row";
  };
  for (const auto& [name, t] : fields.tensors)
    DINEMO_CHECK(known(name, false), source, ": '", name, "' is not a tensor of a training state");
  for (const auto& [name, c] : fields.counters)
    DINEMO_CHECK(known(name, true), source, ": '", name, "' is not a counter of a training state");
  const auto tensor = [&](const std::string& name) -> const RowMatrixf* {
    const auto it = fields.tensors.find(name);
    return it == fields.tensors.end() ? nullptr : &it->second;
  };
  const auto finite = [&](const std::string& name, const RowMatrixf& m) {
    DINEMO_CHECK(m.allFinite(), source, ": '", name, "' holds a value that is not finite");
  };
  TrainingState s;
  s.epoch = epoch;
  s.step = step;
  DINEMO_CHECK(epoch >= 0 && step >= 0, source, ": epoch and step must be >= 0, got ", epoch, " and ", step);
  const RowMatrixf* vertex = tensor("vertex_bank");
  DINEMO_CHECK(vertex != nullptr && vertex->size() > 0, source, ": the training state has no 'vertex_bank'");
  const Eigen::Index D = vertex->cols();
  RowMatrixf bias;
  RowMatrixf* params[4] = {&s.params.vertex_bank, &s.params.background_bank, &s.params.head_weight, &bias};
  for (int i = 0; i < 4; ++i)
    if (const RowMatrixf* t = tensor(kParameterNames[i])) {
      finite(kParameterNames[i], *t);
      *params[i] = *t;
    }
  if (s.params.background_bank.size() == 0) s.params.background_bank.resize(0, D);
  DINEMO_CHECK(s.params.background_bank.cols() == D, source, ": 'background_bank' is ",
               s.params.background_bank.rows(), "x", s.params.background_bank.cols(), ", expected K x ", D,
               " (the columns of 'vertex_bank')");
  DINEMO_CHECK((s.params.head_weight.size() > 0) == (bias.size() > 0), source,
               ": 'head_weight' and 'head_bias' go together");
  if (bias.size() > 0) {
    DINEMO_CHECK(s.params.head_weight.rows() == D && bias.rows() == D && bias.cols() == 1, source, ": 'head_weight' is ",
                 s.params.head_weight.rows(), "x", s.params.head_weight.cols(), " and 'head_bias' ", bias.rows(), "x",
                 bias.cols(), ", expected ", D, " x D_in and ", D, "x1");
    s.params.head_bias = Eigen::Map<const Vector<float>>(bias.data(), bias.size());
  }
  for (int i = 0; i < 4; ++i) {
    const std::string name = kParameterNames[i];
    const RowMatrixf* m = tensor("adam." + name + ".m");
    const RowMatrixf* v = tensor("adam." + name + ".v");
    const auto count = fields.counters.find("adam." + name + ".step");
    const bool any = m || v || count != fields.counters.end();
    if (!any) continue;
    DINEMO_CHECK(m && v && count != fields.counters.end(), source, ": the Adam state of '", name,
                 "' needs 'adam.", name, ".m', 'adam.", name, ".v' and 'adam.", name, ".step' together");
    const RowMatrixf& p = *params[i];
    DINEMO_CHECK(p.size() > 0, source, ": 'adam.", name, ".m' is given for '", name, "', which the state does not have");
    for (const auto& [suffix, t] : {std::pair{".m", m}, std::pair{".v", v}}) {
      DINEMO_CHECK(t->rows() == p.rows() && t->cols() == p.cols(), source, ": 'adam.", name, suffix, "' is ",
                   t->rows(), "x", t->cols(), ", expected ", p.rows(), "x", p.cols(), " (the shape of '", name, "')");
      finite("adam." + name + suffix, *t);
    }
    DINEMO_CHECK(v->minCoeff() >= 0.0f, source, ": 'adam.", name, ".v' holds a negative second moment");
    DINEMO_CHECK(count->second >= 1 && count->second <= step, source, ": 'adam.", name, ".step' is ", count->second,
                 ", expected 1 to the ", step, " steps done");
    if (s.adam.size() <= static_cast<std::size_t>(i)) s.adam.resize(static_cast<std::size_t>(i) + 1);
    auto& slot = s.adam[static_cast<std::size_t>(i)];
    slot.step = static_cast<int>(count->second);
    slot.m = Eigen::Map<const Vector<float>>(m->data(), m->size());
    slot.v = Eigen::Map<const Vector<float>>(v->data(), v->size());
  }
  if (const auto it = fields.counters.find("momentum.next_background_row"); it != fields.counters.end()) {
    DINEMO_CHECK(it->second >= 0 && it->second < std::max<Eigen::Index>(s.params.NumBackground(), 1), source,
                 ": 'momentum.next_background_row' is ", it->second, ", outside the background bank of ",
                 s.params.NumBackground(), " rows");
    s.momentum_next_background_row = static_cast<Eigen::Index>(it->second);
  }
  s.Check(source);
  return s;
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
