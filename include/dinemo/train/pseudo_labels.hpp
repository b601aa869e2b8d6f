#pragma once
/// \file
/// Pseudo-correspondences between image patches and mesh vertices from a frozen feature extractor,
/// with DINeMo's bidirectional refinement.
///
/// 1. Template features (BuildTemplateFeatures): render the category's reference (the template
///    itself, or a textured instance standing in for the CAD model) from V views, extract features
///    of each rendering, and keep, per view, the feature of every template vertex that is visible
///    in that view (bilinear sample at its projection). Shape: V×N×D, with a V×N visibility mask.
/// 2. Raw matching: similarity of foreground patch p and vertex i is the max over views where i is
///    visible of ⟨F_p, T_{v,i}⟩ (cosine; all features unit length); p matches argmax_i.
/// 3. Local-to-global (orientation vote): each matched patch votes, with weight max(score, 0), for
///    the azimuth bin of the view that gave its best score; the bin with the largest vote is the
///    object's global orientation. Bins are `num_azimuth_bins` equal sectors of [0, 2π) centred on
///    the multiples of 2π / num_azimuth_bins. After a flipped vote step 4 labels the other end of
///    the object: on SynthCars 0–5% of those labels lie within 8 px of the truth, against 5–14% of
///    the raw ones (docs/benchmarks.md, "Bidirectional vs raw training"). A vote that cannot tell
///    the front from the back (the opposite bin gets more than `max_opposite_vote` of the
///    winner's) is not trusted: steps 4–5 are skipped and the image keeps its raw matches; or,
///    with `rematch_ambiguous`, step 4 is run for both bins and the one whose matches score
///    higher in total is taken.
/// 4. Global-to-local: the scores of vertices not visible in any template view of the winning bin
///    are lowered by `invisible_penalty`, and every patch is matched again.
/// A vertex's pseudo-label is the centre of the highest-scoring patch that matched it.
/// 5. Mirror completion (`mirror_complete`, bidirectional only): a vertex left unmatched takes the
///    label of its left/right mirror partner (TemplateFeatures::mirror) when that one was matched.
///    The category is bilaterally symmetric, so partners look alike; these are labels of
///    appearance, not geometry (few lie near the vertex's own projection). Steps 3–4 take the far
///    side's vertices out of the matching. Without step 5 they are then only ever negatives for
///    patches that look exactly like them, and on SynthCars the trained mesh confuses the car's
///    facing direction (azimuth + π) about twice as often (docs/benchmarks.md, "Bidirectional vs
///    raw training").

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <type_traits>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/features/feature_extractor.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/core/mesh_symmetry.hpp"

