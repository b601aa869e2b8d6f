#pragma once
/// \file
/// NeMo's part-contrastive loss (docs/method.md §4) with analytic gradients.
///
/// Per image, with x the frozen backbone feature at a vertex's (pseudo-)position:
///   f = normalize(W x + b)                 (or normalize(x) without a head)
///   M = [normalize(V); normalize(B)]       V: N×D vertex bank, B: K×D background bank
///   logit(f, m) = <f, m> / T, plus log 0.005 on the K background columns (NeMo's clutter
///     scaling in exp-space), −∞ on vertices i ≠ j whose 2-D positions lie within r px of
///     the positive vertex j (neighbours are not negatives)
///   CE = mean over all positives (j, f) of the batch of −log softmax(logits)_j
///   R  = mean over all (background sample g, vertex v) pairs of <normalize(W x_g + b), v>
///   loss = CE + w · R                      (T = 0.07, r = 48, w = 0.1 by default)
/// Normalisation uses max(|z|, 1e-12), as torch.nn.functional.normalize.
/// Gradients w.r.t. the raw V, B, W, b (through the normalisations).
///
/// Evaluate: one GEMM for the logits and two for the gradients per image, images split over
/// threads. Its naive twin (explicit loops) is in tests/train/part_contrastive_naive.hpp.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/thread_pool.hpp"
#include "dinemo/train/contrastive_types.hpp"

namespace dinemo::train {

struct PartContrastiveOptions {
  double temperature = 0.07;                      ///< T of the logits
  double exclusion_radius_px = 48.0;              ///< neighbours within this (image px) are no negatives
  double clutter_log_scale = -5.298317366548036;  ///< added to background logits: log(0.005)
  double clutter_weight = 0.1;                    ///< w of the clutter-similarity term
  /// false for NeMo's momentum update, where the bank gets no gradient (skips one GEMM of three).
  bool bank_gradients = true;
  int num_threads = 1;  ///< images are split over this many threads

  void Check(std::string_view source = "PartContrastiveOptions") const {
    DINEMO_CHECK(std::isfinite(temperature) && temperature > 0, source,
                 ".temperature must be > 0, got ", temperature);
    DINEMO_CHECK(std::isfinite(exclusion_radius_px) && exclusion_radius_px >= 0, source,
                 ".exclusion_radius_px must be >= 0, got ", exclusion_radius_px);
    DINEMO_CHECK(std::isfinite(clutter_log_scale), source, ".clutter_log_scale must be finite");
    DINEMO_CHECK(std::isfinite(clutter_weight) && clutter_weight >= 0, source,
                 ".clutter_weight must be >= 0, got ", clutter_weight);
    DINEMO_CHECK(num_threads >= 1, source, ".num_threads must be >= 1, got ", num_threads);
  }
};

namespace contrastive_detail {

inline constexpr double kNormEps = 1e-12;  // torch.nn.functional.normalize

/// Rows of `z` divided by max(|row|, eps); the divisors go to `norms`.
template <typename Scalar>
void NormalizeRows(const RowMatrix<Scalar>& z, RowMatrix<Scalar>& f, Vector<Scalar>& norms) {
  f.resize(z.rows(), z.cols());
  norms.resize(z.rows());
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    norms(i) = std::max(z.row(i).norm(), Scalar(kNormEps));
    f.row(i) = z.row(i) / norms(i);
  }
}

/// In place: dz = (df − f <f, df>) / n per row (the Jacobian of z/|z| applied to df); when the
/// floor was active (n = eps) the map is z/eps and dz = df/eps.
template <typename Scalar>
void NormalizeBackward(const RowMatrix<Scalar>& f, const Vector<Scalar>& norms,
                       RowMatrix<Scalar>& d) {
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    if (norms(i) > Scalar(kNormEps)) {
      const Scalar fd = f.row(i).dot(d.row(i));
      d.row(i) = (d.row(i) - fd * f.row(i)) / norms(i);
    } else {
      d.row(i) /= norms(i);
    }
  }
}

