// vMF likelihoods: values against a naive twin written from the formulas, the fixed-face path
// against the rasteriser's barycentrics, analytic pose gradients against central differences and
// ceres::Jet, and the 144-pose grid.
#ifdef DINEMO_TEST_WITH_CERES
#include "ceres_before_catch.hpp"
#endif
#include <catch2/catch.hpp>

#include <numbers>

#include "dinemo/likelihood/init_grid.hpp"
#include "dinemo/core/se3.hpp"
#include "dinemo/likelihood/vmf.hpp"
#include "synthetic_scene.hpp"


using namespace dinemo;
using dinemo::test::NaiveRaster;

namespace {
using test::kDeg;

struct Scene {
  NeuralMesh<float> nm;
  PinholeCamerad cam;
  test::SyntheticImage img;
  Rigid3d T_render;  // the pose to evaluate (near, not at, the true one)
  NaiveRaster raster;
};

Scene MakeScene(unsigned seed) {
  Scene s{test::RandomNeuralMesh(16, 6, seed), test::CarFeatureCamera(), {}, {}, {}};
  const Pascal3DViewpointd vp{0.8, 0.3, 0.1, 5.0};
  s.img = test::RenderSyntheticImage(s.nm, ViewpointToPose(vp), s.cam, 0.2, seed + 1);
  s.T_render = ViewpointToPose(Pascal3DViewpointd{0.8 + 4 * kDeg, 0.3 - 3 * kDeg, 0.1 + 2 * kDeg, 5.1});
  test::NaiveRasterize(s.nm.mesh, s.T_render, s.cam, s.raster);
  return s;
}

// Naive twin of EvaluateLoss written directly from the formulas in vmf.hpp.
double NaiveLoss(const Scene& s, LikelihoodVariant variant, const std::vector<std::uint8_t>* mask,
                 double kappa) {
  const auto& F = s.img.features;
  const auto& B = s.nm.background_features;
  Eigen::VectorXd beta = B.cast<double>().colwise().sum().transpose();
  beta.normalize();
  double sum = 0;
  for (std::size_t p = 0; p < F.NumPixels(); ++p) {
    const Eigen::VectorXd f = F.Matrix().row(static_cast<Eigen::Index>(p)).cast<double>().transpose();
    double c;
    if (variant == LikelihoodVariant::kNemo) {
      c = f.dot(beta);
    } else {
      c = -1e9;
      for (Eigen::Index k = 0; k < B.rows(); ++k) c = std::max(c, f.dot(B.row(k).cast<double>().transpose()));
    }
    double o = 0;
    const int face = s.raster.face_id[p];
    if (face >= 0) {
      Eigen::VectorXd fbar = Eigen::VectorXd::Zero(f.size());
      for (int j = 0; j < 3; ++j)
        fbar += s.raster.bary[3 * p + j] * s.nm.vertex_features.row(s.nm.mesh.faces(face, j)).cast<double>().transpose();
      o = f.dot(fbar);
    }
    if (variant == LikelihoodVariant::kNemo) {
      sum += std::max(0.0, o - c);
    } else {
      const bool fg = mask ? (*mask)[p] != 0 : face >= 0;
      sum += fg ? o : c;
    }
  }
  const double hw = static_cast<double>(F.NumPixels());
  return variant == LikelihoodVariant::kNemo ? 1.0 - sum / hw : -kappa * sum / hw;
}

// Loss at Exp(δ) T with faces fixed, generic in T (δ = (ρ, φ)).
template <typename T>
T PerturbedLoss(const Scene& s, const LikelihoodImage& image, const T* delta) {
  const Eigen::Matrix3d R0 = s.T_render.RotationMatrix();
  const Eigen::Vector3d t0 = s.T_render.translation();
  Eigen::Matrix<T, 3, 3> dR;
#ifdef DINEMO_TEST_WITH_CERES
  ceres::AngleAxisToRotationMatrix(delta + 3, dR.data());
#else
  Eigen::Matrix<T, 3, 1> phi(delta[3], delta[4], delta[5]);
  dR = Eigen::AngleAxis<T>(phi.norm(), phi.normalized()).toRotationMatrix();
#endif
  const Eigen::Matrix<T, 3, 3> R = dR * R0.cast<T>();
  const Eigen::Matrix<T, 3, 1> t = dR * t0.cast<T>() + Eigen::Matrix<T, 3, 1>(delta[0], delta[1], delta[2]);
  return EvaluateLossFixedFaces<T, Eigen::Dynamic>(image, s.raster, s.nm, R, t, s.cam);
}
}  // namespace