namespace dinemo::train {

using RowMatrixf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Per-view vertex features of the template. features row v·N + i is vertex i in view v (zero
/// where not visible).
struct TemplateFeatures {
  std::vector<Pascal3DViewpointd> views;  ///< V
  int num_vertices = 0;                   ///< N
  RowMatrixf features;                    ///< (V·N)×D, unit rows where visible
  std::vector<std::uint8_t> visible;      ///< V·N
  /// N: left/right mirror partner of each vertex (across the x mid-plane of the template's box);
  /// empty when unknown. BuildTemplateFeatures fills it.
  std::vector<std::int32_t> mirror;
  double mirror_mismatch = 0.0;           ///< largest partner distance / box diagonal

  [[nodiscard]] int NumViews() const { return static_cast<int>(views.size()); }
  [[nodiscard]] Eigen::Index Dim() const { return features.cols(); }
};

/// The default template views: 12 azimuths × elevations {0°, 15°, 30°}, theta 0, distance 5.
[[nodiscard]] inline std::vector<Pascal3DViewpointd> DefaultTemplateViews(int num_azimuths = 12) {
  std::vector<Pascal3DViewpointd> views;
  for (double e_deg : {0.0, 15.0, 30.0})
    for (int a = 0; a < num_azimuths; ++a)
      views.push_back({2.0 * std::numbers::pi * a / num_azimuths, e_deg * std::numbers::pi / 180.0, 0.0, 5.0});
  return views;
}

/// Renders the reference at a pose into an RGB image: `render(T_cam_obj, camera, rgb)` fills
/// rgb with camera.height × camera.width × 3 bytes.
template <typename F>
concept TemplateRenderer = requires(F& f, const Rigid3d& T, const PinholeCamerad& cam,
                                    std::vector<std::uint8_t>& rgb) { f(T, cam, rgb); };

/// Builds the template features (step 1) from several references of the category (one renderer
/// each, e.g. one per CAD model): every reference is rendered from every view, so the result has
/// R·V views, reference-major, and the max over views of step 2 runs over all of them.
/// `image_camera` is the camera of the renderings; vertex visibility comes from rasterising
/// `template_mesh` at the feature-map camera (rule (a) of render/: a face containing the vertex
/// wins a pixel).
template <FeatureExtractor Extractor, TemplateRenderer Renderer>
[[nodiscard]] TemplateFeatures BuildTemplateFeatures(const TriangleMesh<double>& template_mesh,
                                                     const std::vector<Pascal3DViewpointd>& base_views,
                                                     const PinholeCamerad& image_camera,
                                                     Extractor& extractor, std::span<Renderer> renderers) {
  DINEMO_CHECK(!base_views.empty(), "BuildTemplateFeatures: no views");
  DINEMO_CHECK(!renderers.empty(), "BuildTemplateFeatures: no reference renderer");
  std::vector<Pascal3DViewpointd> views;
  for (std::size_t r = 0; r < renderers.size(); ++r) views.insert(views.end(), base_views.begin(), base_views.end());
  image_camera.Check("BuildTemplateFeatures camera");
  const int stride = extractor.Stride();
  const PinholeCamerad fcam = image_camera.FeatureMap(stride);
  TemplateFeatures out;
  out.views = views;
  out.num_vertices = static_cast<int>(template_mesh.NumVertices());
  {
    double mismatch = 0.0;
    out.mirror = MirrorPartners(template_mesh, Eigen::Vector3d(-1, 1, 1), &mismatch);
    const auto [lo, hi] = template_mesh.BoundingBox();
    const double diagonal = (hi - lo).template cast<double>().norm();
    out.mirror_mismatch = diagonal > 0 ? mismatch / diagonal : 0.0;
  }
  const auto N = static_cast<Eigen::Index>(out.num_vertices);
  std::vector<std::uint8_t> rgb;
  RasterBuffers raster;
  std::vector<std::uint8_t> vis;
  std::vector<float> f;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const Rigid3d T_cam_obj = ViewpointToPose(views[v]);
    renderers[v / base_views.size()](T_cam_obj, image_camera, rgb);
    DINEMO_CHECK(rgb.size() == static_cast<std::size_t>(image_camera.width) * image_camera.height * 3,
                 "BuildTemplateFeatures: renderer returned ", rgb.size(), " bytes for a ",
                 image_camera.width, "x", image_camera.height, " RGB image");
    const FeatureMap<float> fm =
        extractor.Extract(ImageViewU8{rgb, image_camera.height, image_camera.width});
    if (v == 0) {
      out.features = RowMatrixf::Zero(static_cast<Eigen::Index>(views.size()) * N, fm.dim());
      out.visible.assign(views.size() * static_cast<std::size_t>(N), 0);
      f.resize(static_cast<std::size_t>(fm.dim()));
    }
    DINEMO_CHECK(fm.height() == fcam.height && fm.width() == fcam.width, "BuildTemplateFeatures: the ",
                 "extractor gave a ", fm.height(), "x", fm.width(), " map, the camera implies ",
                 fcam.height, "x", fcam.width);
    Rasterize(template_mesh, T_cam_obj, fcam, RasterOptions{.barycentrics = false}, raster);
    VisibleVerticesByFaces(raster, template_mesh, vis);
    const BilinearSampler<float> sampler(fm);
    for (Eigen::Index i = 0; i < N; ++i) {
      if (!vis[static_cast<std::size_t>(i)]) continue;
      const Eigen::Vector2d uv = fcam.Project(Eigen::Vector3d(T_cam_obj * template_mesh.Vertex(i)));
      sampler.Evaluate(uv.x(), uv.y(), f.data());
      Eigen::Map<Eigen::VectorXf> fv(f.data(), fm.dim());
      const float n = fv.norm();
      if (!(n > 0.0f)) continue;  // a blank patch carries no direction: treat as not seen
      const Eigen::Index row = static_cast<Eigen::Index>(v) * N + i;
      out.features.row(row) = fv.transpose() / n;
      out.visible[static_cast<std::size_t>(row)] = 1;
    }
  }
  return out;
}

/// BuildTemplateFeatures of a single reference.
template <FeatureExtractor Extractor, TemplateRenderer Renderer>
[[nodiscard]] TemplateFeatures BuildTemplateFeatures(const TriangleMesh<double>& template_mesh,
                                                     const std::vector<Pascal3DViewpointd>& views,
                                                     const PinholeCamerad& image_camera,
                                                     Extractor& extractor, Renderer&& render) {
  return BuildTemplateFeatures(template_mesh, views, image_camera, extractor,
                               std::span<std::remove_reference_t<Renderer>>(&render, 1));
}

struct PseudoLabelOptions {
  int num_azimuth_bins = 12;       ///< sectors of the orientation vote (one per azimuth of DefaultTemplateViews)
  float invisible_penalty = 1.0f;  ///< subtracted from the cosine score of vertices not visible
                                   ///< from the voted orientation (scores lie in [−1, 1])
  bool bidirectional = true;       ///< false: raw matches only
  bool mirror_complete = true;     ///< bidirectional: step 5, unmatched vertices take their mirror partner's label
  double max_mirror_mismatch = 0.02;  ///< step 5 refuses templates less left/right symmetric (fraction of the box diagonal)
  float min_score = 0.0f;          ///< patches whose best score is below this get no label
  /// Step 3 is trusted only where the opposite bin's vote is at most this fraction of the
  /// winner's (1: always; needs an even bin count). On SynthCars the flipped votes have ratios of
  /// 0.36–0.83, the right ones a median of 0.45; at 0.65 the re-match is skipped on 4 of 5 flips
  /// and on 7 of 63 right votes of one training set (12–23 of 80 images per set in all).
  float max_opposite_vote = 0.65f;
  /// true: an ambiguous vote (above) is decided by step 4, the winner's bin or its opposite,
  /// whichever re-match has the larger Σ_p max(score_p, 0). false: the image keeps its raw
  /// matches. Neither is better on every data set (docs/benchmarks.md, "Deciding ambiguous votes").
  bool rematch_ambiguous = false;

