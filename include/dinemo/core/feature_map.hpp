#pragma once
/// \file
/// Dense feature map of an image: H×W×D, channel-last, contiguous.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <string_view>
#include <type_traits>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/scalar.hpp"

namespace dinemo {

/// Non-owning view of an H×W×D feature map. Element (r, c, k) is at data[(r·W + c)·D + k], so the
/// D features of one pixel are contiguous (numpy's C order of an (H, W, D) array).
template <typename Scalar>
struct FeatureMapView {
  Scalar* data = nullptr;
  int height = 0;
  int width = 0;
  int dim = 0;

  /// Element type without const (a FeatureMapView<const float> maps const Eigen objects).
  using Value = std::remove_const_t<Scalar>;
  template <typename M>
  using MapOf = Eigen::Map<std::conditional_t<std::is_const_v<Scalar>, const M, M>>;

  /// A mutable view converts to a read-only one.
  operator FeatureMapView<const Scalar>() const
    requires(!std::is_const_v<Scalar>)
  {
    return {data, height, width, dim};
  }

  [[nodiscard]] std::size_t NumPixels() const { return static_cast<std::size_t>(height) * width; }
  /// The D-vector of pixel (r, c) as an Eigen map (no copy).
  [[nodiscard]] MapOf<Eigen::Matrix<Value, Eigen::Dynamic, 1>> At(int r, int c) const {
    return {data + (static_cast<std::size_t>(r) * width + c) * dim, dim};
  }
  /// All pixels as a (H·W)×D row-major matrix (no copy).
  [[nodiscard]] auto Matrix() const {
    return MapOf<Eigen::Matrix<Value, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        data, static_cast<Eigen::Index>(NumPixels()), dim);
  }
};

/// A view of another view's pixels, read-only (no copy).
template <typename Scalar>
[[nodiscard]] FeatureMapView<const Scalar> ConstView(const FeatureMapView<Scalar>& v) {
  return {v.data, v.height, v.width, v.dim};
}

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

// ---------------------------------------------------------------------------------------------
// Sampling at continuous pixel coordinates.
//
// Coordinates are dinemo's image coordinates (camera.hpp): the centre of pixel (row r, column c)
// is at (u, v) = (c + 0.5, r + 0.5), so a sample at a pixel centre returns that pixel exactly.
// Outside the map the grid is clamped to its edge pixels (the convention of ceres::Grid2D), so the
// value is continuous everywhere and the derivative across the border is 0.
//
// Evaluate() follows ceres/cubic_interpolation.h: a double overload returning the D values and
// their derivatives d/du, d/dv, and a Jet overload (any type with members `.a` and `.v`, i.e.
// ceres::Jet, without including Ceres) that applies the chain rule to those derivatives.
// ---------------------------------------------------------------------------------------------

namespace detail {
template <typename T>
concept JetLike = requires(T x) {
  x.a;
  x.v;
};
}  // namespace detail

/// Bilinear interpolation of a FeatureMapView (borrowed; the map must outlive the sampler).
template <typename Scalar>
class BilinearSampler {
 public:
  explicit BilinearSampler(FeatureMapView<const Scalar> map) : map_(map) {
    DINEMO_CHECK(map.data != nullptr && map.height > 0 && map.width > 0 && map.dim > 0,
                 "BilinearSampler: empty feature map");
  }
  explicit BilinearSampler(const FeatureMap<Scalar>& map) : BilinearSampler(map.View()) {}

  [[nodiscard]] int dim() const { return map_.dim; }
  [[nodiscard]] const FeatureMapView<const Scalar>& map() const { return map_; }

  /// f[0..D) = F(u, v); df_du, df_dv (D each) may be null.
  template <typename T>
    requires std::is_floating_point_v<T>
  void Evaluate(double u, double v, T* f, T* df_du = nullptr, T* df_dv = nullptr) const {
    Axis x = MakeAxis(u - 0.5, map_.width);
    Axis y = MakeAxis(v - 0.5, map_.height);
    const int d = map_.dim;
    const Scalar* p00 = Pixel(y.i0, x.i0);
    const Scalar* p01 = Pixel(y.i0, x.i1);
    const Scalar* p10 = Pixel(y.i1, x.i0);
    const Scalar* p11 = Pixel(y.i1, x.i1);
    const double wx = x.t, wy = y.t;
    for (int k = 0; k < d; ++k) {
      const double a = p00[k], b = p01[k], c = p10[k], e = p11[k];
      const double top = a + wx * (b - a), bottom = c + wx * (e - c);
      f[k] = static_cast<T>(top + wy * (bottom - top));
      if (df_du) df_du[k] = static_cast<T>(x.dt * ((1.0 - wy) * (b - a) + wy * (e - c)));
      if (df_dv) df_dv[k] = static_cast<T>(y.dt * (bottom - top));
    }
  }

  /// Jet overload: f[k].a = F_k(u.a, v.a), f[k].v = dF_k/du u.v + dF_k/dv v.v.
  /// `scratch` needs 3·D doubles (no allocation here; pass a reused buffer).
  template <detail::JetLike J>
  void Evaluate(const J& u, const J& v, J* f, double* scratch) const {
    const int d = map_.dim;
    double* val = scratch;
    double* du = scratch + d;
    double* dv = scratch + 2 * d;
    Evaluate(ToDouble(u), ToDouble(v), val, du, dv);
    for (int k = 0; k < d; ++k) {
      f[k].a = val[k];
      f[k].v = du[k] * u.v + dv[k] * v.v;
    }
  }