TEST_CASE("clutter scores match their definitions", "[likelihood][vmf]") {
  const Scene s = MakeScene(11);
  std::vector<float> c_nemo, c_dinemo;
  ClutterScores<Eigen::Dynamic>(s.img.features.View(), s.nm.background_features, LikelihoodVariant::kNemo, c_nemo);
  ClutterScores<Eigen::Dynamic>(s.img.features.View(), s.nm.background_features, LikelihoodVariant::kDinemo, c_dinemo);
  const Eigen::VectorXf beta = s.nm.background_features.colwise().sum().normalized().transpose();
  for (std::size_t p = 0; p < c_nemo.size(); p += 37) {
    const Eigen::VectorXf f = s.img.features.Matrix().row(static_cast<Eigen::Index>(p)).transpose();
    CHECK(c_nemo[p] == Approx(f.dot(beta)).margin(1e-5));
    float best = -2;
    for (Eigen::Index k = 0; k < s.nm.background_features.rows(); ++k)
      best = std::max(best, f.dot(s.nm.background_features.row(k).transpose()));
    CHECK(c_dinemo[p] == Approx(best).margin(1e-5));
  }
}

namespace {
// The scene's image prepared for `variant` at concentration `kappa`, with the scene's mask or none.
LikelihoodImage SceneImage(const Scene& s, LikelihoodVariant variant, double kappa, bool with_mask) {
  LikelihoodImage image;
  image.Prepare<Eigen::Dynamic>(s.img.features.View(), s.nm.background_features, {variant, kappa},
                                with_mask ? &s.img.mask : nullptr);
  return image;
}
}  // namespace

TEST_CASE("loss values equal the naive twin for both variants", "[likelihood][vmf]") {
  const Scene s = MakeScene(12);
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    for (const bool with_mask : {false, true}) {
      const auto* mask = with_mask ? &s.img.mask : nullptr;
      const LikelihoodImage image = SceneImage(s, variant, 2.0, with_mask);
      const double ref = NaiveLoss(s, variant, variant == LikelihoodVariant::kDinemo ? mask : nullptr, 2.0);
      CHECK(EvaluateLoss<Eigen::Dynamic>(image, s.raster, s.nm) == Approx(ref).margin(1e-6));
      // Same pose, barycentrics from the ray-plane formula instead of the raster: same value.
      const double fixed = EvaluateLossFixedFaces<double, Eigen::Dynamic>(
          image, s.raster, s.nm, s.T_render.RotationMatrix(), s.T_render.translation(), s.cam);
      CHECK(fixed == Approx(ref).margin(1e-5));
    }
  }
}

TEST_CASE("the true pose scores better than nearby and far poses", "[likelihood][vmf]") {
  const Scene s = MakeScene(13);
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    const LikelihoodImage image = SceneImage(s, variant, 1.0, true);
    NaiveRaster r;
    test::NaiveRasterize(s.nm.mesh, s.img.T_cam_obj, s.cam, r);
    const double at_truth = EvaluateLoss<Eigen::Dynamic>(image, r, s.nm);
    for (const double da : {5.0, 20.0, 90.0, 180.0}) {
      test::NaiveRasterize(s.nm.mesh, ViewpointToPose(Pascal3DViewpointd{0.8 + da * kDeg, 0.3, 0.1, 5.0}), s.cam, r);
      CHECK(EvaluateLoss<Eigen::Dynamic>(image, r, s.nm) > at_truth);
    }
  }
}

TEST_CASE("analytic pose gradient matches central differences (and Jet)", "[likelihood][vmf]") {
  const Scene s = MakeScene(14);
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    for (const bool with_mask : {false, true}) {
      const LikelihoodImage image = SceneImage(s, variant, 1.5, with_mask);
      Eigen::Matrix<double, 6, 1> grad;
      const double L = EvaluateLossAndGradient<Eigen::Dynamic>(image, s.raster, s.nm, s.T_render, s.cam, &grad);
      const double zero[6] = {0, 0, 0, 0, 0, 0};
      CHECK(L == Approx(PerturbedLoss<double>(s, image, zero)).margin(1e-9));
      REQUIRE(grad.norm() > 1e-4);
      const double h = 1e-6;
      for (int i = 0; i < 6; ++i) {
        double dp[6] = {0, 0, 0, 0, 0, 0}, dm[6] = {0, 0, 0, 0, 0, 0};
        dp[i] = h;
        dm[i] = -h;
        const double fd = (PerturbedLoss<double>(s, image, dp) - PerturbedLoss<double>(s, image, dm)) / (2 * h);
        // The NeMo relu switches where o = c; a pixel crossing within ±h breaks the difference.
        CHECK(grad[i] == Approx(fd).margin(2e-6 * grad.norm() + 1e-9));
      }
#ifdef DINEMO_TEST_WITH_CERES
      using J = ceres::Jet<double, 6>;
      J delta[6];
      for (int i = 0; i < 6; ++i) delta[i] = J(0.0, i);
      const J Lj = PerturbedLoss<J>(s, image, delta);
      CHECK(Lj.a == Approx(L).margin(1e-9));
      for (int i = 0; i < 6; ++i) CHECK(Lj.v[i] == Approx(grad[i]).margin(1e-9 + 1e-7 * grad.norm()));
#endif
    }
  }
}