  void Check() const {
    DINEMO_CHECK(num_azimuth_bins >= 1, "PseudoLabelOptions::num_azimuth_bins must be >= 1, got ",
                 num_azimuth_bins);
    DINEMO_CHECK(std::isfinite(invisible_penalty) && invisible_penalty >= 0,
                 "PseudoLabelOptions::invisible_penalty must be finite and >= 0, got ", invisible_penalty);
    DINEMO_CHECK(std::isfinite(min_score), "PseudoLabelOptions::min_score must be finite");
    DINEMO_CHECK(max_opposite_vote >= 0 && max_opposite_vote <= 1,
                 "PseudoLabelOptions::max_opposite_vote must be in [0, 1], got ", max_opposite_vote);
    DINEMO_CHECK(std::isfinite(max_mirror_mismatch) && max_mirror_mismatch >= 0,
                 "PseudoLabelOptions::max_mirror_mismatch must be finite and >= 0, got ", max_mirror_mismatch);
  }
};

/// Per-vertex pseudo-labels of one image.
struct PseudoLabels {
  /// 2N values: (x, y) of vertex j in image pixels at [2j, 2j+1] (the matched patch centre),
  /// NaN where the vertex got no match. The layout of ContrastiveSample::positions.
  std::vector<float> positions;
  std::vector<float> scores;         ///< N, best matching score (−inf where unmatched; the partner's when mirrored)
  std::vector<std::uint8_t> mirrored;  ///< N, 1 = label from the mirror partner (step 5); empty without it
  std::vector<std::int32_t> patch_vertex;  ///< per feature pixel: matched vertex, −1 if none
  int voted_bin = -1;                ///< winning azimuth bin (−1 without bidirectional refinement)
  /// The vote could not tell front from back (max_opposite_vote): the re-match decided voted_bin
  /// (rematch_ambiguous), or the raw matches were kept.
  bool orientation_ambiguous = false;
  bool vote_overruled = false;       ///< the re-match took the bin opposite the vote's winner
  std::vector<double> bin_votes;     ///< num_azimuth_bins