template <typename Scalar>
void CheckInputs(const PartContrastiveOptions& o, const ContrastiveParameters<Scalar>& p,
                 std::span<const ContrastiveSample<Scalar>> samples) {
  o.Check();
  p.Check();
  for (std::size_t s = 0; s < samples.size(); ++s) {
    samples[s].Check(p.NumVertices(), p.InputDim(),
                     detail::StrCat("PartContrastiveLoss: sample ", s));
  }
}

}  // namespace contrastive_detail

/// The loss with reusable per-thread workspaces (Evaluate is therefore not const and a loss
/// object must not be shared between threads).
template <typename Scalar>
class PartContrastiveLoss {
 public:
  using Options = PartContrastiveOptions;
  using Parameters = ContrastiveParameters<Scalar>;
  using Gradients = ContrastiveGradients<Scalar>;
  using Sample = ContrastiveSample<Scalar>;

  PartContrastiveLoss() = default;
  explicit PartContrastiveLoss(const Options& options) : options_(options) { options_.Check(); }

  [[nodiscard]] const Options& options() const { return options_; }

  /// Loss of a batch; when `grads` is non-null it receives d loss / d params (bank entries
  /// only when options.bank_gradients).
  LossTerms Evaluate(const Parameters& params, std::span<const Sample> samples,
                     Gradients* grads = nullptr) {
    using namespace contrastive_detail;
    CheckInputs(options_, params, samples);
    const Eigen::Index n = params.NumVertices(), k = params.NumBackground(),
                       d = params.FeatureDim();

    // Normalised memory M = [V; B], shared read-only by the workers.
    RowMatrix<Scalar> raw(n + k, d);
    raw.topRows(n) = params.vertex_bank;
    if (k > 0) raw.bottomRows(k) = params.background_bank;
    NormalizeRows(raw, memory_, memory_norms_);
    vertex_sum_ = memory_.topRows(n).colwise().sum().transpose();

    // Batch totals first: the means need them before any gradient is formed.
    LossTerms terms;
    for (const Sample& s : samples) {
      for (std::size_t j = 0; j < s.visible.size(); ++j) {
        if (!s.visible[j]) continue;
        (s.PixelOf(j) >= 0 ? terms.num_positives : terms.num_dropped) += 1;
      }
      terms.num_background += static_cast<std::int64_t>(s.background_pixels.size());
    }
    const Scalar ce_scale = terms.num_positives ? Scalar(1.0 / terms.num_positives) : Scalar(0);
    const Scalar reg_scale =
        terms.num_background
            ? Scalar(options_.clutter_weight / (double(terms.num_background) * double(n)))
            : Scalar(0);

    const int threads = std::max(1, std::min<int>(options_.num_threads, static_cast<int>(samples.size())));
    workers_.resize(static_cast<std::size_t>(threads));
    const bool want = grads != nullptr;
    const auto run = [&](int t) {
      Worker& w = workers_[static_cast<std::size_t>(t)];
      w.Reset(params, n + k, want, options_.bank_gradients);
      const std::size_t lo = samples.size() * t / threads, hi = samples.size() * (t + 1) / threads;
      for (std::size_t s = lo; s < hi; ++s)
        ProcessSample(params, samples[s], ce_scale, reg_scale, want, w);
    };
    // Each task owns a fixed slice and its own Worker, and the reduction below runs in task
    // order, so the result does not depend on how many threads the pool grants.
    detail::ThreadPool::Instance().Run(threads, threads, run);

    // Reduce.
    double ce = 0, reg = 0;
    for (const Worker& w : workers_) ce += w.ce, reg += w.reg;
    terms.cross_entropy = terms.num_positives ? ce / double(terms.num_positives) : 0.0;
    terms.clutter_similarity =
        terms.num_background ? reg / (double(terms.num_background) * double(n)) : 0.0;
    terms.loss = terms.cross_entropy + options_.clutter_weight * terms.clutter_similarity;
    if (!want) return terms;

    grads->SetZeroLike(params, options_.bank_gradients);
    if (options_.bank_gradients) {
      RowMatrix<Scalar> dm = RowMatrix<Scalar>::Zero(n + k, d);
      Vector<Scalar> bg_sum = Vector<Scalar>::Zero(d);
      for (const Worker& w : workers_) dm += w.d_memory, bg_sum += w.bg_sum;
      // R depends on every vertex through <Σ g, v_j>.
      dm.topRows(n).rowwise() += (reg_scale * bg_sum).transpose();
      NormalizeBackward(memory_, memory_norms_, dm);
      grads->vertex_bank = dm.topRows(n);
      if (k > 0) grads->background_bank = dm.bottomRows(k);
    }
    if (params.HasHead()) {
      for (const Worker& w : workers_) {
        grads->head_weight += w.d_weight;
        grads->head_bias += w.d_bias;
      }
    }
    return terms;
  }

