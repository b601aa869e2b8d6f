#pragma once
/// \file
/// Vertex-projection score: a cheap, smooth stand-in for the dense render-and-compare likelihood,
/// evaluated on a coarse-to-fine pyramid of the feature map.
///
/// The dense loss sums one term per pixel; covering pixel p with the feature C of a surface point
/// changes that term by the *gain*
///   g_p(C) = m_p ⟨F_p, C⟩                     (kDinemo with a mask: Z fixed, m_p ∈ {0, 1})
///   g_p(C) = ⟨F_p, C⟩ − c_p                   (kDinemo without a mask, Z = silhouette)
///   g_p(C) = relu(⟨F_p, C⟩ − c_p) − relu(−c_p)  (kNemo: relu(o − c) covered, relu(−c) not)
/// so g_p(C) = G(⟨M_p, C⟩ − b_p) − h_p with M_p = m_p F_p or F_p, b_p = 0 or c_p, G the identity
/// or relu ("clamped"), h_p = relu(−c_p) for kNemo and 0 otherwise.
///
/// Without a mask the silhouette Z charges every pixel the object covers but does not explain
/// (an occluder, background): ranking and refinement then favour poses that dodge occluders,
/// and the fixed-weight refinement shrinks the object away from them. The estimator therefore
/// clamps that gain too by default, max(⟨F_p, C⟩ − c_p, 0): a pixel counts for the object only
/// where it beats the background, NeMo's per-pixel Z with DINeMo's clutter. The dense loss that
/// the estimator reports keeps the silhouette Z.
/// A visible vertex i covers about w_i = A_i cos θ_i fx fy / z_i² pixels (A_i: a third of the
/// area of its faces, θ_i the angle between its normal and the ray to the camera, z_i its depth),
/// so Σ_p (dense term) ≈ const + S with
///   S(T) = Σ_{i front-facing} w_i · g(π(T X_i); C_i),
/// g(u, v; C) the bilinear interpolation of g_p(C) (pixel centres at (c + 0.5, r + 0.5), clamped
/// border, as BilinearSampler). For a convex template (NeMo's cuboid) front-facing means visible;
/// self-occlusion of other meshes is not modelled here (the estimator re-ranks with the dense loss).
///
/// Pyramid: level 0 is the feature map; level l + 1 averages 2×2 blocks of level l (sizes halve,
/// rounding down, as PinholeCamera::FeatureMap(2)). Averaging M, b and h is exact for a linear
/// gain, so level l is the gain map seen through a 2^l box filter: the score's basin of
/// attraction widens by 2^l while the optimum stays near the same pose. Clamped levels apply the
/// relu to the averages (an approximation of the filtered relu).
///
/// Fast paths and their naive twins (tests compare them):
///   VertexGainPyramid::Build         ↔ NaiveGainLevel (pixel loops in double)
///   SampleGain (4 corner dots, fewer with a GainCorners memo of pixel gains)
///                                     ↔ BilinearSampler of M, then the dot product
///   ScoreViewpointsByVertices (GEMM of C by the level's pixels, then gathers)
///                                     ↔ VertexScore (SampleGain per vertex)

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/dot.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/gemm.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/likelihood/init_grid.hpp"
#include "dinemo/likelihood/vmf.hpp"

namespace dinemo {

/// Points this close to the camera plane (or behind it) do not score.
inline constexpr double kVertexScoreMinDepth = 1e-3;

/// One pyramid level: M (H_l×W_l×D), b (H_l·W_l) and the camera of the level.
struct GainLevel {
  FeatureMap<float> M;
  std::vector<float> b;
  /// With `clamped` the gain is relu(⟨M_p, C⟩ − b_p) − h_p (file comment); h is 0 otherwise.
  std::vector<float> h;
  bool clamped = false;
  PinholeCamera<double> camera;

  /// The gain of pixel p from its linear part ⟨M_p, C⟩ − b_p.
  [[nodiscard]] double Gain(std::size_t p, double linear) const {
    return clamped ? std::max(linear, 0.0) - static_cast<double>(h[p]) : linear;
  }
};

/// Per-vertex geometry of the template: positions, unit normals, a third of the adjacent area.
struct VertexGeometry {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> X;  ///< N×3 object frame
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> n;  ///< N×3 unit (0 for isolated)
  Eigen::VectorXd area;                                         ///< N

