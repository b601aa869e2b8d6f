#pragma once
/// \file
/// Updates of the part-contrastive parameters: Adam on the gradients (DINeMo: the bank is
/// learnt by back-propagation) and NeMo's momentum update of the bank (no gradient).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <string_view>
#include <utility>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/train/contrastive_types.hpp"
#include "dinemo/train/part_contrastive_loss.hpp"

namespace dinemo::train {

struct AdamOptions {
  double learning_rate = 1e-3;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double epsilon = 1e-8;
  double weight_decay = 0.0;  ///< L2 penalty added to the gradient (torch.optim.Adam's)

  void Check(std::string_view source = "AdamOptions") const {
    DINEMO_CHECK(std::isfinite(learning_rate) && learning_rate > 0, source,
                 ".learning_rate must be > 0, got ", learning_rate);
    DINEMO_CHECK(beta1 >= 0 && beta1 < 1, source, ".beta1 must be in [0, 1), got ", beta1);
    DINEMO_CHECK(beta2 >= 0 && beta2 < 1, source, ".beta2 must be in [0, 1), got ", beta2);
    DINEMO_CHECK(std::isfinite(epsilon) && epsilon > 0, source, ".epsilon must be > 0, got ",
                 epsilon);
    DINEMO_CHECK(std::isfinite(weight_decay) && weight_decay >= 0, source,
                 ".weight_decay must be >= 0, got ", weight_decay);
  }
};

/// Adam's state of one tensor slot: the steps it has taken and its first and second moment
/// estimates (empty before the first step). A slot's state is all that step t + 1 needs of steps
/// 1..t, so a run that restores it takes the same steps as one that never stopped.
template <typename Scalar>
struct AdamSlotState {
  int step = 0;
  Vector<Scalar> m, v;
};

/// Adam (Kingma & Ba) exactly as torch.optim.Adam (amsgrad off):
///   m ← β1 m + (1−β1) g,  v ← β2 v + (1−β2) g²,
///   p ← p − lr/(1−β1ᵗ) · m / (sqrt(v)/sqrt(1−β2ᵗ) + ε).
/// Moments are kept per tensor slot; a slot's size must not change between steps.
template <typename Scalar>
class AdamOptimizer {
 public:
  using Options = AdamOptions;

  AdamOptimizer() = default;
  explicit AdamOptimizer(const Options& options) : options_(options) { options_.Check(); }

  [[nodiscard]] const Options& options() const { return options_; }
  void set_learning_rate(double lr) {
    DINEMO_CHECK(std::isfinite(lr) && lr > 0, "AdamOptimizer: learning rate must be > 0, got ", lr);
    options_.learning_rate = lr;
  }

  /// One step of tensor `slot`: `param` and `grad` hold `size` values each.
  void Update(std::size_t slot, Scalar* param, const Scalar* grad, Eigen::Index size) {
    if (slots_.size() <= slot) slots_.resize(slot + 1);
    SlotState& s = slots_[slot];
    if (s.step == 0) {
      s.m = Vector<Scalar>::Zero(size);
      s.v = Vector<Scalar>::Zero(size);
    }
    DINEMO_CHECK(s.m.size() == size, "AdamOptimizer: tensor slot ", slot, " changed size from ",
                 s.m.size(), " to ", size);
    ++s.step;
    const auto b1 = Scalar(options_.beta1), b2 = Scalar(options_.beta2);
    const auto bc1 = Scalar(1.0 - std::pow(options_.beta1, s.step));
    const auto bc2 = Scalar(std::sqrt(1.0 - std::pow(options_.beta2, s.step)));
    const auto step = Scalar(options_.learning_rate) / bc1, eps = Scalar(options_.epsilon),
               wd = Scalar(options_.weight_decay);
    for (Eigen::Index i = 0; i < size; ++i) {
      const Scalar g = grad[i] + wd * param[i];
      s.m(i) = b1 * s.m(i) + (Scalar(1) - b1) * g;
      s.v(i) = b2 * s.v(i) + (Scalar(1) - b2) * g * g;
      param[i] -= step * s.m(i) / (std::sqrt(s.v(i)) / bc2 + eps);
    }
  }

  /// One step of every parameter that has a gradient (an empty gradient leaves its parameter
  /// alone, e.g. the banks under the momentum update).
  void Step(ContrastiveParameters<Scalar>& p, const ContrastiveGradients<Scalar>& g) {
    const auto one = [&](std::size_t slot, auto& param, const auto& grad) {
      if (grad.size() == 0) return;
      DINEMO_CHECK(grad.size() == param.size(), "AdamOptimizer::Step: gradient ", slot, " has ",
                   grad.size(), " values, parameter has ", param.size());
      Update(slot, param.data(), grad.data(), param.size());
    };
    one(0, p.vertex_bank, g.vertex_bank);
    one(1, p.background_bank, g.background_bank);
    one(2, p.head_weight, g.head_weight);
    one(3, p.head_bias, g.head_bias);
  }

