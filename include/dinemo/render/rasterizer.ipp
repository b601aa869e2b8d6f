#pragma once
/// \file
/// Definitions of the rasteriser (rasterizer.hpp): the triangle setup and per-sample arithmetic
/// shared by Rasterize and its naive twin (tests/render/rasterize_reference.hpp), and Rasterize.
/// Included by rasterizer.hpp header-only; compiled into dinemo::dinemo_static otherwise. Every
/// function here is a template or inline, so any translation unit may include it.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "dinemo/render/rasterizer.hpp"
#include "dinemo/core/thread_pool.hpp"

namespace dinemo {
namespace detail {

/// Edge functions of a ScreenTriangle in sample space: E_i(X, Y) = a_i X + b_i Y + c_i with
/// (X, Y) in 1/256 px; inside ⇔ E_i ≥ 0 for all i (c_i carries the top-left bias), and
/// E_i + bias_i is the exact (unbiased) value, proportional to the screen barycentric of vertex i.
struct EdgeSetup {
  std::int64_t a[3], b[3], c[3];
  std::int64_t bias[3];
};

inline EdgeSetup SetupEdges(const ScreenTriangle& t) {
  EdgeSetup e;
  const std::int64_t X[3] = {t.X[0], t.X[1], t.X[2]}, Y[3] = {t.Y[0], t.Y[1], t.Y[2]};
  const std::int64_t area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
  const std::int64_t s = area < 0 ? -1 : 1;  // orient so that the interior is positive
  for (int i = 0; i < 3; ++i) {
    const int j = (i + 1) % 3, k = (i + 2) % 3;  // edge j→k is opposite vertex i
    e.a[i] = s * (Y[j] - Y[k]);
    e.b[i] = s * (X[k] - X[j]);
    const bool top_left = e.a[i] > 0 || (e.a[i] == 0 && e.b[i] > 0);
    e.bias[i] = top_left ? 0 : 1;
    e.c[i] = -(e.a[i] * X[j] + e.b[i] * Y[j]) - e.bias[i];
  }
  return e;
}

/// Sample position of pixel column c / row r in 1/256 px.
inline std::int64_t SampleCoord(int c) { return std::int64_t{c} * kSubpixel + kSubpixel / 2; }

/// 1/z as an affine function of the (unsnapped) image position: coverage uses the snapped
/// triangle, depth and barycentrics the exact one (as GPUs do), so a sliver's depth does not move
/// with the 1/512 px snapping. Not clamped: a sample that snapping let in just outside the exact
/// triangle gets the plane's extrapolation, like on a GPU.
struct DepthPlane {
  double u0, v0, iz0, du, dv;
};

/// Whether the unsnapped triangle is usable for attributes: same orientation as the snapped one
/// and an area within a factor 2 of it. Otherwise (a sliver that snapping inflated or collapsed,
/// e.g. collinear vertices) the snapped geometry is used, which is never degenerate for a
/// triangle that covers a sample.
inline bool UseUnsnapped(const ScreenTriangle& t) {
  const std::int64_t X0 = t.X[0], X1 = t.X[1], X2 = t.X[2], Y0 = t.Y[0], Y1 = t.Y[1], Y2 = t.Y[2];
  const double snapped = static_cast<double>((X1 - X0) * (Y2 - Y0) - (Y1 - Y0) * (X2 - X0)) /
                         static_cast<double>(kSubpixel * kSubpixel);
  const double exact = (t.u[1] - t.u[0]) * (t.v[2] - t.v[0]) - (t.v[1] - t.v[0]) * (t.u[2] - t.u[0]);
  // ratio = exact / snapped in [0.5, 2], without a division.
  return exact * snapped > 0.0 && std::abs(exact) >= 0.5 * std::abs(snapped) &&
         std::abs(exact) <= 2.0 * std::abs(snapped);
}

inline DepthPlane SetupDepthPlane(const ScreenTriangle& t) {
  DepthPlane d;
  double u[3], v[3];
  const bool exact = UseUnsnapped(t);
  for (int k = 0; k < 3; ++k) {
    u[k] = exact ? t.u[k] : static_cast<double>(t.X[k]) / static_cast<double>(kSubpixel);
    v[k] = exact ? t.v[k] : static_cast<double>(t.Y[k]) / static_cast<double>(kSubpixel);
  }
  d.u0 = u[0];
  d.v0 = v[0];
  d.iz0 = t.inv_z[0];
  const double u1 = u[1] - u[0], v1 = v[1] - v[0], u2 = u[2] - u[0], v2 = v[2] - v[0];
  const double w1 = t.inv_z[1] - t.inv_z[0], w2 = t.inv_z[2] - t.inv_z[0];
  const double det = u1 * v2 - v1 * u2;
  if (det != 0.0 && std::isfinite(det)) {
    const double inv_det = 1.0 / det;
    d.du = (w1 * v2 - w2 * v1) * inv_det;
    d.dv = (u1 * w2 - u2 * w1) * inv_det;
  } else {
    d.du = d.dv = 0.0;
    d.iz0 = std::max({t.inv_z[0], t.inv_z[1], t.inv_z[2]});
  }
  return d;
}

/// 1/z at the centre of pixel (r, c) (the depth-test key; larger is nearer).
inline float SampleInvDepth(const DepthPlane& d, int r, int c) {
  const double iz = d.iz0 + d.du * ((c + 0.5) - d.u0) + d.dv * ((r + 0.5) - d.v0);
  return static_cast<float>(iz);
}

/// Per-triangle form of the perspective-correct barycentrics: q_i(u, v) = (α_i u + β_i v + γ_i)·(1/z_i)
/// from the unsnapped triangle, b = q / Σq; or, for a triangle degenerate to rounding, the snapped
/// edge functions.
struct BarySetup {
  bool exact;
  double alpha[3], beta[3], gamma[3];
  EdgeSetup edges;
};

inline BarySetup SetupBarycentrics(const ScreenTriangle& t) {
  BarySetup b;
  b.exact = UseUnsnapped(t);
  if (b.exact) {
    for (int i = 0; i < 3; ++i) {
      const int j = (i + 1) % 3, k = (i + 2) % 3;
      // (u_k − u_j)(v − v_j) − (v_k − v_j)(u − u_j), times 1/z_i.
      const double du = t.u[k] - t.u[j], dv = t.v[k] - t.v[j];
      b.alpha[i] = -dv * t.inv_z[i];
      b.beta[i] = du * t.inv_z[i];
      b.gamma[i] = (dv * t.u[j] - du * t.v[j]) * t.inv_z[i];
    }
  } else {
    b.edges = SetupEdges(t);
  }
  return b;
}

/// Perspective-correct barycentrics of pixel (r, c) w.r.t. the original face vertices.
inline void SampleBarycentrics(const BarySetup& bs, const ScreenTriangle& t,
                               const std::vector<ClipBary>& clip_bary, int r, int c, float* out) {
  const double uc = c + 0.5, vc = r + 0.5;
  double q[3], sum = 0;
  if (bs.exact) {
    for (int i = 0; i < 3; ++i) {
      q[i] = bs.alpha[i] * uc + bs.beta[i] * vc + bs.gamma[i];
      sum += q[i];
    }
  }
  if (!bs.exact || !(std::abs(sum) > 0.0) || !std::isfinite(sum)) {
    const EdgeSetup e = bs.exact ? SetupEdges(t) : bs.edges;
    const std::int64_t X = SampleCoord(c), Y = SampleCoord(r);
    sum = 0;
    for (int i = 0; i < 3; ++i) {
      q[i] = static_cast<double>(e.a[i] * X + e.b[i] * Y + e.c[i] + e.bias[i]) * t.inv_z[i];
      sum += q[i];
    }
  }
  const double inv_sum = 1.0 / sum;
  for (double& v : q) v *= inv_sum;
  if (t.clip < 0) {
    for (int i = 0; i < 3; ++i) out[i] = static_cast<float>(q[i]);
    return;
  }
  const ClipBary& cb = clip_bary[static_cast<std::size_t>(t.clip)];
  for (int i = 0; i < 3; ++i) {
    out[i] = static_cast<float>(q[0] * cb.w[0][i] + q[1] * cb.w[1][i] + q[2] * cb.w[2][i]);
  }
}

/// Floor division for a possibly negative numerator and a positive denominator.
inline std::int64_t FloorDiv(std::int64_t n, std::int64_t d) {
  return n >= 0 ? n / d : -((-n + d - 1) / d);
}

/// Snaps a camera-space point (z > 0, inside the guard band) to the fixed-point grid.
template <typename Camera>
inline void ProjectSnap(const Camera& cam, ProjectedVertex& v) {
  const double inv_z = 1.0 / v.z;
  const double u = cam.fx * v.x * inv_z + cam.cx;
  const double w = cam.fy * v.y * inv_z + cam.cy;
  v.inv_z = inv_z;
  v.u = u;
  v.v = w;
  v.X = static_cast<std::int32_t>(std::nearbyint(u * static_cast<double>(kSubpixel)));
  v.Y = static_cast<std::int32_t>(std::nearbyint(w * static_cast<double>(kSubpixel)));
}

/// Camera as plain doubles (the raster step runs in double whatever the mesh Scalar).
struct RasterCamera {
  double fx, fy, cx, cy;
  int width, height;
};

template <typename Scalar>
inline void TransformVertex(const TriangleMesh<Scalar>& mesh, const Eigen::Matrix<Scalar, 3, 3>& R,
                            const Eigen::Matrix<Scalar, 3, 1>& t, const RasterCamera& cam,
                            double near, Eigen::Index i, ProjectedVertex& v) {
  const Eigen::Matrix<Scalar, 3, 1> p = R * mesh.vertices.row(i).transpose() + t;
  v.x = static_cast<double>(p.x());
  v.y = static_cast<double>(p.y());
  v.z = static_cast<double>(p.z());
  v.finite = std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
  v.simple = 0;
  if (v.finite && v.z >= near) {
    // Inside the guard band: |fx x + cx z| <= G z and |fy y + cy z| <= G z.
    const double gu = cam.fx * v.x + cam.cx * v.z, gv = cam.fy * v.y + cam.cy * v.z;
    const double g = kGuardBand * v.z;
    if (std::abs(gu) <= g && std::abs(gv) <= g) {
      v.simple = 1;
      ProjectSnap(cam, v);
    }
  }
}

/// Finishes a ScreenTriangle: culling, degeneracy, pixel box. Returns false when it covers nothing.
inline bool FinishTriangle(ScreenTriangle& t, const RasterCamera& cam, bool cull_backfaces) {
  const std::int64_t X0 = t.X[0], X1 = t.X[1], X2 = t.X[2], Y0 = t.Y[0], Y1 = t.Y[1], Y2 = t.Y[2];
  const std::int64_t area = (X1 - X0) * (Y2 - Y0) - (Y1 - Y0) * (X2 - X0);
  if (area == 0) return false;
  if (cull_backfaces && area > 0) return false;  // back face: positive area with v down
  const std::int64_t xmin = std::min({X0, X1, X2}), xmax = std::max({X0, X1, X2});
  const std::int64_t ymin = std::min({Y0, Y1, Y2}), ymax = std::max({Y0, Y1, Y2});
  // Columns whose sample 256 c + 128 lies in [xmin, xmax].
  const std::int64_t c0 = FloorDiv(xmin - kSubpixel / 2 + kSubpixel - 1, kSubpixel);
  const std::int64_t c1 = FloorDiv(xmax - kSubpixel / 2, kSubpixel);
  const std::int64_t r0 = FloorDiv(ymin - kSubpixel / 2 + kSubpixel - 1, kSubpixel);
  const std::int64_t r1 = FloorDiv(ymax - kSubpixel / 2, kSubpixel);
  t.c0 = static_cast<std::int32_t>(std::max<std::int64_t>(c0, 0));
  t.c1 = static_cast<std::int32_t>(std::min<std::int64_t>(c1, cam.width - 1));
  t.r0 = static_cast<std::int32_t>(std::max<std::int64_t>(r0, 0));
  t.r1 = static_cast<std::int32_t>(std::min<std::int64_t>(r1, cam.height - 1));
  return t.c0 <= t.c1 && t.r0 <= t.r1;
}

/// Clips face f (some vertex not "simple") in camera space against z >= near and the guard band,
/// fan-triangulates the polygon and calls emit(ScreenTriangle, ClipBary) per non-empty piece.
/// Intersections are computed from the inside endpoint, so a shared edge is cut at the same point
/// in both of its faces.
template <typename Emit>
inline void ClipFace(const ProjectedVertex* const pv[3], std::int32_t face, const RasterCamera& cam,
                     double near, bool cull_backfaces, Emit&& emit) {
  if (!pv[0]->finite || !pv[1]->finite || !pv[2]->finite) return;
  struct PolyVertex {
    double p[3];
    double w[3];
  };
  constexpr int kMax = 12;
  PolyVertex poly[kMax], next[kMax];
  int n = 3;
  for (int i = 0; i < 3; ++i) {
    poly[i].p[0] = pv[i]->x;
    poly[i].p[1] = pv[i]->y;
    poly[i].p[2] = pv[i]->z;
    for (int k = 0; k < 3; ++k) poly[i].w[k] = (i == k) ? 1.0 : 0.0;
  }
  // Planes n·(x, y, z) + d >= 0.
  const double G = kGuardBand;
  const double planes[5][4] = {{0, 0, 1, -near},
                               {cam.fx, 0, cam.cx + G, 0},
                               {-cam.fx, 0, G - cam.cx, 0},
                               {0, cam.fy, cam.cy + G, 0},
                               {0, -cam.fy, G - cam.cy, 0}};
  for (const auto& pl : planes) {
    int m = 0;
    const auto dist = [&](const PolyVertex& v) {
      return pl[0] * v.p[0] + pl[1] * v.p[1] + pl[2] * v.p[2] + pl[3];
    };
    for (int i = 0; i < n; ++i) {
      const PolyVertex& a = poly[i];
      const PolyVertex& b = poly[(i + 1) % n];
      const double da = dist(a), db = dist(b);
      const bool ina = da >= 0, inb = db >= 0;
      if (ina) next[m++] = a;
      if (ina != inb) {
        // From the inside endpoint towards the outside one.
        const PolyVertex& in = ina ? a : b;
        const PolyVertex& out = ina ? b : a;
        const double din = ina ? da : db, dout = ina ? db : da;
        const double s = din / (din - dout);
        PolyVertex& v = next[m++];
        for (int k = 0; k < 3; ++k) {
          v.p[k] = in.p[k] + s * (out.p[k] - in.p[k]);
          v.w[k] = in.w[k] + s * (out.w[k] - in.w[k]);
        }
        if (&pl == &planes[0]) v.p[2] = std::max(v.p[2], near);
      }
    }
    n = m;
    if (n < 3) return;
    std::copy(next, next + n, poly);
  }
  ProjectedVertex q[kMax];
  for (int i = 0; i < n; ++i) {
    q[i].x = poly[i].p[0];
    q[i].y = poly[i].p[1];
    q[i].z = poly[i].p[2];
    ProjectSnap(cam, q[i]);
  }
  // Original corners keep their exact snapped positions (watertight with unclipped neighbours).
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (poly[i].w[k] == 1.0 && pv[k]->simple) {
        q[i].X = pv[k]->X;
        q[i].Y = pv[k]->Y;
        q[i].inv_z = pv[k]->inv_z;
        q[i].u = pv[k]->u;
        q[i].v = pv[k]->v;
      }
    }
  }
  for (int i = 1; i + 1 < n; ++i) {
    const int idx[3] = {0, i, i + 1};
    ScreenTriangle t;
    ClipBary cb;
    for (int k = 0; k < 3; ++k) {
      t.X[k] = q[idx[k]].X;
      t.Y[k] = q[idx[k]].Y;
      t.inv_z[k] = q[idx[k]].inv_z;
      t.u[k] = q[idx[k]].u;
      t.v[k] = q[idx[k]].v;
      for (int o = 0; o < 3; ++o) cb.w[k][o] = poly[idx[k]].w[o];
    }
    t.face = face;
    t.clip = -1;
    if (FinishTriangle(t, cam, cull_backfaces)) emit(t, cb);
  }
}


