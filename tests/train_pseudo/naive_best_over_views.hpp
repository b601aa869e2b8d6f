#pragma once
// The naive twin of PseudoLabeller::BestOverViews (tests compare them).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

#include "dinemo/train/pseudo_labels.hpp"

namespace dinemo::train {

/// Naive twin of PseudoLabeller::BestOverViews: per patch, vertex and view one dot product in
/// double, same tie rule (first view).
inline void NaiveBestOverViews(const TemplateFeatures& templ, const RowMatrixf& fg, RowMatrixf& best,
                               Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& best_view) {
  const int N = templ.num_vertices;
  best.setConstant(fg.rows(), N, -std::numeric_limits<float>::infinity());
  best_view.setConstant(fg.rows(), N, -1);
  for (Eigen::Index p = 0; p < fg.rows(); ++p)
    for (int v = 0; v < templ.NumViews(); ++v)
      for (int i = 0; i < N; ++i) {
        if (!templ.visible[static_cast<std::size_t>(v) * N + i]) continue;
        double dot = 0.0;
        for (Eigen::Index d = 0; d < fg.cols(); ++d)
          dot += static_cast<double>(fg(p, d)) * templ.features(static_cast<Eigen::Index>(v) * N + i, d);
        if (static_cast<float>(dot) > best(p, i)) {
          best(p, i) = static_cast<float>(dot);
          best_view(p, i) = v;
        }
      }
}

}  // namespace dinemo::train