  /// The normalised, projected features of one image, for the momentum update: `positive`
  /// P×D with `positive_vertex` their vertex ids, `background` Q×D.
  void Project(const Parameters& params, const Sample& sample, RowMatrix<Scalar>& positive,
               std::vector<Eigen::Index>& positive_vertex, RowMatrix<Scalar>& background) const {
    sample.Check(params.NumVertices(), params.InputDim(), "PartContrastiveLoss::Project");
    RowMatrix<Scalar> x, z;
    Vector<Scalar> norms;
    std::vector<std::int64_t> pixels;
    positive_vertex.clear();
    for (std::size_t j = 0; j < sample.visible.size(); ++j) {
      if (!sample.visible[j]) continue;
      const std::int64_t px = sample.PixelOf(j);
      if (px < 0) continue;
      positive_vertex.push_back(static_cast<Eigen::Index>(j));
      pixels.push_back(px);
    }
    Gather(sample, pixels, x);
    Head(params, x, z);
    contrastive_detail::NormalizeRows(z, positive, norms);
    pixels.assign(sample.background_pixels.begin(), sample.background_pixels.end());
    Gather(sample, pixels, x);
    Head(params, x, z);
    contrastive_detail::NormalizeRows(z, background, norms);
  }

 private:
  struct Worker {
    double ce = 0, reg = 0;
    RowMatrix<Scalar> d_memory, d_weight;
    Vector<Scalar> d_bias, bg_sum;
    // Scratch, reused across samples and calls.
    RowMatrix<Scalar> x, z, f, logits, df, xb, zb, fb, dfb;
    Vector<Scalar> norms, norms_b;
    std::vector<std::int64_t> pixels, bg_pixels;
    std::vector<Eigen::Index> vertex, excluded;

    void Reset(const Parameters& p, Eigen::Index m, bool want, bool bank) {
      ce = reg = 0;
      if (!want) return;
      if (bank) {
        d_memory.setZero(m, p.FeatureDim());
        bg_sum.setZero(p.FeatureDim());
      }
      d_weight.setZero(p.head_weight.rows(), p.head_weight.cols());
      d_bias.setZero(p.head_bias.size());
    }
  };