  [[nodiscard]] int NumLabelled() const {
    int n = 0;
    for (float s : scores) n += std::isfinite(s);
    return n;
  }
};

/// Reusable working memory of PseudoLabeller (one per thread).
struct PseudoLabelWorkspace {
  RowMatrixf fg;            ///< P×D foreground patch features
  RowMatrixf sim_view;      ///< P×max_v N_v; its first N_v columns: one view's visible vertices
  RowMatrixf best;          ///< P×N max over views (−∞ where no view sees the vertex)
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> best_view;  ///< P×N view of the max (−1: none)
  std::vector<int> fg_pixels;
};

/// Steps 2–4 for one image. `mask`, when given, has one byte per feature pixel (non-zero =
/// object); without it every pixel is a candidate patch.
class PseudoLabeller {
 public:
  PseudoLabeller(const TemplateFeatures& templ, const PseudoLabelOptions& options)
      : templ_(templ), options_(options) {
    options_.Check();
    DINEMO_CHECK(templ.NumViews() > 0 && templ.num_vertices > 0, "PseudoLabeller: empty template");
    if (options_.bidirectional && options_.mirror_complete) {
      DINEMO_CHECK(templ.mirror.size() == static_cast<std::size_t>(templ.num_vertices),
                   "PseudoLabeller: mirror_complete needs TemplateFeatures::mirror (", templ.num_vertices,
                   " partners, BuildTemplateFeatures fills it), got ", templ.mirror.size());
      DINEMO_CHECK(templ.mirror_mismatch <= options_.max_mirror_mismatch, "PseudoLabeller: the template is not "
                   "left/right symmetric (mirror partners up to ", templ.mirror_mismatch, " of the box diagonal apart, "
                   "max_mirror_mismatch ", options_.max_mirror_mismatch, "); turn mirror_complete off (train --no-mirror)");
      for (const std::int32_t m : templ.mirror)
        DINEMO_CHECK(m >= 0 && m < templ.num_vertices, "PseudoLabeller: mirror partner ", m, " out of range");
    }
    // Which vertices each azimuth bin can see (union over the bin's template views).
    const int B = options_.num_azimuth_bins, N = templ.num_vertices;
    bin_visible_.assign(static_cast<std::size_t>(B) * N, 0);
    view_bin_.resize(templ.views.size());
    view_vertices_.resize(templ.views.size());
    view_features_.resize(templ.views.size());
    for (int v = 0; v < templ.NumViews(); ++v) {
      view_bin_[v] = AzimuthBin(templ.views[v].azimuth);
      auto& ids = view_vertices_[static_cast<std::size_t>(v)];
      for (int i = 0; i < N; ++i) {
        const std::uint8_t vis = templ.visible[static_cast<std::size_t>(v) * N + i];
        bin_visible_[static_cast<std::size_t>(view_bin_[v]) * N + i] |= vis;
        if (vis) ids.push_back(i);
      }
      // The view's visible rows, packed: the GEMM skips the zero rows of hidden vertices.
      auto& F = view_features_[static_cast<std::size_t>(v)];
      F.resize(static_cast<Eigen::Index>(ids.size()), templ.Dim());
      for (std::size_t k = 0; k < ids.size(); ++k)
        F.row(static_cast<Eigen::Index>(k)) = templ.features.row(static_cast<Eigen::Index>(v) * N + ids[k]);
    }
  }