  [[nodiscard]] int StepCount(std::size_t slot = 0) const {
    return slot < slots_.size() ? slots_[slot].step : 0;
  }

  using SlotState = AdamSlotState<Scalar>;
  /// The state of every slot (index = slot): with SetState, what an exact resume restores.
  [[nodiscard]] const std::vector<SlotState>& State() const { return slots_; }
  /// Replaces the state of every slot, e.g. by the State() of an optimiser that was stopped. Each
  /// slot needs m and v of equal size, empty exactly when its step count is 0, finite, and v >= 0
  /// (a second moment); otherwise dinemo::Error naming the slot. The next Update of a slot checks
  /// its size against the parameter's.
  void SetState(std::vector<SlotState> slots) {
    for (std::size_t i = 0; i < slots.size(); ++i) {
      const SlotState& s = slots[i];
      DINEMO_CHECK(s.step >= 0, "AdamOptimizer::SetState: slot ", i, " has step count ", s.step);
      DINEMO_CHECK(s.m.size() == s.v.size() && (s.step == 0) == (s.m.size() == 0), "AdamOptimizer::SetState: slot ",
                   i, " has ", s.m.size(), " first and ", s.v.size(), " second moments after ", s.step, " steps");
      for (Eigen::Index k = 0; k < s.m.size(); ++k)
        DINEMO_CHECK(std::isfinite(ToDouble(s.m(k))) && std::isfinite(ToDouble(s.v(k))) && s.v(k) >= Scalar(0),
                     "AdamOptimizer::SetState: slot ", i, " has a non-finite moment or a negative second moment at ",
                     k);
    }
    slots_ = std::move(slots);
  }

 private:
  Options options_{};
  std::vector<SlotState> slots_;
};

struct MomentumOptions {
  double momentum = 0.9;  ///< NeMo: 0.9 (0.96 in some configs)

  void Check(std::string_view source = "MomentumOptions") const {
    DINEMO_CHECK(momentum >= 0 && momentum < 1, source, ".momentum must be in [0, 1), got ",
                 momentum);
  }
};

/// NeMo's bank update, used instead of gradients on the banks (set
/// PartContrastiveOptions::bank_gradients = false and let Adam train only the head):
///   vertices: C_j ← normalize(m · normalize(C_j) + (1 − m) Σ f), Σ over the batch's positives
///     of vertex j (a vertex without positives is only renormalised, as NeMo's one-hot product);
///   background: a FIFO queue — the batch's background features overwrite the oldest rows.
template <typename Scalar>
class MomentumBankUpdate {
 public:
  using Options = MomentumOptions;

  MomentumBankUpdate() = default;
  explicit MomentumBankUpdate(const Options& options) : options_(options) { options_.Check(); }

  void Update(ContrastiveParameters<Scalar>& params,
              std::span<const ContrastiveSample<Scalar>> samples,
              const PartContrastiveLoss<Scalar>& loss) {
    params.Check("MomentumBankUpdate");
    const Eigen::Index n = params.NumVertices(), k = params.NumBackground();
    DINEMO_CHECK(next_ < std::max<Eigen::Index>(k, 1), "MomentumBankUpdate: the next background row ", next_,
                 " is outside the bank of ", k, " rows");
    RowMatrix<Scalar> sum = RowMatrix<Scalar>::Zero(n, params.FeatureDim());
    RowMatrix<Scalar> pos, bg;
    std::vector<Eigen::Index> ids;
    for (const auto& s : samples) {
      loss.Project(params, s, pos, ids, bg);
      for (std::size_t i = 0; i < ids.size(); ++i) sum.row(ids[i]) += pos.row(static_cast<Eigen::Index>(i));
      for (Eigen::Index q = 0; q < bg.rows() && k > 0; ++q) {
        params.background_bank.row(next_) = bg.row(q);
        next_ = (next_ + 1) % k;
      }
    }
    const auto m = Scalar(options_.momentum);
    for (Eigen::Index j = 0; j < n; ++j) {
      const Scalar nj = std::max(params.vertex_bank.row(j).norm(), Scalar(1e-12));
      const Eigen::Matrix<Scalar, 1, Eigen::Dynamic> c =
          m * params.vertex_bank.row(j) / nj + (Scalar(1) - m) * sum.row(j);
      params.vertex_bank.row(j) = c / std::max(c.norm(), Scalar(1e-12));
    }
  }

  /// Row of the background bank the next background feature is written to: the update's only
  /// state, which an exact resume restores with set_next_background_row.
  [[nodiscard]] Eigen::Index next_background_row() const { return next_; }
  /// Sets that row (>= 0; Update checks it against the bank's size).
  void set_next_background_row(Eigen::Index row) {
    DINEMO_CHECK(row >= 0, "MomentumBankUpdate: the next background row must be >= 0, got ", row);
    next_ = row;
  }

 private:
  Options options_{};
  Eigen::Index next_ = 0;
};

}  // namespace dinemo::train