  template <typename Scalar>
  void Compute(const TriangleMesh<Scalar>& mesh) {
    const Eigen::Index N = mesh.NumVertices();
    X = mesh.vertices.template cast<double>();
    n.setZero(N, 3);
    area.setZero(N);
    for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
      const Eigen::Vector3d c = mesh.FaceCross(f).template cast<double>();
      for (int k = 0; k < 3; ++k) {
        n.row(mesh.faces(f, k)) += c.transpose();
        area(mesh.faces(f, k)) += c.norm() / 6.0;  // ½|cross| / 3
      }
    }
    for (Eigen::Index i = 0; i < N; ++i) {
      const double len = n.row(i).norm();
      if (len > 0) n.row(i) /= len;
    }
  }
  [[nodiscard]] Eigen::Index size() const { return X.rows(); }
};

/// A fx fy cos θ / z² of a front-facing point from d = |P| cos θ, its depth z and |P|, and 1/z into
/// `inv_z`: A d fx fy · (1/z) · 1/(z |P|), one division and one square root (taken by the caller).
/// For double and for Eigen arrays (the grid ranking's blocks); `area_fxfy` = A fx fy.
template <typename T>
[[nodiscard]] T ProjectedAreaWeight(const T& area_fxfy, const T& d, const T& z, const T& norm, T& inv_z) {
  const T inv_z_norm = 1.0 / (z * norm);
  inv_z = norm * inv_z_norm;
  return area_fxfy * d * inv_z * inv_z_norm;
}

/// Projected-area weight of vertex i at camera-frame position P and normal Rn (0 when back-facing
/// or behind the camera). Where it is > 0, `inv_z` (may be null) receives 1/P.z for the projection.
[[nodiscard]] inline double VertexWeight(double area, const Eigen::Vector3d& P, const Eigen::Vector3d& Rn,
                                         const PinholeCamera<double>& camera, double* inv_z = nullptr) {
  const double d = -Rn.dot(P);  // |P| cos θ
  if (!(P.z() > kVertexScoreMinDepth) || !(d > 0.0)) return 0.0;
  double iz = 0.0;
  const double w = ProjectedAreaWeight(area * (camera.fx * camera.fy), d, P.z(), P.norm(), iz);
  if (inv_z) *inv_z = iz;
  return w;
}