  [[nodiscard]] int AzimuthBin(double azimuth) const {
    const int B = options_.num_azimuth_bins;
    const double sector = 2.0 * std::numbers::pi / B;
    int b = static_cast<int>(std::floor(azimuth / sector + 0.5)) % B;
    return b < 0 ? b + B : b;
  }

  /// Vertices visible from azimuth bin b (N bytes).
  [[nodiscard]] const std::uint8_t* BinVisibility(int b) const {
    return bin_visible_.data() + static_cast<std::size_t>(b) * templ_.num_vertices;
  }

  PseudoLabels Label(const FeatureMap<float>& image, const std::vector<std::uint8_t>* mask,
                     PseudoLabelWorkspace& ws) const {
    DINEMO_CHECK(image.dim() == templ_.Dim(), "PseudoLabeller: image features have dimension ",
                 image.dim(), ", the template ", templ_.Dim());
    DINEMO_CHECK(!mask || mask->size() == image.NumPixels(), "PseudoLabeller: mask has ",
                 mask ? mask->size() : 0, " entries for a ", image.height(), "x", image.width(),
                 " feature map");
    const int N = templ_.num_vertices, D = image.dim();
    ws.fg_pixels.clear();
    for (std::size_t p = 0; p < image.NumPixels(); ++p)
      if (!mask || (*mask)[p]) ws.fg_pixels.push_back(static_cast<int>(p));
    const auto P = static_cast<Eigen::Index>(ws.fg_pixels.size());
    ws.fg.resize(P, D);
    const auto all = image.Matrix();
    for (Eigen::Index k = 0; k < P; ++k) ws.fg.row(k) = all.row(ws.fg_pixels[static_cast<std::size_t>(k)]);
    BestOverViews(ws);
    constexpr float kNone = -std::numeric_limits<float>::infinity();
    PseudoLabels out;
    out.bin_votes.assign(static_cast<std::size_t>(options_.num_azimuth_bins), 0.0);
    std::vector<int> match(static_cast<std::size_t>(P), -1);
    std::vector<float> match_score(static_cast<std::size_t>(P), kNone);
    MatchAll(ws, nullptr, match, match_score);
    bool rematched = false;  // step 4 ran: the labels are those of voted_bin
    if (options_.bidirectional && P > 0) {
      for (Eigen::Index p = 0; p < P; ++p) {
        const int i = match[static_cast<std::size_t>(p)];
        if (i < 0) continue;
        const int v = ws.best_view(p, i);
        out.bin_votes[static_cast<std::size_t>(view_bin_[static_cast<std::size_t>(v)])] +=
            std::max(0.0f, match_score[static_cast<std::size_t>(p)]);
      }
      out.voted_bin = static_cast<int>(
          std::max_element(out.bin_votes.begin(), out.bin_votes.end()) - out.bin_votes.begin());
      const int B = options_.num_azimuth_bins;
      const double winner = out.bin_votes[static_cast<std::size_t>(out.voted_bin)];
      const int opposite = (out.voted_bin + B / 2) % B;
      out.orientation_ambiguous = B % 2 == 0 && out.bin_votes[static_cast<std::size_t>(opposite)] >
                                                    static_cast<double>(options_.max_opposite_vote) * winner;
      rematched = !out.orientation_ambiguous || options_.rematch_ambiguous;
      if (rematched) MatchAll(ws, BinVisibility(out.voted_bin), match, match_score);
      if (out.orientation_ambiguous && options_.rematch_ambiguous) {
        std::vector<int> match_opposite(match.size());
        std::vector<float> score_opposite(match_score.size());
        MatchAll(ws, BinVisibility(opposite), match_opposite, score_opposite);
        // Ties keep the vote's winner.
        if (PositiveSum(score_opposite) > PositiveSum(match_score)) {
          out.voted_bin = opposite;
          out.vote_overruled = true;
          match.swap(match_opposite);
          match_score.swap(score_opposite);
        }
      }
    }
    // Per vertex: the best patch that matched it.
    out.positions.assign(2 * static_cast<std::size_t>(N), std::numeric_limits<float>::quiet_NaN());
    out.scores.assign(static_cast<std::size_t>(N), kNone);
    out.patch_vertex.assign(image.NumPixels(), -1);
    const int W = image.width(), s = image.stride() > 0 ? image.stride() : 1;
    for (Eigen::Index p = 0; p < P; ++p) {
      const int i = match[static_cast<std::size_t>(p)];
      const float sc = match_score[static_cast<std::size_t>(p)];
      if (i < 0 || sc < options_.min_score) continue;
      const int pix = ws.fg_pixels[static_cast<std::size_t>(p)];
      out.patch_vertex[static_cast<std::size_t>(pix)] = i;
      if (sc > out.scores[static_cast<std::size_t>(i)]) {
        out.scores[static_cast<std::size_t>(i)] = sc;
        out.positions[2 * static_cast<std::size_t>(i)] = static_cast<float>((pix % W + 0.5) * s);
        out.positions[2 * static_cast<std::size_t>(i) + 1] = static_cast<float>((pix / W + 0.5) * s);
      }
    }
    if (options_.mirror_complete && rematched) {
      out.mirrored.assign(static_cast<std::size_t>(N), 0);
      for (int j = 0; j < N; ++j) {
        const auto u = static_cast<std::size_t>(j);
        const auto m = static_cast<std::size_t>(templ_.mirror[u]);
        if (std::isfinite(out.scores[u]) || m == u || !std::isfinite(out.scores[m]) || out.mirrored[m]) continue;
        out.positions[2 * u] = out.positions[2 * m];
        out.positions[2 * u + 1] = out.positions[2 * m + 1];
        out.scores[u] = out.scores[m];
        out.mirrored[u] = 1;
      }
    }
    return out;
  }

