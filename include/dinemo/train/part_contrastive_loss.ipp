#pragma once
/// \file
/// The definitions of PartContrastiveLoss's heavy members (part_contrastive_loss.hpp): included
/// by that header when header-only; compiled once into dinemo::dinemo_static for float otherwise
/// (core/config.hpp).

#include "dinemo/train/part_contrastive_loss.hpp"

namespace dinemo::train {

template <typename Scalar>
LossTerms PartContrastiveLoss<Scalar>::Evaluate(const Parameters& params, std::span<const Sample> samples,
                                                Gradients* grads) {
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

template <typename Scalar>
void PartContrastiveLoss<Scalar>::Project(const Parameters& params, const Sample& sample, RowMatrix<Scalar>& positive,
                                          std::vector<Eigen::Index>& positive_vertex,
                                          RowMatrix<Scalar>& background) const {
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

template <typename Scalar>
void PartContrastiveLoss<Scalar>::ProcessSample(const Parameters& params, const Sample& s, Scalar ce_scale,
                                                Scalar reg_scale, bool want, Worker& w) const {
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

}  // namespace dinemo::train