/// The gain pyramid of one image (buffers reused across images: Build allocates only when a
/// shape grows).
class VertexGainPyramid {
 public:
  /// `image` prepared (clutter, mask); `camera` the feature-map camera; `levels` ≥ 1 (fewer are
  /// built when a level would be smaller than 2×2). `clamp_unmasked`: kDinemo without a mask
  /// takes the clamped gain max(⟨F_p, C⟩ − c_p, 0) (file comment); kNemo always clamps.
  void Build(const LikelihoodImage& image, const PinholeCamera<double>& camera, int levels,
             bool clamp_unmasked = false) {
    DINEMO_CHECK(levels >= 1, "VertexGainPyramid: levels must be >= 1, got ", levels);
    const auto& F = image.features;
    DINEMO_CHECK(camera.width == F.width && camera.height == F.height, "VertexGainPyramid: camera is ",
                 camera.width, "x", camera.height, " but the feature map is ", F.width, "x", F.height);
    DINEMO_CHECK(F.NumPixels() < (std::size_t{1} << 31), "VertexGainPyramid: a ", F.width, "x", F.height,
                 " feature map has more pixels than GainCorners can index");
    masked_ = image.HasMask();
    const bool nemo = image.options.variant == LikelihoodVariant::kNemo;
    const bool clamped = nemo || (clamp_unmasked && !masked_);
    if (levels_.size() < static_cast<std::size_t>(levels)) levels_.resize(static_cast<std::size_t>(levels));
    num_levels_ = 0;
    // Level 0.
    {
      GainLevel& L = levels_[0];
      Reshape(L, F.height, F.width, F.dim);
      L.camera = camera;
      const std::size_t n = F.NumPixels();
      const auto D = static_cast<std::size_t>(F.dim);
      for (std::size_t p = 0; p < n; ++p) {
        const float m = masked_ ? (image.fg[p] ? 1.0f : 0.0f) : 1.0f;
        const float* src = F.data + p * D;
        float* dst = L.M.data() + p * D;
        for (std::size_t k = 0; k < D; ++k) dst[k] = m * src[k];
        L.b[p] = masked_ ? 0.0f : image.clutter[p];
        L.h[p] = nemo ? std::max(-image.clutter[p], 0.0f) : 0.0f;
      }
      L.clamped = clamped;
      num_levels_ = 1;
    }
    for (int l = 1; l < levels; ++l) {
      const GainLevel& S = levels_[static_cast<std::size_t>(l - 1)];
      const int h = S.M.height() / 2, w = S.M.width() / 2;
      if (h < 2 || w < 2) break;
      GainLevel& L = levels_[static_cast<std::size_t>(l)];
      const int D = S.M.dim();
      Reshape(L, h, w, D);
      L.clamped = clamped;
      L.camera = S.camera.FeatureMap(2);
      const int sw = S.M.width();
      for (int r = 0; r < h; ++r) {
        for (int c = 0; c < w; ++c) {
          const std::size_t q[4] = {static_cast<std::size_t>(2 * r) * sw + 2 * c,
                                    static_cast<std::size_t>(2 * r) * sw + 2 * c + 1,
                                    static_cast<std::size_t>(2 * r + 1) * sw + 2 * c,
                                    static_cast<std::size_t>(2 * r + 1) * sw + 2 * c + 1};
          const std::size_t p = static_cast<std::size_t>(r) * w + c;
          float* dst = L.M.data() + p * static_cast<std::size_t>(D);
          const float* s0 = S.M.data() + q[0] * static_cast<std::size_t>(D);
          const float* s1 = S.M.data() + q[1] * static_cast<std::size_t>(D);
          const float* s2 = S.M.data() + q[2] * static_cast<std::size_t>(D);
          const float* s3 = S.M.data() + q[3] * static_cast<std::size_t>(D);
          for (int k = 0; k < D; ++k) dst[k] = 0.25f * ((s0[k] + s1[k]) + (s2[k] + s3[k]));
          L.b[p] = 0.25f * ((S.b[q[0]] + S.b[q[1]]) + (S.b[q[2]] + S.b[q[3]]));
          L.h[p] = 0.25f * ((S.h[q[0]] + S.h[q[1]]) + (S.h[q[2]] + S.h[q[3]]));
        }
      }
      num_levels_ = l + 1;
    }
  }

  [[nodiscard]] int NumLevels() const { return num_levels_; }
  [[nodiscard]] const GainLevel& level(int l) const {
    DINEMO_CHECK(l >= 0 && l < num_levels_, "VertexGainPyramid: level ", l, " of ", num_levels_);
    return levels_[static_cast<std::size_t>(l)];
  }
  [[nodiscard]] bool masked() const { return masked_; }

 private:
  static void Reshape(GainLevel& L, int h, int w, int d) {
    if (L.M.height() != h || L.M.width() != w || L.M.dim() != d) L.M = FeatureMap<float>(h, w, d);
    L.b.resize(static_cast<std::size_t>(h) * static_cast<std::size_t>(w));
    L.h.resize(L.b.size());
  }

  std::vector<GainLevel> levels_;
  int num_levels_ = 0;
  bool masked_ = false;
};

namespace detail {
/// Bilinear axis of BilinearSampler (clamped border, derivative 0 where clamped).
struct GainAxis {
  int i0, i1;
  double t, dt;
};
inline GainAxis MakeGainAxis(double x, int n) {
  if (n == 1 || !(x > 0.0)) return {0, n > 1 ? 1 : 0, 0.0, 0.0};
  if (x >= n - 1) return {n - 2, n - 1, 1.0, 0.0};
  const int i0 = static_cast<int>(x);
  return {i0, i0 + 1, x - i0, 1.0};
}
/// Bilinear value and derivatives from the four corner values (a = (i0, j0), b = (i0, j1),
/// c = (i1, j0), e = (i1, j1) with i rows, j columns).
inline double Bilerp(const GainAxis& x, const GainAxis& y, double a, double b, double c, double e, double* du,
                     double* dv) {
  const double top = a + x.t * (b - a), bottom = c + x.t * (e - c);
  if (du) *du = x.dt * ((1.0 - y.t) * (b - a) + y.t * (e - c));
  if (dv) *dv = y.dt * (bottom - top);
  return top + y.t * (bottom - top);
}
}  // namespace detail