template <typename Scalar>
inline RasterCamera PrepareRaster(const TriangleMesh<Scalar>& mesh,
                                  const PinholeCamera<Scalar>& camera, const RasterOptions& options,
                                  RasterBuffers& out) {
  static_assert(std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>,
                "Rasterize runs in float or double only; differentiate through "
                "PerspectiveBarycentrics (render/pose_jacobian.hpp) instead");
  options.Check();
  camera.Check("Rasterize camera");
  DINEMO_CHECK(camera.width <= kMaxImageSize && camera.height <= kMaxImageSize,
               "Rasterize: image size ", camera.width, "x", camera.height, " exceeds ",
               kMaxImageSize);
  const std::int32_t nv = static_cast<std::int32_t>(mesh.NumVertices());
  if (mesh.NumFaces() > 0) {
    const std::int32_t lo = mesh.faces.minCoeff(), hi = mesh.faces.maxCoeff();
    DINEMO_CHECK(lo >= 0 && hi < nv, "Rasterize: mesh face index out of range [0, ", nv,
                 "): min ", lo, ", max ", hi);
  }
  DINEMO_CHECK(mesh.NumFaces() < (std::int64_t{1} << 30), "Rasterize: too many faces");
  out.Resize(camera.width, camera.height, options.barycentrics);
  return {static_cast<double>(camera.fx), static_cast<double>(camera.fy),
          static_cast<double>(camera.cx), static_cast<double>(camera.cy), camera.width,
          camera.height};
}