  /// ws.best, ws.best_view from ws.fg: per patch and vertex the max over the views that see the
  /// vertex of the cosine similarity, and that view (the first one on ties). One GEMM per view
  /// over its visible vertices; its naive twin is in tests/train_pseudo/.
  void BestOverViews(PseudoLabelWorkspace& ws) const {
    const Eigen::Index P = ws.fg.rows();
    const int N = templ_.num_vertices;
    ws.best.setConstant(P, N, -std::numeric_limits<float>::infinity());
    ws.best_view.setConstant(P, N, -1);
    // One buffer for the widest view: resizing per view would reallocate (and fault in) it V times.
    std::size_t widest = 0;
    for (const auto& ids : view_vertices_) widest = std::max(widest, ids.size());
    ws.sim_view.resize(P, static_cast<Eigen::Index>(widest));
    for (int v = 0; v < templ_.NumViews(); ++v) {
      const auto& ids = view_vertices_[static_cast<std::size_t>(v)];
      if (ids.empty()) continue;
      const auto nv = ids.size();
      auto sim_view = ws.sim_view.leftCols(static_cast<Eigen::Index>(nv));
      sim_view.noalias() = ws.fg * view_features_[static_cast<std::size_t>(v)].transpose();
      for (Eigen::Index p = 0; p < P; ++p) {
        const float* sim = sim_view.row(p).data();
        float* best = ws.best.row(p).data();
        int* view = ws.best_view.row(p).data();
        for (std::size_t k = 0; k < nv; ++k) {
          const int i = ids[k];
          if (sim[k] > best[i]) {
            best[i] = sim[k];
            view[i] = v;
          }
        }
      }
    }
  }