/// A vertex's memo of the pixel gains SampleGain computed for it: pixel (r, c) in slot
/// 4·(r mod 4) + (c mod 4), with the pixel's index. In a refinement most vertices stay in their
/// pixel cell from one evaluation to the next, or move to a neighbouring one, and a line search
/// that overshoots comes back; the four corners of every cell lie in distinct slots, and so do those
/// of any two cells up to two pixels apart along each axis, so SampleGain reuses their D-dot
/// products there. Each pixel's gain is one function of the pixel, so the values are bit for bit
/// those of a fresh computation. Valid for one level's contents: reset (GainCorners{}) when the
/// level changes.
struct GainCorners {
  static constexpr int kSlots = 16;
  /// The pixel index (row · width + column) each slot holds; −1: none.
  std::int32_t pixel[kSlots] = {-1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1};
  double g[kSlots] = {};
  [[nodiscard]] static int Slot(int r, int c) { return 4 * (r & 3) + (c & 3); }
};

/// The gain of pixel p of `level` for the vertex feature C (D floats).
[[nodiscard]] inline double PixelGain(const GainLevel& level, std::size_t p, const float* C) {
  const auto D = static_cast<std::ptrdiff_t>(level.M.dim());
  const float dot = Dot(level.M.data() + p * static_cast<std::size_t>(D), C, D);
  return level.Gain(p, static_cast<double>(dot) - static_cast<double>(level.b[p]));
}

/// g(u, v; C) on `level` and its derivatives d/du, d/dv (may be null). `C` has D floats.
/// Four D-dot products (PixelGain) and a bilinear blend; with a `memo` (may be null) only those
/// of corners it does not hold already. No allocation.
[[nodiscard]] inline double SampleGain(const GainLevel& level, const float* C, double u, double v, double* du,
                                       double* dv, GainCorners* memo = nullptr) {
  const int W = level.M.width(), H = level.M.height();
  const detail::GainAxis x = detail::MakeGainAxis(u - 0.5, W);
  const detail::GainAxis y = detail::MakeGainAxis(v - 0.5, H);
  // i1 = i0 + 1 on an axis longer than 1 (i1 = i0 = 0 otherwise).
  const auto gain = [&](int r, int c) {
    const auto p = static_cast<std::size_t>(r) * static_cast<std::size_t>(W) + static_cast<std::size_t>(c);
    if (!memo) return PixelGain(level, p, C);
    const int slot = GainCorners::Slot(r, c);
    if (memo->pixel[slot] != static_cast<std::int32_t>(p)) {
      memo->pixel[slot] = static_cast<std::int32_t>(p);
      memo->g[slot] = PixelGain(level, p, C);
    }
    return memo->g[slot];
  };
  const double a = gain(y.i0, x.i0), b = gain(y.i0, x.i1), c = gain(y.i1, x.i0), e = gain(y.i1, x.i1);
  return detail::Bilerp(x, y, a, b, c, e, du, dv);
}

/// S(T) of the file comment on `level`, vertex by vertex (the naive twin of the grid fast path).
template <int Dim>
[[nodiscard]] double VertexScore(const GainLevel& level, const VertexGeometry& geo,
                                 const FeatureMatrix<float, Dim>& C, const Rigid3d& T_cam_obj) {
  const Eigen::Matrix3d R = T_cam_obj.RotationMatrix();
  const Eigen::Vector3d t = T_cam_obj.translation();
  const auto& cam = level.camera;
  double S = 0.0;
  for (Eigen::Index i = 0; i < geo.size(); ++i) {
    const Eigen::Vector3d P = R * geo.X.row(i).transpose() + t;
    const double w = VertexWeight(geo.area(i), P, R * geo.n.row(i).transpose(), cam);
    if (w == 0.0) continue;
    const double u = cam.fx * P.x() / P.z() + cam.cx, v = cam.fy * P.y() / P.z() + cam.cy;
    S += w * SampleGain(level, C.row(i).data(), u, v, nullptr, nullptr);
  }
  return S;
}