/// Converts the working buffers (triangle id, 1/z) into the result (face id, z and, unless
/// out.bary is empty, barycentrics) for rows [r0, r1). A working id is the face index itself
/// except for clipped pieces, which come after the `num_faces` (≥ 0) face slots.
inline void ResolveRows(RasterBuffers& out, const std::vector<ScreenTriangle>& tris,
                        const std::vector<ClipBary>& clip_bary, std::int32_t num_faces, int r0,
                        int r1) {
  const auto W = static_cast<std::size_t>(out.width);
  const std::size_t p0 = static_cast<std::size_t>(r0) * W, p1 = static_cast<std::size_t>(r1) * W;
  std::int32_t* const ids = out.face_id.data();
  float* const depth = out.depth.data();
  constexpr float kEmpty = std::numeric_limits<float>::infinity();
  if (out.bary.empty()) {
    // Two plain passes the compiler vectorises: 1/z back to z, then the rare clipped pieces.
    for (std::size_t p = p0; p < p1; ++p) depth[p] = ids[p] < 0 ? kEmpty : 1.0f / depth[p];
    for (std::size_t p = p0; p < p1; ++p)
      if (ids[p] >= num_faces) ids[p] = tris[static_cast<std::size_t>(ids[p])].face;
    return;
  }
  // One pass; runs of pixels share a triangle, whose setup is kept.
  std::int32_t last = -1;
  BarySetup bs{};
  for (int r = r0; r < r1; ++r) {
    for (std::size_t c = 0; c < W; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * W + c;
      const std::int32_t id = ids[p];
      float* b = out.bary.data() + 3 * p;
      if (id < 0) {
        depth[p] = kEmpty;
        b[0] = b[1] = b[2] = 0.0f;
        continue;
      }
      const ScreenTriangle& t = tris[static_cast<std::size_t>(id)];
      if (id != last) {
        last = id;
        bs = SetupBarycentrics(t);
      }
      ids[p] = t.face;
      depth[p] = 1.0f / depth[p];
      SampleBarycentrics(bs, t, clip_bary, r, static_cast<int>(c), b);
    }
  }
}

