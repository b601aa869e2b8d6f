#pragma once
/// \file
/// Semantic correspondence through the neural mesh: with the poses of a source and a target
/// image, a source point is lifted onto the mesh surface under it (the rasterised face and its
/// barycentrics) and projected into the target. Also the baseline that DINeMo is compared with:
/// nearest-neighbour matching of the raw features. PCK@α as SPair-71k defines it.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

struct TransferredPoint {
  Eigen::Vector2d target = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  bool on_mesh = false;           ///< a mesh face lies under (or within search radius of) the source point
  bool visible_in_target = false;  ///< the lifted point passes the target's depth test
};

struct TransferOptions {
  /// A source point off the rendered mesh is lifted from the nearest covered pixel within this
  /// radius (pixels); farther points are not transferred.
  int search_radius_px = 8;
  double depth_rel_tol = 0.02;  ///< target visibility: z ≤ depth · (1 + tol)
};

/// Maps source points to the target. `src_raster` / `trg_raster` are rasterisations of `mesh` at
/// the two poses and cameras (the image resolution of the points).
class MeshTransfer {
 public:
  MeshTransfer(const TriangleMesh<double>& mesh, const Rigid3d& T_src, const PinholeCamerad& src_camera,
               const Rigid3d& T_trg, const PinholeCamerad& trg_camera, const TransferOptions& options = {})
      : mesh_(mesh), T_src_(T_src), T_trg_(T_trg), src_cam_(src_camera), trg_cam_(trg_camera), o_(options) {
    Rasterize(mesh, T_src, src_camera, RasterOptions{}, src_);
    Rasterize(mesh, T_trg, trg_camera, RasterOptions{}, trg_);
  }

  [[nodiscard]] TransferredPoint Transfer(const Eigen::Vector2d& uv) const {
    TransferredPoint out;
    const int c0 = static_cast<int>(std::floor(uv.x())), r0 = static_cast<int>(std::floor(uv.y()));
    long best = -1;
    int best_d2 = std::numeric_limits<int>::max();
    const int R = o_.search_radius_px;
    for (int dr = -R; dr <= R; ++dr)
      for (int dc = -R; dc <= R; ++dc) {
        const int r = r0 + dr, c = c0 + dc, d2 = dr * dr + dc * dc;
        if (r < 0 || c < 0 || r >= src_.height || c >= src_.width || d2 > R * R || d2 >= best_d2) continue;
        const long p = static_cast<long>(r) * src_.width + c;
        if (src_.face_id[static_cast<std::size_t>(p)] < 0) continue;
        best = p;
        best_d2 = d2;
      }
    if (best < 0) return out;
    const auto p = static_cast<std::size_t>(best);
    const std::int32_t f = src_.face_id[p];
    Eigen::Vector3d X = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) X += static_cast<double>(src_.bary[3 * p + static_cast<std::size_t>(k)]) * mesh_.Vertex(mesh_.faces(f, k));
    out.on_mesh = true;
    const Eigen::Vector3d q = T_trg_ * X;
    if (q.z() <= 1e-6) return out;
    out.target = trg_cam_.Project(q);
    const int c = static_cast<int>(std::floor(out.target.x())), r = static_cast<int>(std::floor(out.target.y()));
    if (r >= 0 && c >= 0 && r < trg_.height && c < trg_.width) {
      const std::size_t t = static_cast<std::size_t>(r) * trg_.width + c;
      out.visible_in_target = trg_.face_id[t] < 0 || q.z() <= trg_.depth[t] * (1.0 + o_.depth_rel_tol);
    }
    return out;
  }

 private:
  const TriangleMesh<double>& mesh_;
  Rigid3d T_src_, T_trg_;
  PinholeCamerad src_cam_, trg_cam_;
  TransferOptions o_;
  RasterBuffers src_, trg_;
};

/// Nearest-neighbour baseline: the target feature pixel most similar (cosine) to the source
/// feature at `uv` (image pixels; features at stride `stride`); returns its centre in image pixels.
[[nodiscard]] inline Eigen::Vector2d NearestFeatureMatch(const FeatureMap<float>& src, const FeatureMap<float>& trg,
                                                         const Eigen::Vector2d& uv, int stride) {
  DINEMO_CHECK(src.dim() == trg.dim(), "NearestFeatureMatch: feature dimensions differ (", src.dim(), " vs ",
               trg.dim(), ")");
  const int c = std::clamp(static_cast<int>(std::floor(uv.x() / stride)), 0, src.width() - 1);
  const int r = std::clamp(static_cast<int>(std::floor(uv.y() / stride)), 0, src.height() - 1);
  const Eigen::VectorXf f = src.At(r, c);
  Eigen::Index best = 0;
  (trg.Matrix() * f).maxCoeff(&best);
  const int W = trg.width();
  return {(static_cast<double>(best % W) + 0.5) * stride, (static_cast<double>(best / W) + 0.5) * stride};
}

/// PCK bookkeeping: a prediction is correct within α · max(bbox height, width) of the truth.
struct PckCounter {
  double alpha = 0.1;
  long points = 0, correct = 0;  ///< per point
  double image_sum = 0;          ///< sum of per-pair accuracies
  long images = 0;

  /// The PCK radius of a target box x1, y1, x2, y2: α · max(box height, width), in its pixels.
  [[nodiscard]] double Threshold(const std::array<double, 4>& bbox) const {
    return alpha * std::max(bbox[2] - bbox[0], bbox[3] - bbox[1]);
  }
  /// Whether `pred` lies within Threshold(bbox) of `truth` (a non-finite prediction never does).
  [[nodiscard]] bool Correct(const Eigen::Vector2d& pred, const Eigen::Vector2d& truth,
                             const std::array<double, 4>& bbox) const {
    return pred.allFinite() && (pred - truth).norm() <= Threshold(bbox);
  }

  /// Adds one pair: `pred` and `truth` in target pixels, `bbox` the target box x1, y1, x2, y2.
  void AddPair(const std::vector<Eigen::Vector2d>& pred, const std::vector<Eigen::Vector2d>& truth,
               const std::array<double, 4>& bbox) {
    DINEMO_CHECK(pred.size() == truth.size(), "PckCounter: ", pred.size(), " predictions for ", truth.size(),
                 " keypoints");
    if (truth.empty()) return;
    long ok = 0;
    for (std::size_t k = 0; k < truth.size(); ++k) ok += Correct(pred[k], truth[k], bbox);
    points += static_cast<long>(truth.size());
    correct += ok;
    image_sum += static_cast<double>(ok) / static_cast<double>(truth.size());
    ++images;
  }
  [[nodiscard]] double PerPoint() const { return points ? static_cast<double>(correct) / points : 0.0; }
  [[nodiscard]] double PerImage() const { return images ? image_sum / images : 0.0; }
};

}  // namespace dinemo
