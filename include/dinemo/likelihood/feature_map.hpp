#pragma once
/// \file
/// Dense feature map of an image: H×W×D, channel-last, contiguous.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <span>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo {

/// Non-owning view of an H×W×D feature map. Element (r, c, k) is at data[(r·W + c)·D + k], so the
/// D features of one pixel are contiguous (numpy's C order of an (H, W, D) array).
template <typename Scalar>
struct FeatureMapView {
  Scalar* data = nullptr;
  int height = 0;
  int width = 0;
  int dim = 0;

  [[nodiscard]] std::size_t NumPixels() const { return static_cast<std::size_t>(height) * width; }
  /// The D-vector of pixel (r, c) as an Eigen map (no copy).
  [[nodiscard]] Eigen::Map<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>> At(int r, int c) const {
    return {data + (static_cast<std::size_t>(r) * width + c) * dim, dim};
  }
  /// All pixels as a (H·W)×D row-major matrix (no copy).
  [[nodiscard]] auto Matrix() const {
    return Eigen::Map<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        data, static_cast<Eigen::Index>(NumPixels()), dim);
  }
};

/// Owning H×W×D feature map (layout of FeatureMapView). `stride` records how many image pixels
/// one feature pixel spans (8 for NeMo's ResNet head, 14 for DINOv2), 0 when unknown.
template <typename Scalar = float>
class FeatureMap {
 public:
  FeatureMap() = default;
  FeatureMap(int height, int width, int dim, int stride = 0)
      : height_(height), width_(width), dim_(dim), stride_(stride) {
    DINEMO_CHECK(height > 0 && width > 0 && dim > 0, "FeatureMap: shape must be positive, got (",
                 height, ", ", width, ", ", dim, ")");
    data_.assign(static_cast<std::size_t>(height) * width * dim, Scalar(0));
  }
  /// Takes (H·W·D) values in channel-last order.
  FeatureMap(int height, int width, int dim, std::vector<Scalar> data, int stride = 0)
      : height_(height), width_(width), dim_(dim), stride_(stride), data_(std::move(data)) {
    DINEMO_CHECK(height > 0 && width > 0 && dim > 0, "FeatureMap: shape must be positive, got (",
                 height, ", ", width, ", ", dim, ")");
    DINEMO_CHECK(data_.size() == static_cast<std::size_t>(height) * width * dim,
                 "FeatureMap: ", data_.size(), " values for shape (", height, ", ", width, ", ", dim,
                 ")");
  }

  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int dim() const { return dim_; }
  [[nodiscard]] int stride() const { return stride_; }
  void set_stride(int stride) { stride_ = stride; }
  [[nodiscard]] std::size_t NumPixels() const { return static_cast<std::size_t>(height_) * width_; }
  [[nodiscard]] Scalar* data() { return data_.data(); }
  [[nodiscard]] const Scalar* data() const { return data_.data(); }
  [[nodiscard]] std::span<const Scalar> values() const { return data_; }

  [[nodiscard]] FeatureMapView<Scalar> View() { return {data_.data(), height_, width_, dim_}; }
  [[nodiscard]] FeatureMapView<const Scalar> View() const {
    return {data_.data(), height_, width_, dim_};
  }
  [[nodiscard]] auto At(int r, int c) { return View().At(r, c); }
  [[nodiscard]] auto At(int r, int c) const { return View().At(r, c); }
  [[nodiscard]] auto Matrix() { return View().Matrix(); }
  [[nodiscard]] auto Matrix() const { return View().Matrix(); }

  /// From channel-first (D, H, W) values, as backbones emit them.
  [[nodiscard]] static FeatureMap FromChannelsFirst(int dim, int height, int width,
                                                    std::span<const Scalar> chw, int stride = 0) {
    DINEMO_CHECK(chw.size() == static_cast<std::size_t>(dim) * height * width,
                 "FeatureMap::FromChannelsFirst: ", chw.size(), " values for shape (", dim, ", ",
                 height, ", ", width, ")");
    FeatureMap fm(height, width, dim, stride);
    const std::size_t hw = fm.NumPixels();
    for (std::size_t p = 0; p < hw; ++p)
      for (int k = 0; k < dim; ++k) fm.data_[p * dim + k] = chw[k * hw + p];
    return fm;
  }

  /// Scales every pixel's feature to unit length; all-zero pixels stay zero (they carry no
  /// direction and score 0 against everything).
  void Normalize() {
    auto m = Matrix();
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      const Scalar n = m.row(i).norm();
      if (n > Scalar(0)) m.row(i) /= n;
    }
  }

  /// Throws for non-finite values, naming `source`.
  void Check(std::string_view source = "feature map") const {
    for (std::size_t i = 0; i < data_.size(); ++i) {
      DINEMO_CHECK(std::isfinite(static_cast<double>(data_[i])), source, ": value ", i,
                   " (pixel ", i / dim_, ", channel ", i % dim_, ") is not finite");
    }
  }

 private:
  int height_ = 0, width_ = 0, dim_ = 0, stride_ = 0;
  std::vector<Scalar> data_;
};

}  // namespace dinemo