/// Samples triangle `id` over rows [r0, r1] ∩ its box with incremental edge functions.
inline void RasterTriangleRows(const ScreenTriangle& t, std::int32_t id, int r0, int r1, int W,
                               std::int32_t* __restrict ids, float* __restrict inv_depth) {
  const EdgeSetup e = SetupEdges(t);
  const DepthPlane dp = SetupDepthPlane(t);
  const int ra = std::max(r0, static_cast<int>(t.r0)), rb = std::min(r1, static_cast<int>(t.r1));
  const std::int64_t X0 = SampleCoord(t.c0);
  const std::int64_t dx0 = e.a[0] * kSubpixel, dx1 = e.a[1] * kSubpixel, dx2 = e.a[2] * kSubpixel;
  std::int64_t Y = SampleCoord(ra);
  std::int64_t row0 = e.a[0] * X0 + e.b[0] * Y + e.c[0];
  std::int64_t row1 = e.a[1] * X0 + e.b[1] * Y + e.c[1];
  std::int64_t row2 = e.a[2] * X0 + e.b[2] * Y + e.c[2];
  const std::int64_t dy0 = e.b[0] * kSubpixel, dy1 = e.b[1] * kSubpixel, dy2 = e.b[2] * kSubpixel;
  // Wide boxes: the covered span of each row comes from the edge functions directly (exact
  // integer arithmetic, so the same samples pass as in a full scan); narrow boxes just scan.
  const bool wide = t.c1 - t.c0 >= 8;
  const std::int64_t dxs[3] = {dx0, dx1, dx2};
  for (int r = ra; r <= rb; ++r, row0 += dy0, row1 += dy1, row2 += dy2) {
    std::int64_t lo = t.c0, hi = t.c1;
    if (wide) {
      const std::int64_t rows[3] = {row0, row1, row2};
      for (int i = 0; i < 3; ++i) {
        const std::int64_t e = rows[i], d = dxs[i];
        if (d > 0) {
          if (e < 0) lo = std::max(lo, t.c0 + (-e + d - 1) / d);
        } else if (d < 0) {
          if (e < 0) {
            hi = lo - 1;
          } else {
            hi = std::min(hi, t.c0 + e / (-d));
          }
        } else if (e < 0) {
          hi = lo - 1;
        }
      }
      if (lo > hi) continue;
    }
    const std::size_t base = static_cast<std::size_t>(r) * static_cast<std::size_t>(W);
    if (wide) {
      // Every sample of [lo, hi] is inside (the span is exact), so the loop is branch-free.
      // Same arithmetic, in the same order, as SampleInvDepth: bit-identical depths.
      const double row_term = dp.dv * ((r + 0.5) - dp.v0);
      for (int c = static_cast<int>(lo); c <= static_cast<int>(hi); ++c) {
        const float iz = static_cast<float>(dp.iz0 + dp.du * ((c + 0.5) - dp.u0) + row_term);
        const std::size_t p = base + static_cast<std::size_t>(c);
        const bool nearer = iz > inv_depth[p];
        inv_depth[p] = nearer ? iz : inv_depth[p];
        ids[p] = nearer ? id : ids[p];
      }
      continue;
    }
    const std::int64_t k = lo - t.c0;
    std::int64_t e0 = row0 + dx0 * k, e1 = row1 + dx1 * k, e2 = row2 + dx2 * k;
    for (int c = static_cast<int>(lo); c <= static_cast<int>(hi); ++c, e0 += dx0, e1 += dx1, e2 += dx2) {
      if ((e0 | e1 | e2) < 0) continue;
      const float iz = SampleInvDepth(dp, r, c);
      const std::size_t p = base + static_cast<std::size_t>(c);
      if (iz > inv_depth[p]) {
        inv_depth[p] = iz;
        ids[p] = id;
      }
    }
  }
}

}  // namespace detail

