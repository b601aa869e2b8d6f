// Pseudo-correspondences: template features, raw matching, bidirectional refinement.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>

#include "dinemo/core.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/train/pseudo_labels.hpp"
#include "dinemo/train/zero_shot.hpp"
#include "colour_fixture.hpp"
#include "naive_best_over_views.hpp"

using namespace dinemo::test;

namespace {
// Template features of the colour pattern from dinemo train's 36 default views.
dinemo::train::TemplateFeatures TemplateOf(const Setup& s, ColourRenderer& render, dinemo::ClassicalExtractor& ex) {
  return dinemo::train::BuildTemplateFeatures(s.mesh, dinemo::train::DefaultTemplateViews(12), s.cam, ex, render);
}
}  // namespace

TEST_CASE("template features hold unit features of visible vertices only", "[train][pseudo]") {
  Setup s;
  ColourRenderer render{s.mesh, PatternColours(s.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  const auto views = dinemo::train::DefaultTemplateViews(6);
  const auto tf = dinemo::train::BuildTemplateFeatures(s.mesh, views, s.cam, extractor, render);
  REQUIRE(tf.NumViews() == 18);
  REQUIRE(tf.features.rows() == 18 * 1024);
  REQUIRE(tf.Dim() == dinemo::ClassicalExtractor::kDim);
  int visible = 0;
  for (std::size_t r = 0; r < tf.visible.size(); ++r) {
    const double n = tf.features.row(static_cast<Eigen::Index>(r)).norm();
    if (tf.visible[r]) {
      ++visible;
      REQUIRE(n == Approx(1.0).epsilon(1e-5));
    } else {
      REQUIRE(n == 0.0);
    }
  }
  // From any view of a box at most three faces are seen: under 3/6 + grid edges of the vertices.
  CHECK(visible > 0);
  CHECK(visible < static_cast<int>(tf.visible.size()) * 6 / 10);
}

TEST_CASE("pseudo-labels of a rendered template land on the true projections", "[train][pseudo]") {
  Setup s;
  ColourRenderer render{s.mesh, PatternColours(s.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  const auto tf = TemplateOf(s, render, extractor);
  dinemo::train::PseudoLabelWorkspace ws;
  double raw_acc = 0, bi_acc = 0;
  int n = 0;
  for (double az_deg : {20.0, 75.0, 140.0, 200.0, 260.0, 320.0}) {
    const dinemo::Pascal3DViewpointd vp{az_deg * kPi / 180, 10 * kPi / 180, 0.05, 5.0};
    const auto T = dinemo::ViewpointToPose(vp);
    const auto [fm, mask] = RenderView(s, render, extractor, T);
    for (bool bi : {false, true}) {
      dinemo::train::PseudoLabelOptions o;
      o.bidirectional = bi;
      const dinemo::train::PseudoLabeller labeller(tf, o);
      const auto labels = labeller.Label(fm, &mask, ws);
      REQUIRE(labels.NumLabelled() > 20);
      const auto q = dinemo::train::EvaluatePseudoLabels(labels, s.mesh, T, s.cam, 8, 8.0);
      (bi ? bi_acc : raw_acc) += q.Accuracy();
      if (bi) {
        // The vote lands in the bin of the true azimuth (or a neighbour).
        const int truth = labeller.AzimuthBin(vp.azimuth);
        const int d = std::abs(labels.voted_bin - truth);
        CHECK(std::min(d, o.num_azimuth_bins - d) <= 1);
      }
    }
    ++n;
  }
  raw_acc /= n;
  bi_acc /= n;
  INFO("raw " << raw_acc << " bidirectional " << bi_acc);
  CHECK(raw_acc > 0.3);
  CHECK(bi_acc >= raw_acc);
}

TEST_CASE("PseudoLabeller rejects mismatched inputs", "[train][pseudo]") {
  dinemo::train::TemplateFeatures tf;
  tf.views = {dinemo::Pascal3DViewpointd{}};
  tf.num_vertices = 2;
  tf.features = dinemo::train::RowMatrixf::Zero(2, 4);
  tf.visible = {1, 1};
  tf.mirror = {1, 0};
  dinemo::train::PseudoLabelOptions bad;
  bad.num_azimuth_bins = 0;
  CHECK_THROWS_WITH(dinemo::train::PseudoLabeller(tf, bad), Catch::Contains("num_azimuth_bins"));
  const dinemo::train::PseudoLabeller ok(tf, {});
  dinemo::train::PseudoLabelWorkspace ws;
  CHECK_THROWS_WITH(ok.Label(dinemo::FeatureMap<float>(2, 2, 3), nullptr, ws), Catch::Contains("dimension 3"));
  std::vector<std::uint8_t> mask(3, 1);
  CHECK_THROWS_WITH(ok.Label(dinemo::FeatureMap<float>(2, 2, 4), &mask, ws), Catch::Contains("mask has 3"));
  // Mirror completion needs partners of a left/right symmetric template.
  dinemo::train::TemplateFeatures no_mirror = tf;
  no_mirror.mirror.clear();
  CHECK_THROWS_WITH(dinemo::train::PseudoLabeller(no_mirror, {}), Catch::Contains("TemplateFeatures::mirror"));
  dinemo::train::TemplateFeatures lopsided = tf;
  lopsided.mirror_mismatch = 0.2;
  CHECK_THROWS_WITH(dinemo::train::PseudoLabeller(lopsided, {}), Catch::Contains("not left/right symmetric"));
  dinemo::train::PseudoLabelOptions off;
  off.mirror_complete = false;
  CHECK_NOTHROW(dinemo::train::PseudoLabeller(lopsided, off));
}

TEST_CASE("an orientation vote that cannot tell front from back is decided by the re-match, or keeps the raw matches",
          "[train][pseudo]") {
  // Twelve views at 30° steps. Vertex 0 is seen only from view 0 (bin 0), vertex 1 only from
  // view 6 (the opposite bin), vertices 2 and 3 from everywhere. Features e0…e3, unit.
  constexpr int N = 4, D = 4, V = 12;
  dinemo::train::TemplateFeatures tf;
  for (int v = 0; v < V; ++v) tf.views.push_back({v * kPi / 6, 0.0, 0.0, 5.0});
  tf.num_vertices = N;
  tf.features = dinemo::train::RowMatrixf::Zero(V * N, D);
  tf.visible.assign(V * N, 0);
  for (int v = 0; v < V; ++v)
    for (int i = 0; i < N; ++i)
      if (i >= 2 || (i == 0 && v == 0) || (i == 1 && v == 6)) {
        tf.visible[static_cast<std::size_t>(v * N + i)] = 1;
        tf.features(v * N + i, i) = 1.0f;
      }
  tf.mirror = {0, 1, 2, 3};  // no partners: step 5 leaves the labels alone
  // An image of 8 patches: `plain` exactly like vertex 2, then `front` exactly like vertex 0, the
  // rest like vertex 1 with some of vertex 2 (cosine 0.894 to vertex 1, 0.447 to vertex 2). A
  // plain patch matches vertex 2 best in every view; the first (view 0) is its vote.
  const auto image = [](int front, int plain = 0) {
    dinemo::FeatureMap<float> fm(2, 4, D);
    for (int p = 0; p < 8; ++p) {
      float* f = fm.data() + p * D;
      if (p < plain) {
        f[2] = 1.0f;
      } else if (p < plain + front) {
        f[0] = 1.0f;
      } else {
        f[1] = 1.0f / std::sqrt(1.25f);
        f[2] = 0.5f / std::sqrt(1.25f);
      }
    }
    return fm;
  };
  const float c1 = 1.0f / std::sqrt(1.25f);  // a vertex-1 patch's cosine to vertex 1
  dinemo::train::PseudoLabelWorkspace ws;
  dinemo::train::PseudoLabelOptions raw_options;
  raw_options.bidirectional = false;
  const dinemo::train::PseudoLabeller raw(tf, raw_options);
  const dinemo::train::PseudoLabeller bi_keep(tf, {});  // max_opposite_vote 0.65, raw matches kept
  dinemo::train::PseudoLabelOptions rematch;
  rematch.rematch_ambiguous = true;
  const dinemo::train::PseudoLabeller bi(tf, rematch);
  dinemo::train::PseudoLabelOptions always;
  always.max_opposite_vote = 1.0f;
  const dinemo::train::PseudoLabeller bi_always(tf, always);
  const auto same_labels = [](const dinemo::train::PseudoLabels& a, const dinemo::train::PseudoLabels& b) {
    for (std::size_t k = 0; k < a.positions.size(); ++k)
      if (!(a.positions[k] == b.positions[k] || (std::isnan(a.positions[k]) && std::isnan(b.positions[k])))) return false;
    return a.patch_vertex == b.patch_vertex;
  };
  {
    // Votes 4 (bin 0) against 4 · 0.894 (bin 6): a ratio of 0.894, ambiguous.
    const auto fm = image(4);
    const auto r = raw.Label(fm, nullptr, ws);
    const auto k = bi_keep.Label(fm, nullptr, ws);
    CHECK(k.voted_bin == 0);
    CHECK(k.bin_votes[6] == Approx(4 * c1));
    CHECK(k.orientation_ambiguous);
    CHECK_FALSE(k.vote_overruled);
    CHECK(same_labels(k, r));
    CHECK(std::isfinite(k.scores[1]));  // vertex 1 keeps its raw match
    // Trusted anyway: vertex 1 is hidden from bin 0, so its patches go to vertex 2.
    const auto a = bi_always.Label(fm, nullptr, ws);
    CHECK_FALSE(a.orientation_ambiguous);
    CHECK_FALSE(std::isfinite(a.scores[1]));
    CHECK(std::isfinite(a.scores[2]));
    // Re-matched: bin 0 scores 4 · 1 + 4 · 0.447, bin 6 0 + 4 · 0.894 (vertex 0 hidden and
    // penalised to 0), so the vote's winner stays and the labels are those of bin 0.
    const auto b = bi.Label(fm, nullptr, ws);
    CHECK(b.orientation_ambiguous);
    CHECK(b.voted_bin == 0);
    CHECK_FALSE(b.vote_overruled);
    CHECK(same_labels(b, a));
  }
  {
    // Three plain patches and one front patch vote 4 for bin 0, four vertex-1 patches 4 · 0.894
    // for bin 6: ambiguous. The plain patches score 1 in both re-matches; the others 1 + 4 · 0.447
    // = 2.79 from bin 0 and 0 + 4 · 0.894 = 3.58 from bin 6, which overrules the vote.
    const auto fm = image(1, 3);
    const auto k = bi_keep.Label(fm, nullptr, ws);
    CHECK(k.voted_bin == 0);
    CHECK(k.bin_votes[0] == Approx(4.0));
    CHECK(k.bin_votes[6] == Approx(4 * c1));
    CHECK(same_labels(k, raw.Label(fm, nullptr, ws)));
    const auto b = bi.Label(fm, nullptr, ws);
    CHECK(b.orientation_ambiguous);
    CHECK(b.vote_overruled);
    CHECK(b.voted_bin == 6);
    CHECK(b.scores[1] == Approx(c1));  // vertex 1, visible from bin 6, keeps its patches
    CHECK(b.scores[2] == Approx(1.0));
    CHECK(b.scores[0] == Approx(0.0).margin(1e-6));  // vertex 0, hidden from bin 6: penalised to 0
    for (int p = 4; p < 8; ++p) CHECK(b.patch_vertex[static_cast<std::size_t>(p)] == 1);
    // Trusting the vote labels the vertex-1 patches as vertex 2 instead.
    const auto a = bi_always.Label(fm, nullptr, ws);
    CHECK(a.voted_bin == 0);
    for (int p = 4; p < 8; ++p) CHECK(a.patch_vertex[static_cast<std::size_t>(p)] == 2);
  }
  {
    // Votes 6 against 2 · 0.894: a ratio of 0.30, trusted.
    const auto fm = image(6);
    const auto b = bi.Label(fm, nullptr, ws);
    CHECK(b.voted_bin == 0);
    CHECK_FALSE(b.orientation_ambiguous);
    CHECK_FALSE(b.vote_overruled);
    CHECK_FALSE(std::isfinite(b.scores[1]));
    CHECK_FALSE(same_labels(b, raw.Label(fm, nullptr, ws)));
  }
  dinemo::train::PseudoLabelOptions bad;
  bad.max_opposite_vote = 1.5f;
  CHECK_THROWS_WITH(dinemo::train::PseudoLabeller(tf, bad), Catch::Contains("max_opposite_vote"));
}

TEST_CASE("mirror completion: unmatched vertices take their matched mirror partner's label", "[train][pseudo]") {
  Setup s;
  ColourRenderer render{s.mesh, PatternColours(s.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  const auto tf = TemplateOf(s, render, extractor);
  // The cuboid is left/right symmetric: the partner map is an involution onto the mirrored positions.
  REQUIRE(tf.mirror.size() == static_cast<std::size_t>(s.mesh.NumVertices()));
  CHECK(tf.mirror_mismatch < 1e-9);
  const auto [lo, hi] = s.mesh.BoundingBox();
  for (Eigen::Index i = 0; i < s.mesh.NumVertices(); ++i) {
    const auto m = tf.mirror[static_cast<std::size_t>(i)];
    CHECK(tf.mirror[static_cast<std::size_t>(m)] == i);
    CHECK(s.mesh.vertices(m, 0) == Approx(lo.x() + hi.x() - s.mesh.vertices(i, 0)).margin(1e-9));
    CHECK(s.mesh.vertices(m, 1) == Approx(s.mesh.vertices(i, 1)).margin(1e-9));
  }
  const auto T = dinemo::ViewpointToPose(dinemo::Pascal3DViewpointd{80 * kPi / 180, 10 * kPi / 180, 0.0, 5.0});
  const auto [fm, mask] = RenderView(s, render, extractor, T);
  dinemo::train::PseudoLabelWorkspace ws;
  dinemo::train::PseudoLabelOptions plain;
  plain.mirror_complete = false;
  const auto before = dinemo::train::PseudoLabeller(tf, plain).Label(fm, &mask, ws);
  const auto after = dinemo::train::PseudoLabeller(tf, {}).Label(fm, &mask, ws);
  CHECK(before.mirrored.empty());
  REQUIRE(after.mirrored.size() == tf.mirror.size());
  int completed = 0;
  for (std::size_t j = 0; j < tf.mirror.size(); ++j) {
    const auto m = static_cast<std::size_t>(tf.mirror[j]);
    if (!after.mirrored[j]) {
      // Matched labels are those of the plain run.
      CHECK(std::isfinite(after.scores[j]) == std::isfinite(before.scores[j]));
      continue;
    }
    ++completed;
    CHECK(!std::isfinite(before.scores[j]));
    REQUIRE(std::isfinite(before.scores[m]));
    CHECK(after.positions[2 * j] == before.positions[2 * m]);
    CHECK(after.positions[2 * j + 1] == before.positions[2 * m + 1]);
  }
  // A near-side view leaves the far side unmatched: most of it gets its partner's label.
  CHECK(completed > 20);
  CHECK(after.NumLabelled() == before.NumLabelled() + completed);
}

TEST_CASE("max over views: the packed per-view GEMM equals its naive twin", "[train][pseudo]") {
  using dinemo::train::RowMatrixf;
  std::mt19937 rng(9);
  std::normal_distribution<float> n01;
  dinemo::train::TemplateFeatures tf;
  const int V = 7, N = 53, D = 16, P = 41;
  tf.views.resize(V);
  for (int v = 0; v < V; ++v) tf.views[static_cast<std::size_t>(v)].azimuth = 2 * std::numbers::pi * v / V;
  tf.num_vertices = N;
  tf.features = RowMatrixf::Zero(V * N, D);
  tf.visible.assign(static_cast<std::size_t>(V) * N, 0);
  for (int v = 0; v < V; ++v)
    for (int i = 0; i < N; ++i) {
      // View 3 sees nothing; elsewhere about 60% of the vertices are visible.
      if (v == 3 || rng() % 10 >= 6) continue;
      tf.visible[static_cast<std::size_t>(v) * N + i] = 1;
      for (int d = 0; d < D; ++d) tf.features(v * N + i, d) = n01(rng);
      tf.features.row(v * N + i).normalize();
    }
  dinemo::train::PseudoLabelWorkspace ws;
  ws.fg.resize(P, D);
  for (int p = 0; p < P; ++p) {
    for (int d = 0; d < D; ++d) ws.fg(p, d) = n01(rng);
    ws.fg.row(p).normalize();
  }
  tf.mirror.resize(N);
  for (int i = 0; i < N; ++i) tf.mirror[static_cast<std::size_t>(i)] = N - 1 - i;
  const dinemo::train::PseudoLabeller labeller(tf, {});
  labeller.BestOverViews(ws);
  RowMatrixf best;
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> view;
  dinemo::train::NaiveBestOverViews(tf, ws.fg, best, view);
  REQUIRE(ws.best.rows() == P);
  REQUIRE(ws.best.cols() == N);
  int unseen = 0;
  for (int p = 0; p < P; ++p)
    for (int i = 0; i < N; ++i) {
      if (view(p, i) < 0) {
        ++unseen;
        CHECK(ws.best_view(p, i) == -1);
        CHECK(std::isinf(ws.best(p, i)));
        continue;
      }
      CHECK(ws.best(p, i) == Approx(best(p, i)).margin(1e-5));
      // A different view is fine only where the two similarities tie to float precision.
      if (ws.best_view(p, i) != view(p, i)) {
        const int w = ws.best_view(p, i);
        REQUIRE(w >= 0);
        CHECK(tf.visible[static_cast<std::size_t>(w) * N + i] == 1);
        CHECK(std::abs(ws.fg.row(p).dot(tf.features.row(w * N + i)) - best(p, i)) < 1e-5);
      }
    }
  // With 6 views at 60% a few vertices are seen by none (0.4^6 ≈ 0.4%): mostly seen.
  CHECK(unseen < P * N / 20);
}

TEST_CASE("MeasurePseudoLabels sums the per-image qualities and counts side views and votes", "[train][pseudo]") {
  Setup s;
  ColourRenderer render{s.mesh, PatternColours(s.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  const auto tf = TemplateOf(s, render, extractor);
  std::vector<dinemo::train::ZeroShotImage> images;
  for (double az_deg : {20.0, 75.0, 200.0, 260.0}) {  // 75° and 260° are near-side views
    const dinemo::Pascal3DViewpointd vp{az_deg * kPi / 180, 10 * kPi / 180, 0.0, 5.0};
    dinemo::train::ZeroShotImage z;
    z.id = std::to_string(static_cast<int>(az_deg));
    z.camera = s.cam;
    z.T_cam_obj = dinemo::ViewpointToPose(vp);
    auto view = RenderView(s, render, extractor, *z.T_cam_obj);
    z.features = std::move(view.features);
    z.mask = std::move(view.mask);
    images.push_back(std::move(z));
  }
  images.push_back(images.front());
  images.back().T_cam_obj.reset();  // no truth: skipped
  const dinemo::train::PseudoLabelOptions o;
  const auto r = dinemo::train::MeasurePseudoLabels(images, s.mesh, tf, o);
  CHECK(r.images == 4);
  CHECK(r.side_images == 2);
  // The same sums from the per-image pieces.
  dinemo::train::PseudoLabelOptions raw_o = o, bi_o = o;
  raw_o.bidirectional = false;
  bi_o.bidirectional = true;
  const dinemo::train::PseudoLabeller raw(tf, raw_o), bi(tf, bi_o);
  dinemo::train::PseudoLabelWorkspace ws;
  int raw_labelled = 0, raw_correct = 0, bi_correct = 0, side_correct = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    const auto& im = images[k];
    const auto qr = dinemo::train::EvaluatePseudoLabels(raw.Label(im.features, &im.mask, ws), s.mesh,
                                                        *im.T_cam_obj, s.cam, 8, 8.0);
    const auto qb = dinemo::train::EvaluatePseudoLabels(bi.Label(im.features, &im.mask, ws), s.mesh,
                                                        *im.T_cam_obj, s.cam, 8, 8.0);
    raw_labelled += qr.labelled;
    raw_correct += qr.correct;
    bi_correct += qb.correct;
    if (k == 1 || k == 3) side_correct += qb.correct;
  }
  CHECK(r.raw.labelled == raw_labelled);
  CHECK(r.raw.correct == raw_correct);
  CHECK(r.bidirectional.correct == bi_correct);
  CHECK(r.bidirectional_side.correct == side_correct);
  // On renderings of the template itself the vote is right or one bin off, never flipped.
  CHECK(r.vote_correct + r.vote_adjacent == 4);
  CHECK(r.vote_flipped == 0);
  CHECK(r.vote_correct >= 2);
}
