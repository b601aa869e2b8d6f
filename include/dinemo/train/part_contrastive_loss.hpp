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

#include "dinemo/core/config.hpp"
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
  LossTerms Evaluate(const Parameters& params, std::span<const Sample> samples, Gradients* grads = nullptr);

  /// The normalised, projected features of one image, for the momentum update: `positive`
  /// P×D with `positive_vertex` their vertex ids, `background` Q×D.
  void Project(const Parameters& params, const Sample& sample, RowMatrix<Scalar>& positive,
               std::vector<Eigen::Index>& positive_vertex, RowMatrix<Scalar>& background) const;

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

  void ProcessSample(const Parameters& params, const Sample& s, Scalar ce_scale, Scalar reg_scale, bool want,
                     Worker& w) const;

  Options options_{};
  RowMatrix<Scalar> memory_;
  Vector<Scalar> memory_norms_, vertex_sum_;
  std::vector<Worker> workers_;
};

}  // namespace dinemo::train

#if defined(DINEMO_STATIC_LIBRARY)
namespace dinemo::train {
extern template class PartContrastiveLoss<float>;
}  // namespace dinemo::train
#else
#include "dinemo/train/part_contrastive_loss.ipp"
#endif