 private:
  struct Axis {
    int i0, i1;  // the two grid indices
    double t;    // weight of i1
    double dt;   // dt/dcoordinate: 1 inside, 0 where clamped
  };
  static Axis MakeAxis(double x, int n) {
    if (n == 1 || !(x > 0.0)) return {0, n > 1 ? 1 : 0, 0.0, 0.0};  // also catches NaN
    if (x >= n - 1) return {n - 2, n - 1, 1.0, 0.0};
    const int i0 = static_cast<int>(x);
    return {i0, i0 + 1, x - i0, 1.0};
  }
  const Scalar* Pixel(int r, int c) const {
    return map_.data + (static_cast<std::size_t>(r) * map_.width + c) * map_.dim;
  }

  FeatureMapView<const Scalar> map_;
};

/// Bicubic (Catmull–Rom / cubic Hermite) interpolation with the clamped border of ceres::Grid2D:
/// the same function as ceres::BiCubicInterpolator on the grid of pixel centres, shifted by 0.5.
/// C¹ where bilinear is only C⁰, at 4× the memory reads.
template <typename Scalar>
class BicubicSampler {
 public:
  explicit BicubicSampler(FeatureMapView<const Scalar> map) : map_(map) {
    DINEMO_CHECK(map.data != nullptr && map.height > 0 && map.width > 0 && map.dim > 0,
                 "BicubicSampler: empty feature map");
  }
  explicit BicubicSampler(const FeatureMap<Scalar>& map) : BicubicSampler(map.View()) {}

  [[nodiscard]] int dim() const { return map_.dim; }

  template <typename T>
    requires std::is_floating_point_v<T>
  void Evaluate(double u, double v, T* f, T* df_du = nullptr, T* df_dv = nullptr) const {
    const double x = u - 0.5, y = v - 0.5;
    const double fx = std::floor(x), fy = std::floor(y);
    const int col = static_cast<int>(std::clamp(fx, -2.0, static_cast<double>(map_.width) + 1.0));
    const int row = static_cast<int>(std::clamp(fy, -2.0, static_cast<double>(map_.height) + 1.0));
    const double tx = x - fx, ty = y - fy;
    // Clamped far outside: the clamped grid is constant there, so the weights do not matter.
    const double wx = std::isfinite(tx) ? tx : 0.0, wy = std::isfinite(ty) ? ty : 0.0;
    double cx[4], dcx[4], cy[4], dcy[4];
    HermiteWeights(wx, cx, dcx);
    HermiteWeights(wy, cy, dcy);
    for (int k = 0; k < map_.dim; ++k) {
      double val = 0.0, du = 0.0, dv = 0.0;
      for (int i = 0; i < 4; ++i) {
        double row_val = 0.0, row_du = 0.0;
        for (int j = 0; j < 4; ++j) {
          const double p = Pixel(row - 1 + i, col - 1 + j)[k];
          row_val += cx[j] * p;
          row_du += dcx[j] * p;
        }
        val += cy[i] * row_val;
        du += cy[i] * row_du;
        dv += dcy[i] * row_val;
      }
      f[k] = static_cast<T>(val);
      if (df_du) df_du[k] = static_cast<T>(du);
      if (df_dv) df_dv[k] = static_cast<T>(dv);
    }
  }

  template <detail::JetLike J>
  void Evaluate(const J& u, const J& v, J* f, double* scratch) const {
    const int d = map_.dim;
    double* val = scratch;
    double* du = scratch + d;
    double* dv = scratch + 2 * d;
    Evaluate(ToDouble(u), ToDouble(v), val, du, dv);
    for (int k = 0; k < d; ++k) {
      f[k].a = val[k];
      f[k].v = du[k] * u.v + dv[k] * v.v;
    }
  }

 private:
  // Weights of p0..p3 in Ceres' CubicHermiteSpline: f = d + x (c + x (b + x a)) with
  // a = (−p0 + 3p1 − 3p2 + p3)/2, b = (2p0 − 5p1 + 4p2 − p3)/2, c = (−p0 + p2)/2, d = p1.
  static void HermiteWeights(double x, double* w, double* dw) {
    const double x2 = x * x, x3 = x2 * x;
    w[0] = 0.5 * (-x3 + 2 * x2 - x);
    w[1] = 0.5 * (3 * x3 - 5 * x2) + 1.0;
    w[2] = 0.5 * (-3 * x3 + 4 * x2 + x);
    w[3] = 0.5 * (x3 - x2);
    dw[0] = 0.5 * (-3 * x2 + 4 * x - 1);
    dw[1] = 0.5 * (9 * x2 - 10 * x);
    dw[2] = 0.5 * (-9 * x2 + 8 * x + 1);
    dw[3] = 0.5 * (3 * x2 - 2 * x);
  }
  const Scalar* Pixel(int r, int c) const {
    r = std::clamp(r, 0, map_.height - 1);
    c = std::clamp(c, 0, map_.width - 1);
    return map_.data + (static_cast<std::size_t>(r) * map_.width + c) * map_.dim;
  }

  FeatureMapView<const Scalar> map_;
};

}  // namespace dinemo
