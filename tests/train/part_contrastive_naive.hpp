#pragma once
// The naive twin of PartContrastiveLoss::Evaluate (tests compare them).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <string_view>
#include <vector>

#include "dinemo/train/part_contrastive_loss.hpp"

namespace dinemo::train {

/// Naive reference twin of PartContrastiveLoss::Evaluate: explicit loops over positives,
/// memory rows and feature dimensions, accumulating in double; no GEMM, no threads.
template <typename Scalar>
LossTerms EvaluatePartContrastiveLossNaive(const PartContrastiveOptions& options,
                                           const ContrastiveParameters<Scalar>& params,
                                           std::span<const ContrastiveSample<Scalar>> samples,
                                           ContrastiveGradients<Scalar>* grads = nullptr) {
  contrastive_detail::CheckInputs(options, params, samples);
  using VecD = Eigen::VectorXd;
  using MatD = Eigen::MatrixXd;
  const Eigen::Index n = params.NumVertices(), k = params.NumBackground(), d = params.FeatureDim(),
                     din = params.InputDim();
  const MatD W = params.head_weight.template cast<double>();
  const VecD b = params.head_bias.template cast<double>();
  const auto unit = [](const VecD& z) { return VecD(z / std::max(z.norm(), 1e-12)); };
  // d(z/max(|z|,eps))ᵀ applied to g.
  const auto unit_back = [](const VecD& z, const VecD& g) {
    const double nz = z.norm();
    if (nz <= 1e-12) return VecD(g / 1e-12);
    const VecD u = z / nz;
    return VecD((g - u * u.dot(g)) / nz);
  };
  std::vector<VecD> raw(static_cast<std::size_t>(n + k)), mem(raw.size());
  for (Eigen::Index i = 0; i < n + k; ++i) {
    raw[static_cast<std::size_t>(i)] =
        (i < n ? params.vertex_bank.row(i) : params.background_bank.row(i - n)).transpose().template cast<double>();
    mem[static_cast<std::size_t>(i)] = unit(raw[static_cast<std::size_t>(i)]);
  }
  const auto project = [&](const Scalar* x, VecD& xin, VecD& z) {
    xin.resize(din);
    for (Eigen::Index c = 0; c < din; ++c) xin(c) = ToDouble(x[c]);
    z = params.HasHead() ? VecD(W * xin + b) : xin;
  };

  LossTerms t;
  for (const auto& s : samples) {
    for (std::size_t j = 0; j < s.visible.size(); ++j)
      if (s.visible[j]) (s.PixelOf(j) >= 0 ? t.num_positives : t.num_dropped) += 1;
    t.num_background += static_cast<std::int64_t>(s.background_pixels.size());
  }
  std::vector<VecD> dmem(mem.size(), VecD::Zero(d));
  MatD dW = MatD::Zero(W.rows(), W.cols());
  VecD db = VecD::Zero(b.size());
  double ce = 0, reg = 0;
  for (const auto& s : samples) {
    for (std::size_t j = 0; j < s.visible.size(); ++j) {
      if (!s.visible[j] || s.PixelOf(j) < 0) continue;
      VecD xin, z;
      project(s.features.data + s.PixelOf(j) * din, xin, z);
      const VecD f = unit(z);
      std::vector<double> logit(mem.size());
      std::vector<bool> excluded(mem.size(), false);
      for (std::size_t i = 0; i < mem.size(); ++i) {
        double dot = 0;
        for (Eigen::Index c = 0; c < d; ++c) dot += f(c) * mem[i](c);
        logit[i] = dot / options.temperature;
        if (static_cast<Eigen::Index>(i) >= n) {
          logit[i] += options.clutter_log_scale;
        } else if (i != j) {
          const double dx = s.positions[2 * i] - s.positions[2 * j];
          const double dy = s.positions[2 * i + 1] - s.positions[2 * j + 1];
          excluded[i] = dx * dx + dy * dy <= options.exclusion_radius_px * options.exclusion_radius_px;
        }
      }
      double mx = -std::numeric_limits<double>::infinity(), sum = 0;
      for (std::size_t i = 0; i < mem.size(); ++i)
        if (!excluded[i]) mx = std::max(mx, logit[i]);
      for (std::size_t i = 0; i < mem.size(); ++i)
        if (!excluded[i]) sum += std::exp(logit[i] - mx);
      ce += mx + std::log(sum) - logit[j];
      if (!grads) continue;
      VecD df = VecD::Zero(d);
      for (std::size_t i = 0; i < mem.size(); ++i) {
        if (excluded[i]) continue;
        const double g = (std::exp(logit[i] - mx) / sum - (i == j ? 1.0 : 0.0)) /
                         double(t.num_positives) / options.temperature;
        df += g * mem[i];
        dmem[i] += g * f;
      }
      if (params.HasHead()) {
        const VecD dz = unit_back(z, df);
        dW += dz * xin.transpose();
        db += dz;
      }
    }
    for (std::int32_t q : s.background_pixels) {
      VecD xin, z;
      project(s.features.data + static_cast<std::int64_t>(q) * din, xin, z);
      const VecD g = unit(z);
      VecD dg = VecD::Zero(d);
      const double scale = options.clutter_weight / (double(t.num_background) * double(n));
      for (Eigen::Index v = 0; v < n; ++v) {
        reg += g.dot(mem[static_cast<std::size_t>(v)]);
        dg += scale * mem[static_cast<std::size_t>(v)];
        dmem[static_cast<std::size_t>(v)] += scale * g;
      }
      if (grads && params.HasHead()) {
        const VecD dz = unit_back(z, dg);
        dW += dz * xin.transpose();
        db += dz;
      }
    }
  }
  t.cross_entropy = t.num_positives ? ce / double(t.num_positives) : 0.0;
  t.clutter_similarity = t.num_background ? reg / (double(t.num_background) * double(n)) : 0.0;
  t.loss = t.cross_entropy + options.clutter_weight * t.clutter_similarity;
  if (grads) {
    grads->SetZeroLike(params, options.bank_gradients);
    if (options.bank_gradients) {
      for (Eigen::Index i = 0; i < n + k; ++i) {
        const VecD g = unit_back(raw[static_cast<std::size_t>(i)], dmem[static_cast<std::size_t>(i)]);
        if (i < n) {
          grads->vertex_bank.row(i) = g.transpose().template cast<Scalar>();
        } else {
          grads->background_bank.row(i - n) = g.transpose().template cast<Scalar>();
        }
      }
    }
    if (params.HasHead()) {
      grads->head_weight = dW.template cast<Scalar>();
      grads->head_bias = db.template cast<Scalar>();
    }
  }
  return t;
}

}  // namespace dinemo::train