 private:
  // Σ max(s, 0) over the patches' match scores (−∞ where a patch has none).
  static double PositiveSum(const std::vector<float>& scores) {
    double sum = 0.0;
    for (const float s : scores) sum += std::max(0.0, static_cast<double>(s));
    return sum;
  }
  // argmax_i of best(p, i) − penalty·[i not visible]; `visible` null = no penalty.
  void MatchAll(const PseudoLabelWorkspace& ws, const std::uint8_t* visible, std::vector<int>& match,
                std::vector<float>& score) const {
    const Eigen::Index P = ws.best.rows();
    const int N = templ_.num_vertices;
    for (Eigen::Index p = 0; p < P; ++p) {
      int arg = -1;
      float top = -std::numeric_limits<float>::infinity();
      for (int i = 0; i < N; ++i) {
        float s = ws.best(p, i);
        if (visible && !visible[i]) s -= options_.invisible_penalty;
        if (s > top) {
          top = s;
          arg = i;
        }
      }
      match[static_cast<std::size_t>(p)] = std::isfinite(top) ? arg : -1;
      score[static_cast<std::size_t>(p)] = top;
    }
  }

  const TemplateFeatures& templ_;
  PseudoLabelOptions options_;
  std::vector<std::uint8_t> bin_visible_;  // B×N
  std::vector<int> view_bin_;              // V
  std::vector<std::vector<int>> view_vertices_;  // V lists of the vertices each view sees
  std::vector<RowMatrixf> view_features_;        // V × (N_v×D), their features packed
};

/// Quality of pseudo-labels against ground truth: a matched label of vertex i is correct when i
/// is visible under the true pose (rule (a) at `camera`) and its label lies within `tolerance_px`
/// (image pixels) of the true projection. Mirror-completed labels are counted apart, as close
/// when within the tolerance of the vertex's own true projection (visible or not).
struct PseudoLabelQuality {
  int labelled = 0;        ///< matched labels (steps 2–4)
  int correct = 0;
  int mirrored = 0;        ///< labels from mirror partners (step 5), not in `labelled`
  int mirrored_close = 0;  ///< … within the tolerance of the vertex's own true projection
  [[nodiscard]] double Accuracy() const { return labelled ? static_cast<double>(correct) / labelled : 0.0; }
};

[[nodiscard]] inline PseudoLabelQuality EvaluatePseudoLabels(const PseudoLabels& labels,
                                                             const TriangleMesh<double>& template_mesh,
                                                             const Rigid3d& T_cam_obj,
                                                             const PinholeCamerad& image_camera,
                                                             int stride, double tolerance_px = 8.0) {
  RasterBuffers raster;
  std::vector<std::uint8_t> vis;
  const PinholeCamerad fcam = image_camera.FeatureMap(stride);
  Rasterize(template_mesh, T_cam_obj, fcam, RasterOptions{.barycentrics = false}, raster);
  VisibleVerticesByFaces(raster, template_mesh, vis);
  PseudoLabelQuality q;
  for (Eigen::Index i = 0; i < template_mesh.NumVertices(); ++i) {
    const float x = labels.positions[2 * static_cast<std::size_t>(i)];
    const float y = labels.positions[2 * static_cast<std::size_t>(i) + 1];
    if (!std::isfinite(x)) continue;
    const Eigen::Vector2d uv = image_camera.Project(Eigen::Vector3d(T_cam_obj * template_mesh.Vertex(i)));
    const bool close = (uv - Eigen::Vector2d(x, y)).norm() <= tolerance_px;
    if (!labels.mirrored.empty() && labels.mirrored[static_cast<std::size_t>(i)]) {
      ++q.mirrored;
      q.mirrored_close += close;
      continue;
    }
    ++q.labelled;
    if (!vis[static_cast<std::size_t>(i)]) continue;
    q.correct += close;
  }
  return q;
}

}  // namespace dinemo::train