/// Scores every hypothesis of `grid` by S on `level` and keeps the `k` best (highest S), best
/// first, with loss = −S. One GEMM C·Mᵀ − 1 bᵀ up front over the pixels whose gain is not
/// identically 0 (with a mask: the mask's support), spread into G (vertex × every pixel), then
/// four gathers per vertex and hypothesis. Hypotheses that differ only in theta share the
/// vertex's depth, facing and weight (GroupByTheta), so those are computed once per group. The
/// vertices go in blocks of kGridBlock, as arrays (SIMD), with the block's rows of G in L1 for
/// every hypothesis. The members are reused workspaces.
///
/// `vertex_stride` s > 1 scores with every s-th vertex (0, s, 2s, …) and s times its area: S of
/// that subset. The coarsest level has far fewer pixels than the template has vertices (car: 168
/// against 1024), so a subset ranks the grid about as well at 1/s of the GEMM and the gathers.
inline constexpr Eigen::Index kGridBlock = 32;

struct GridScoreWorkspace {
  using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  /// n_pad × H_l·W_l: the gain of every scored vertex at every pixel (0 where it is identically
  /// 0); n_pad rounds the n scored vertices up to blocks, the padding rows are 0.
  RowMatrixXf G;
  RowMatrixXf G_nz;                  ///< n × (P_nz + 1): the GEMM over the pixels of M_nz, then 0
  RowMatrixXf M_nz;                  ///< P_nz × D
  std::vector<std::int32_t> column;  ///< H_l·W_l: column of G_nz (P_nz, the zero one, where the gain is 0)
  /// The scored vertices (n_pad, padding with area 0): X, n, n·X, |X|² and A fx fy, for the blocks.
  struct Vertices {
    Eigen::ArrayXd x, y, z, nx, ny, nz, n_dot_x, sq_norm, area_fxfy;
  } vertices;
  /// Hypotheses that differ only in theta: T_cam_obj = Rz(−θ) T_base (θ turns the image about
  /// the optical axis, which passes through the object's origin), so they share the depth, the
  /// facing and the weight of every vertex, and only the projection turns.
  struct Group {
    Eigen::Matrix<double, 3, 4> T_base;  ///< [R | t] at θ = 0
    std::size_t begin = 0, end = 0;      ///< members[begin, end)
  };
  struct Member {
    std::size_t hypothesis = 0;
    double cos_theta = 1.0, sin_theta = 0.0;
  };
  std::vector<Group> groups;
  std::vector<Member> members;
  std::vector<double> S;  ///< hypotheses: their scores
};

/// Fills ws.groups and ws.members: the hypotheses of `grid` grouped by (azimuth, elevation,
/// distance), each with its theta.
inline void GroupByTheta(const std::vector<Pascal3DViewpointd>& grid, GridScoreWorkspace& ws) {
  ws.groups.clear();
  ws.members.clear();
  std::vector<std::size_t> group_of(grid.size());
  std::vector<Pascal3DViewpointd> keys;
  for (std::size_t q = 0; q < grid.size(); ++q) {
    const auto& vp = grid[q];
    std::size_t gi = 0;
    while (gi < keys.size() && !(keys[gi].azimuth == vp.azimuth && keys[gi].elevation == vp.elevation &&
                                 keys[gi].distance == vp.distance))
      ++gi;
    if (gi == keys.size()) keys.push_back({vp.azimuth, vp.elevation, 0.0, vp.distance});
    group_of[q] = gi;
  }
  for (std::size_t gi = 0; gi < keys.size(); ++gi) {
    GridScoreWorkspace::Group group;
    const Rigid3d T = ViewpointToPose(keys[gi]);
    group.T_base << T.RotationMatrix(), T.translation();
    group.begin = ws.members.size();
    for (std::size_t q = 0; q < grid.size(); ++q)
      if (group_of[q] == gi) ws.members.push_back({q, std::cos(grid[q].theta), std::sin(grid[q].theta)});
    group.end = ws.members.size();
    ws.groups.push_back(group);
  }
}