TEST_CASE("mesh edges pair every edge of a closed cuboid with its two faces", "[likelihood][vmf][silhouette]") {
  const auto mesh = BuildCuboidTemplate<float>(CarBox(), Eigen::Vector3i(3, 4, 2));
  MeshEdges edges;
  edges.Build(mesh);
  // Closed and manifold once the sides' shared vertices are welded: E = 3F/2, each edge with two
  // distinct faces that both contain it (at its vertices' positions).
  REQUIRE(edges.edges.size() == static_cast<std::size_t>(3 * mesh.NumFaces() / 2));
  for (const auto& e : edges.edges) {
    REQUIRE(e.f[1] >= 0);
    CHECK(e.f[0] != e.f[1]);
    for (const std::int32_t f : e.f) {
      int found = 0;
      for (int j = 0; j < 3; ++j)
        for (const std::int32_t v : e.v) found += mesh.vertices.row(mesh.faces(f, j)) == mesh.vertices.row(v);
      CHECK(found == 2);
    }
  }
}

TEST_CASE("mesh edges give boundary and non-manifold edges one face each", "[likelihood][vmf][silhouette]") {
  // A unit square of two triangles, plus a third triangle on the diagonal (0, 2): the square's
  // four sides are boundary edges, the diagonal is shared by three faces, and the third
  // triangle's two other sides are boundaries. Vertex 4 repeats vertex 0's position.
  TriangleMesh<float> mesh;
  mesh.vertices.resize(6, 3);
  mesh.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 0.5f, 0.5f, 1;
  mesh.faces.resize(3, 3);
  mesh.faces << 0, 1, 2, 4, 2, 3, 0, 2, 5;
  MeshEdges edges;
  edges.Build(mesh);
  // 4 square sides + 3 entries for the diagonal + 2 sides of the third triangle.
  REQUIRE(edges.edges.size() == 9);
  int diagonal = 0, two_faced = 0;
  for (const auto& e : edges.edges) {
    CHECK(e.v[0] != 4);  // welded to vertex 0
    CHECK(e.v[1] != 4);
    two_faced += e.f[1] >= 0;
    const bool is_diagonal = (e.v[0] == 0 && e.v[1] == 2) || (e.v[0] == 2 && e.v[1] == 0);
    diagonal += is_diagonal;
  }
  CHECK(two_faced == 0);
  CHECK(diagonal == 3);
}

TEST_CASE("the silhouette term's gradient matches central differences", "[likelihood][vmf][silhouette]") {
  const Scene s = MakeScene(15);
  MeshEdges edges;
  edges.Build(s.nm.mesh);
  SilhouetteScratch scratch;
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    for (const bool with_mask : {false, true}) {
      const LikelihoodImage image = SceneImage(s, variant, 1.5, with_mask);
      Eigen::Matrix<double, 6, 1> grad;
      const double S = SilhouetteSum<Eigen::Dynamic>(image, s.raster, s.nm, edges, s.T_render, s.cam, scratch, &grad);
      CHECK(SilhouetteSum<Eigen::Dynamic>(image, s.raster, s.nm, edges, s.T_render, s.cam, scratch, nullptr) == S);
      CHECK(S != 0.0);
      REQUIRE(grad.norm() > 1e-3);
      const auto at = [&](int i, double h) {
        Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
        xi[i] = h;
        return SilhouetteSum<Eigen::Dynamic>(image, s.raster, s.nm, edges, ExpSE3(xi) * s.T_render, s.cam, scratch,
                                             nullptr);
      };
      const double h = 1e-7;
      for (int i = 0; i < 6; ++i)
        CHECK(grad[i] == Approx((at(i, h) - at(i, -h)) / (2 * h)).margin(1e-5 * grad.norm()));
    }
  }
}