/// Rasterize (rasterizer.hpp): binned, multi-threaded, incremental edge functions.
template <typename Scalar>
void Rasterize(const TriangleMesh<Scalar>& mesh, const Rigid3<Scalar>& T_cam_obj,
               const PinholeCamera<Scalar>& camera, const RasterOptions& options,
               RasterBuffers& out) {
  const detail::RasterCamera cam = detail::PrepareRaster(mesh, camera, options, out);
  auto& s = out.scratch;
  const bool small = static_cast<std::int64_t>(cam.width) * cam.height < options.min_parallel_pixels;
  const int threads = small ? 1 : std::min(detail::ThreadPool::Resolve(options.num_threads), 64);
  const Eigen::Index nv = mesh.NumVertices(), nf = mesh.NumFaces();
  const int bands = (cam.height + options.tile_size - 1) / options.tile_size;
  // Chunks of faces in index order; enough of them to balance, few enough to merge cheaply.
  const int chunks = static_cast<int>(std::max<Eigen::Index>(
      1, std::min<Eigen::Index>(threads == 1 ? 1 : 4 * threads, nf / 256 + 1)));
  if (s.vertices.size() < static_cast<std::size_t>(nv)) s.vertices.resize(static_cast<std::size_t>(nv));
  if (s.triangles.size() < static_cast<std::size_t>(nf)) s.triangles.resize(static_cast<std::size_t>(nf));
  if (s.chunks.size() < static_cast<std::size_t>(chunks)) s.chunks.resize(static_cast<std::size_t>(chunks));
  auto& pool = detail::ThreadPool::Instance();
  const Eigen::Matrix<Scalar, 3, 3> R = T_cam_obj.RotationMatrix();
  const Eigen::Matrix<Scalar, 3, 1> t = T_cam_obj.translation();

  // 1. Vertices.
  const int vtasks = static_cast<int>(std::min<Eigen::Index>(threads, nv / 1024 + 1));
  pool.Run(vtasks, threads, [&](int task) {
    const Eigen::Index i0 = nv * task / vtasks, i1 = nv * (task + 1) / vtasks;
    for (Eigen::Index i = i0; i < i1; ++i)
      detail::TransformVertex(mesh, R, t, cam, options.near, i, s.vertices[static_cast<std::size_t>(i)]);
  });

  // 2. Triangle setup and binning, per chunk of faces. On one thread the triangle is sampled right
  // after its setup, while it is still in cache (same face order, so the same result).
  const int W = cam.width, H = cam.height;
  const bool immediate = chunks == 1;
  if (immediate) {
    std::fill(out.face_id.begin(), out.face_id.end(), -1);
    std::fill(out.depth.begin(), out.depth.end(), 0.0f);
  }
  pool.Run(chunks, threads, [&](int chunk) {
    auto& ch = s.chunks[static_cast<std::size_t>(chunk)];
    ch.clipped.clear();
    ch.clip_bary.clear();
    if (ch.bins.size() < static_cast<std::size_t>(bands)) ch.bins.resize(static_cast<std::size_t>(bands));
    for (int b = 0; b < bands; ++b) ch.bins[static_cast<std::size_t>(b)].clear();
    const Eigen::Index f0 = nf * chunk / chunks, f1 = nf * (chunk + 1) / chunks;
    const auto bin = [&](const detail::ScreenTriangle& tri, std::uint32_t id) {
      if (immediate) {
        const std::uint32_t global =
            (id & 0x80000000u) ? static_cast<std::uint32_t>(nf) + (id & 0x7fffffffu) : id;
        detail::RasterTriangleRows(tri, static_cast<std::int32_t>(global), 0, H - 1, W,
                                   out.face_id.data(), out.depth.data());
        return;
      }
      const int b0 = tri.r0 / options.tile_size, b1 = tri.r1 / options.tile_size;
      for (int b = b0; b <= b1; ++b) ch.bins[static_cast<std::size_t>(b)].push_back(id);
    };
    for (Eigen::Index f = f0; f < f1; ++f) {
      const std::int32_t* idx = mesh.faces.data() + 3 * f;
      const detail::ProjectedVertex* pv[3] = {&s.vertices[static_cast<std::size_t>(idx[0])],
                                              &s.vertices[static_cast<std::size_t>(idx[1])],
                                              &s.vertices[static_cast<std::size_t>(idx[2])]};
      auto& tri = s.triangles[static_cast<std::size_t>(f)];
      if (pv[0]->simple & pv[1]->simple & pv[2]->simple) {
        for (int k = 0; k < 3; ++k) {
          tri.X[k] = pv[k]->X;
          tri.Y[k] = pv[k]->Y;
          tri.inv_z[k] = pv[k]->inv_z;
          tri.u[k] = pv[k]->u;
          tri.v[k] = pv[k]->v;
        }
        tri.face = static_cast<std::int32_t>(f);
        tri.clip = -1;
        if (detail::FinishTriangle(tri, cam, options.cull_backfaces))
          bin(tri, static_cast<std::uint32_t>(f));
      } else {
        detail::ClipFace(pv, static_cast<std::int32_t>(f), cam, options.near,
                         options.cull_backfaces,
                         [&](detail::ScreenTriangle piece, const detail::ClipBary& cb) {
                           piece.clip = static_cast<std::int32_t>(ch.clip_bary.size());
                           ch.clip_bary.push_back(cb);
                           ch.clipped.push_back(piece);
                           // Provisional id: chunk-local piece index, tagged by the top bit.
                           bin(piece, 0x80000000u | static_cast<std::uint32_t>(ch.clipped.size() - 1));
                         });
      }
    }
  });

  // Clipped pieces get global ids after the face slots (rare: only faces that need clipping).
  std::size_t num_clipped = 0;
  auto& clip_offset = s.clip_offset;
  clip_offset.resize(static_cast<std::size_t>(chunks));
  for (int c = 0; c < chunks; ++c) {
    clip_offset[static_cast<std::size_t>(c)] = num_clipped;
    num_clipped += s.chunks[static_cast<std::size_t>(c)].clipped.size();
  }
  if (num_clipped > 0) {
    if (s.triangles.size() < static_cast<std::size_t>(nf) + num_clipped)
      s.triangles.resize(static_cast<std::size_t>(nf) + num_clipped);
    s.clip_bary.clear();
    for (int c = 0; c < chunks; ++c) {
      auto& ch = s.chunks[static_cast<std::size_t>(c)];
      for (std::size_t k = 0; k < ch.clipped.size(); ++k) {
        detail::ScreenTriangle piece = ch.clipped[k];
        piece.clip = static_cast<std::int32_t>(s.clip_bary.size());
        s.clip_bary.push_back(ch.clip_bary[k]);
        s.triangles[static_cast<std::size_t>(nf) + clip_offset[static_cast<std::size_t>(c)] + k] = piece;
      }
    }
  }

  // 3. Sampling and resolve, per band.
  if (immediate) {
    detail::ResolveRows(out, s.triangles, s.clip_bary, static_cast<std::int32_t>(nf), 0, H);
    return;
  }
  pool.Run(bands, threads, [&](int band) {
    const int r0 = band * options.tile_size, r1 = std::min(H, r0 + options.tile_size) - 1;
    std::int32_t* ids = out.face_id.data();
    float* inv_depth = out.depth.data();
    for (int r = r0; r <= r1; ++r) {
      const std::size_t base = static_cast<std::size_t>(r) * static_cast<std::size_t>(W);
      std::fill(ids + base, ids + base + static_cast<std::size_t>(W), -1);
      std::fill(inv_depth + base, inv_depth + base + static_cast<std::size_t>(W), 0.0f);
    }
    for (int c = 0; c < chunks; ++c) {
      const auto& list = s.chunks[static_cast<std::size_t>(c)].bins[static_cast<std::size_t>(band)];
      for (const std::uint32_t raw : list) {
        const std::uint32_t id =
            (raw & 0x80000000u)
                ? static_cast<std::uint32_t>(nf) + static_cast<std::uint32_t>(clip_offset[static_cast<std::size_t>(c)]) +
                      (raw & 0x7fffffffu)
                : raw;
        detail::RasterTriangleRows(s.triangles[id], static_cast<std::int32_t>(id), r0, r1, W,
                                   ids, inv_depth);
      }
    }
    detail::ResolveRows(out, s.triangles, s.clip_bary, static_cast<std::int32_t>(nf), r0, r1 + 1);
  });
}

}  // namespace dinemo