template <int Dim>
void ScoreViewpointsByVertices(const GainLevel& level, const VertexGeometry& geo, const FeatureMatrix<float, Dim>& C,
                               const std::vector<Pascal3DViewpointd>& grid, std::size_t k, GridScoreWorkspace& ws,
                               std::vector<ScoredViewpoint>& best, int vertex_stride = 1) {
  DINEMO_CHECK(k > 0, "ScoreViewpointsByVertices: k must be > 0");
  DINEMO_CHECK(vertex_stride >= 1, "ScoreViewpointsByVertices: vertex_stride must be >= 1, got ", vertex_stride);
  DINEMO_CHECK(C.rows() == geo.size() && C.cols() == level.M.dim(), "ScoreViewpointsByVertices: C is ",
               C.rows(), "x", C.cols(), " but the mesh has ", geo.size(), " vertices and the map D = ",
               level.M.dim());
  constexpr Eigen::Index B = kGridBlock;
  const int W = level.M.width(), H = level.M.height();
  const auto npix = static_cast<Eigen::Index>(W) * H;
  const auto Mall = level.M.Matrix();
  ws.column.assign(static_cast<std::size_t>(npix), -1);
  Eigen::Index nz = 0;
  for (Eigen::Index p = 0; p < npix; ++p)
    if (level.b[static_cast<std::size_t>(p)] != 0.0f || level.h[static_cast<std::size_t>(p)] != 0.0f ||
        !Mall.row(p).isZero(0.0f))
      ws.column[static_cast<std::size_t>(p)] = static_cast<std::int32_t>(nz++);
  ws.M_nz.resize(nz, C.cols());
  Eigen::RowVectorXf b_nz(nz), h_nz(nz);
  for (Eigen::Index p = 0; p < npix; ++p) {
    std::int32_t& j = ws.column[static_cast<std::size_t>(p)];
    if (j < 0) {
      j = static_cast<std::int32_t>(nz);  // the zero column of G_nz: the spread needs no branch
      continue;
    }
    ws.M_nz.row(j) = Mall.row(p);
    b_nz(j) = level.b[static_cast<std::size_t>(p)];
    h_nz(j) = level.h[static_cast<std::size_t>(p)];
  }
  // Rows 0, s, 2s, … of C (row-major, also for D = 1), without a copy: rows s·D floats apart.
  const Eigen::Index stride = vertex_stride, n = (C.rows() + stride - 1) / stride;
  const Eigen::Index n_pad = (n + B - 1) / B * B;
  ws.G_nz.resize(n, nz + 1);
  {
    auto gains = ws.G_nz.leftCols(nz);
    GemmABt(n, nz, C.cols(), C.data(), stride * C.cols(), ws.M_nz.data(), ws.M_nz.cols(), ws.G_nz.data(), nz + 1);
    gains.rowwise() -= b_nz;
    if (level.clamped) {
      gains = gains.cwiseMax(0.0f);
      gains.rowwise() -= h_nz;
    }
    ws.G_nz.col(nz).setZero();  // where the gain is identically 0
  }
  // Spread row by row (both row-major), the zero column standing in for the pixels left out.
  ws.G.resize(n_pad, npix);
  for (Eigen::Index r = 0; r < n; ++r) {
    const float* src = ws.G_nz.row(r).data();
    float* dst = ws.G.row(r).data();
    for (Eigen::Index p = 0; p < npix; ++p) dst[p] = src[ws.column[static_cast<std::size_t>(p)]];
  }
  ws.G.bottomRows(n_pad - n).setZero();
  auto& V = ws.vertices;
  const auto& cam = level.camera;
  for (Eigen::ArrayXd* a : {&V.x, &V.y, &V.z, &V.nx, &V.ny, &V.nz, &V.n_dot_x, &V.sq_norm, &V.area_fxfy})
    a->setZero(n_pad);
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::Index i = j * stride;
    const Eigen::Vector3d X = geo.X.row(i).transpose(), nrm = geo.n.row(i).transpose();
    V.x(j) = X.x(), V.y(j) = X.y(), V.z(j) = X.z();
    V.nx(j) = nrm.x(), V.ny(j) = nrm.y(), V.nz(j) = nrm.z();
    V.n_dot_x(j) = nrm.dot(X);
    V.sq_norm(j) = X.squaredNorm();
    V.area_fxfy(j) = static_cast<double>(stride) * geo.area(i) * (cam.fx * cam.fy);
  }
  const std::size_t nh = grid.size();
  ws.S.assign(nh, 0.0);
  GroupByTheta(grid, ws);
  using Block = Eigen::Array<double, B, 1>;
  using BlockI = Eigen::Array<int, B, 1>;
  // The bilinear axis of MakeGainAxis without branches: clamp to [0, n − 1], i0 = min(⌊x⌋, n − 2)
  // (0 when n = 1), t = x − i0; the second corner is i0 + 1 (i0 where n = 1).
  const auto axis = [](const Block& x, int size, BlockI& i0, Block& t) {
    const Block xc = x.max(0.0).min(static_cast<double>(size - 1));
    i0 = xc.template cast<int>().min(std::max(size - 2, 0));
    t = xc - i0.template cast<double>();
  };
  const int ox = W > 1 ? 1 : 0, oy = H > 1 ? W : 0;
  for (Eigen::Index j0 = 0; j0 < n_pad; j0 += B) {
    const auto x = V.x.segment<B>(j0), y = V.y.segment<B>(j0), z = V.z.segment<B>(j0);
    const float* g0 = ws.G.row(j0).data();
    for (const auto& group : ws.groups) {
      const auto& T = group.T_base;
      // P = R X + t = R (X + q) with q = Rᵀ t: the facing −(R n)·P = −(n·X + n·q) and
      // |P| = |X + q| need no rotated normal.
      const Eigen::Vector3d q = T.leftCols<3>().transpose() * T.col(3);
      const Block d = -(V.n_dot_x.segment<B>(j0) + V.nx.segment<B>(j0) * q.x() + V.ny.segment<B>(j0) * q.y() +
                        V.nz.segment<B>(j0) * q.z());
      const Block Pz = T(2, 0) * x + T(2, 1) * y + T(2, 2) * z + T(2, 3);
      const Eigen::Array<bool, B, 1> front = (Pz > kVertexScoreMinDepth) && (d > 0.0);
      if (!front.any()) continue;
      const Block norm = (V.sq_norm.segment<B>(j0) + 2.0 * (x * q.x() + y * q.y() + z * q.z()) + q.squaredNorm()).sqrt();
      Block iz;
      const Block area_fxfy = V.area_fxfy.segment<B>(j0);
      const Block w = front.select(ProjectedAreaWeight(area_fxfy, d, Pz, norm, iz), 0.0);
      iz = front.select(iz, 0.0);  // behind the camera: project to the centre, weight 0
      const Block xn = (T(0, 0) * x + T(0, 1) * y + T(0, 2) * z + T(0, 3)) * iz;
      const Block yn = (T(1, 0) * x + T(1, 1) * y + T(1, 2) * z + T(1, 3)) * iz;
      for (std::size_t m = group.begin; m < group.end; ++m) {
        const auto& mb = ws.members[m];
        // Rz(−θ) on the normalised image point.
        const Block u = cam.fx * (mb.cos_theta * xn + mb.sin_theta * yn) + (cam.cx - 0.5);
        const Block v = cam.fy * (mb.cos_theta * yn - mb.sin_theta * xn) + (cam.cy - 0.5);
        BlockI ix, iy;
        Block tx, ty;
        axis(u, W, ix, tx);
        axis(v, H, iy, ty);
        Block a, b, c, e;
        for (Eigen::Index r = 0; r < B; ++r) {
          const float* g = g0 + r * npix + iy[r] * W + ix[r];
          a[r] = g[0], b[r] = g[ox], c[r] = g[oy], e[r] = g[oy + ox];
        }
        const Block top = a + tx * (b - a), bottom = c + tx * (e - c);
        ws.S[mb.hypothesis] += (w * (top + ty * (bottom - top))).sum();
      }
    }
  }
  best.clear();
  best.reserve(k + 1);
  for (std::size_t q = 0; q < nh; ++q) {
    const Pascal3DViewpointd& vp = grid[q];
    const double S = ws.S[q];
    const double loss = std::isfinite(S) ? -S : 1e300;
    if (best.size() < k || loss < best.back().loss) {
      ScoredViewpoint sv{vp, loss};
      auto it = std::upper_bound(best.begin(), best.end(), sv,
                                 [](const auto& l, const auto& r) { return l.loss < r.loss; });
      best.insert(it, sv);
      if (best.size() > k) best.pop_back();
    }
  }
}

}  // namespace dinemo