TEST_CASE("with a uniform object the smoothed loss measures the silhouette's area", "[likelihood][vmf][silhouette]") {
  // A box seen face-on, every feature the same unit vector, a mask over the whole map and
  // background features orthogonal to it: the pixel term is κ on covered pixels and 0 elsewhere,
  // so −L·HW/κ counts covered pixel centres and −(L + LossScale·S)·HW/κ should be the area of
  // the near face's projection (a rectangle), to within a pixel at its corners.
  NeuralMesh<float> nm;
  const Box3 box{Eigen::Vector3d(-0.4, -0.3, -0.2), Eigen::Vector3d(0.4, 0.3, 0.2)};
  nm.mesh = BuildCuboidTemplate<float>(box, Eigen::Vector3i(5, 4, 3));
  nm.vertex_features = FeatureMatrix<float, Eigen::Dynamic>::Zero(nm.mesh.NumVertices(), 4);
  nm.vertex_features.col(0).setOnes();
  nm.background_features = FeatureMatrix<float, Eigen::Dynamic>::Zero(1, 4);
  nm.background_features(0, 1) = 1;
  const PinholeCamerad cam{60.0, 60.0, 32.0, 24.0, 64, 48};
  FeatureMap<float> F(cam.height, cam.width, 4, 8);
  F.Matrix().setZero();
  F.Matrix().col(0).setOnes();
  const std::vector<std::uint8_t> mask(F.NumPixels(), 1);
  LikelihoodImage image;
  const double kappa = 2.0;
  image.Prepare<Eigen::Dynamic>(F.View(), nm.background_features, {LikelihoodVariant::kDinemo, kappa}, &mask);
  MeshEdges edges;
  edges.Build(nm.mesh);
  SilhouetteScratch scratch;
  const double to_area = -static_cast<double>(F.NumPixels()) / kappa;
  double worst_discrete = 0, worst_smooth = 0;
  for (double z = 3.0; z <= 4.0; z += 0.0625) {
    // Off-centre and turned in the image plane, so that edges fall anywhere between centres.
    const Rigid3d T(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix(), Eigen::Vector3d(0.07, -0.05, z));
    NaiveRaster raster;
    test::NaiveRasterize(nm.mesh, T, cam, raster);
    Eigen::Matrix<double, 6, 1> g, gs;
    const double L = EvaluateLossAndGradient<Eigen::Dynamic>(image, raster, nm, T, cam, &g);
    const double S = SilhouetteSum<Eigen::Dynamic>(image, raster, nm, edges, T, cam, scratch, &gs);
    const double near = z + box.min.z();
    const double area = (cam.fx * 0.8 / near) * (cam.fy * 0.6 / near);
    worst_discrete = std::max(worst_discrete, std::abs(L * to_area - area));
    worst_smooth = std::max(worst_smooth, std::abs((L + image.LossScale() * S) * to_area - area));
    // L's own gradient is zero here (o = 1 on every face); the smoothed loss's gradient in the
    // depth direction is the area's, dA/dz = −2A/z_near, to within the corner terms.
    CHECK(g.norm() < 1e-9);
    const double dA_dz = (image.LossScale() * gs[2]) * to_area;
    CHECK(dA_dz == Approx(-2 * area / near).epsilon(0.06));
  }
  CHECK(worst_smooth < 1.0);
  CHECK(worst_discrete > 2 * worst_smooth);
}

TEST_CASE("NeMo's 144-pose grid and hypothesis scoring", "[likelihood][init]") {
  const auto grid = ViewpointGrid({});
  REQUIRE(grid.size() == 144);
  CHECK(grid.front().azimuth == 0.0);
  CHECK(grid.front().elevation == Approx(-30 * kDeg));
  CHECK(grid.front().theta == Approx(-30 * kDeg));
  CHECK(grid.back().azimuth == Approx(2 * std::numbers::pi * 11 / 12));
  CHECK(grid.back().elevation == Approx(60 * kDeg));
  CHECK(grid.back().distance == 5.0);
  ViewpointGridOptions bad;
  bad.num_azimuths = 0;
  CHECK_THROWS_AS(bad.Check(), Error);
  bad = {};
  bad.elevations_deg = {100};
  CHECK_THROWS_AS(ViewpointGrid(bad), Error);

  // An image rendered exactly at grid pose 77: scoring all 144 must rank it first.
  const auto nm = test::RandomNeuralMesh(16, 6, 21);
  const auto cam = test::CarFeatureCamera();
  const auto img = test::RenderSyntheticImage(nm, ViewpointToPose(grid[77]), cam, 0.3, 22);
  for (const auto variant : {LikelihoodVariant::kNemo, LikelihoodVariant::kDinemo}) {
    LikelihoodImage image;
    image.Prepare<Eigen::Dynamic>(img.features.View(), nm.background_features, {variant, 1.0}, nullptr);
    NaiveRaster raster;
    std::vector<ScoredViewpoint> best;
    ScoreViewpoints<Eigen::Dynamic>(image, nm, grid, 5,
                                    [&](const Rigid3d& T, NaiveRaster& out) { test::NaiveRasterize(nm.mesh, T, cam, out); },
                                    raster, best);
    REQUIRE(best.size() == 5);
    CHECK(best[0].viewpoint.azimuth == grid[77].azimuth);
    CHECK(best[0].viewpoint.elevation == grid[77].elevation);
    CHECK(best[0].viewpoint.theta == grid[77].theta);
    for (std::size_t i = 1; i < best.size(); ++i) CHECK(best[i - 1].loss <= best[i].loss);
  }
}