  static void Gather(const Sample& s, const std::vector<std::int64_t>& pixels, RowMatrix<Scalar>& x) {
    const int din = s.features.dim;
    x.resize(static_cast<Eigen::Index>(pixels.size()), din);
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      x.row(static_cast<Eigen::Index>(i)) =
          Eigen::Map<const Eigen::Matrix<Scalar, 1, Eigen::Dynamic>>(s.features.data + pixels[i] * din, din);
    }
  }

  static void Head(const Parameters& p, const RowMatrix<Scalar>& x, RowMatrix<Scalar>& z) {
    if (p.HasHead()) {
      z.resize(x.rows(), p.head_weight.rows());
      z.noalias() = x * p.head_weight.transpose();
      z.rowwise() += p.head_bias.transpose();
    } else {
      z = x;
    }
  }

  void ProcessSample(const Parameters& params, const Sample& s, Scalar ce_scale, Scalar reg_scale,
                     bool want, Worker& w) const {
    using namespace contrastive_detail;
    const Eigen::Index n = params.NumVertices(), m = memory_.rows();
    const Scalar inv_t = Scalar(1.0 / options_.temperature);
    w.pixels.clear();
    w.vertex.clear();
    for (std::size_t j = 0; j < s.visible.size(); ++j) {
      if (!s.visible[j]) continue;
      const std::int64_t px = s.PixelOf(j);
      if (px < 0) continue;
      w.pixels.push_back(px);
      w.vertex.push_back(static_cast<Eigen::Index>(j));
    }
    const auto p = static_cast<Eigen::Index>(w.pixels.size());
    if (p > 0) {
      Gather(s, w.pixels, w.x);
      Head(params, w.x, w.z);
      NormalizeRows(w.z, w.f, w.norms);
      w.logits.resize(p, m);
      w.logits.noalias() = (w.f * inv_t) * memory_.transpose();
      if (m > n) w.logits.rightCols(m - n).array() += Scalar(options_.clutter_log_scale);
      const double r2 = options_.exclusion_radius_px * options_.exclusion_radius_px;
      const Scalar neg_inf = -std::numeric_limits<Scalar>::infinity();
      for (Eigen::Index i = 0; i < p; ++i) {
        const auto j = static_cast<std::size_t>(w.vertex[static_cast<std::size_t>(i)]);
        const double xj = s.positions[2 * j], yj = s.positions[2 * j + 1];
        Scalar* row = w.logits.row(i).data();
        w.excluded.clear();
        for (Eigen::Index v = 0; v < n; ++v) {
          const double dx = s.positions[2 * v] - xj, dy = s.positions[2 * v + 1] - yj;
          if (dx * dx + dy * dy <= r2 && static_cast<std::size_t>(v) != j) {
            row[v] = neg_inf;
            w.excluded.push_back(v);
          }
        }
        // Stable log-sum-exp over the kept entries (the positive is never excluded, so the max
        // is finite). Eigen's vectorised exp clamps −∞ to a tiny positive value, so excluded
        // entries are zeroed explicitly afterwards.
        const Scalar positive_logit = row[j];
        auto lrow = w.logits.row(i).array();
        const Scalar mx = lrow.maxCoeff();
        lrow = (lrow - mx).exp();
        for (Eigen::Index v : w.excluded) row[v] = Scalar(0);
        const Scalar sum = lrow.sum();
        w.ce += ToDouble(Scalar(mx + std::log(sum) - positive_logit));
        if (want) {
          // d CE / d logits = (softmax − onehot) / P_total, kept in the logits buffer.
          lrow *= ce_scale / sum;
          row[j] -= ce_scale;
        }
      }
      if (want) {
        // logits = (f/T) Mᵀ  ⇒  df = dL M / T,  dM = dLᵀ f / T (df only matters with a head:
        // without one the image features are constants).
        if (options_.bank_gradients) w.d_memory.noalias() += (w.logits.transpose() * inv_t) * w.f;
        if (params.HasHead()) {
          w.df.resize(p, memory_.cols());
          w.df.noalias() = (w.logits * inv_t) * memory_;
          NormalizeBackward(w.f, w.norms, w.df);
          w.d_weight.noalias() += w.df.transpose() * w.x;
          w.d_bias += w.df.colwise().sum().transpose();
        }
      }
    }

    // Clutter similarity: Σ_q <g_q, Σ_j v_j>.
    if (!s.background_pixels.empty()) {
      w.bg_pixels.assign(s.background_pixels.begin(), s.background_pixels.end());
      Gather(s, w.bg_pixels, w.xb);
      Head(params, w.xb, w.zb);
      NormalizeRows(w.zb, w.fb, w.norms_b);
      const Vector<Scalar> g_sum = w.fb.colwise().sum().transpose();
      w.reg += ToDouble(Scalar(g_sum.dot(vertex_sum_)));
      if (want) {
        if (options_.bank_gradients) w.bg_sum += g_sum;
        if (params.HasHead()) {
          w.dfb.resize(w.fb.rows(), w.fb.cols());
          w.dfb.rowwise() = (reg_scale * vertex_sum_).transpose();
          NormalizeBackward(w.fb, w.norms_b, w.dfb);
          w.d_weight.noalias() += w.dfb.transpose() * w.xb;
          w.d_bias += w.dfb.colwise().sum().transpose();
        }
      }
    }
  }

  Options options_{};
  RowMatrix<Scalar> memory_;
  Vector<Scalar> memory_norms_, vertex_sum_;
  std::vector<Worker> workers_;
};

}  // namespace dinemo::train
