#pragma once
/// \file
/// Simulated feature datasets (docs/method.md §6): feature maps rendered from a neural mesh at
/// PASCAL3D+-like poses, with per-pixel noise, background clutter, occluders at levels L0–L3,
/// shape variation and the two ambiguity knobs of synth/symmetric_features.hpp.
///
/// Generative model of one scene s at level L (all draws from streams of Rng(seed, ·), so a scene
/// does not depend on the others, and the four levels of a scene differ only under occluders):
///  1. viewpoint ~ PoseDistributionOptions; T_cam_obj = ViewpointToPose(viewpoint).
///  2. shape: the template deformed by per-axis scales U[1 − j, 1 + j], a width taper
///     x ↦ x (1 + t y / l) and a height slant (z − z₀) ↦ (z − z₀)(1 + h y / l) (l = the
///     template's half length, z₀ its bottom; t, h ~ U[−taper, taper], U[−slant, slant]); the
///     vertex features stay attached to their vertices, the annotation keeps the template's pose.
///  3. rasterise (render/rasterizer.hpp) into the feature-map camera (the crop camera divided by
///     the stride; car default 32 × 84, focal 375, principal point at the centre).
///  4. object pixels: the barycentric mix of the face's vertex features, normalised;
///     background pixels: the feature of their Voronoi cell among `clutter_cells` random seeds,
///     each cell a random background-bank row, or with `distractor_prob` a random vertex feature
///     (object-like clutter).
///  5. occluders (synth/occluder.hpp) at level L cover 20–40 / 40–60 / 60–80 % of the object
///     pixels; each occluder takes one random background-bank row.
///  6. noise: f ← normalise(f + σ g / √D), g ~ N(0, I_D) per pixel, so |noise| ≈ σ and the
///     cosine to the clean feature is about 1/√(1 + σ²).
///  7. mask: 255 where the object is visible (rendered and not occluded), else 0.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/synth/occluder.hpp"
#include "dinemo/synth/pose_distribution.hpp"
#include "dinemo/synth/random.hpp"
#include "dinemo/synth/symmetric_features.hpp"

namespace dinemo::synth {

struct ShapeVariationOptions {
  double scale_jitter = 0.08;  ///< j: per-axis scale in [1 − j, 1 + j]
  double taper = 0.1;          ///< width taper bound
  double slant = 0.1;          ///< height slant bound

  void Check() const {
    for (double v : {scale_jitter, taper, slant})
      DINEMO_CHECK(std::isfinite(v) && v >= 0 && v < 0.5,
                   "ShapeVariationOptions: scale_jitter, taper and slant must be in [0, 0.5), got ", v);
  }
};

/// Applies step 2 of the file comment with draws from `rng`.
[[nodiscard]] inline TriangleMesh<double> DeformTemplate(const TriangleMesh<double>& mesh,
                                                         const ShapeVariationOptions& o, Rng& rng) {
  o.Check();
  const auto [lo, hi] = mesh.BoundingBox();
  const double half_len = std::max(1e-12, 0.5 * (hi.y() - lo.y()));
  const Eigen::Vector3d s(rng.Uniform(1 - o.scale_jitter, 1 + o.scale_jitter),
                          rng.Uniform(1 - o.scale_jitter, 1 + o.scale_jitter),
                          rng.Uniform(1 - o.scale_jitter, 1 + o.scale_jitter));
  const double t = rng.Uniform(-o.taper, o.taper), h = rng.Uniform(-o.slant, o.slant);
  TriangleMesh<double> out = mesh;
  for (Eigen::Index i = 0; i < out.NumVertices(); ++i) {
    const double x = mesh.vertices(i, 0), y = mesh.vertices(i, 1), z = mesh.vertices(i, 2);
    out.vertices(i, 0) = s.x() * x * (1 + t * y / half_len);
    out.vertices(i, 1) = s.y() * y;
    out.vertices(i, 2) = lo.z() + s.z() * (z - lo.z()) * (1 + h * y / half_len);
  }
  return out;
}

struct SynthFeatureOptions {
  std::uint64_t seed = 0;
  SymmetricFeatureOptions features;    ///< D, the front/back and left/right knobs, bank size
  int target_vertices = 1000;          ///< cuboid resolution (NeMo's 1000 → 1024 vertices)
  int crop_height = 256, crop_width = 672;  ///< NeMo's car crop (image pixels)
  int stride = 8;                      ///< feature-map stride
  double focal = 3000;                 ///< crop focal length (image pixels)
  PoseDistributionOptions pose;
  ShapeVariationOptions shape;
  double noise = 0.5;                  ///< σ of step 6
  int clutter_cells = 24;
  double distractor_prob = 0.1;
  OccluderOptions occluders;

  void Check() const {
    features.Check();
    pose.Check();
    shape.Check();
    occluders.Check();
    DINEMO_CHECK(target_vertices >= 8 && target_vertices <= 1000000,
                 "SynthFeatureOptions: target_vertices must be in 8..1e6, got ", target_vertices);
    DINEMO_CHECK(stride >= 1 && crop_height >= stride && crop_width >= stride && crop_height <= 16384 &&
                     crop_width <= 16384,
                 "SynthFeatureOptions: crop (", crop_height, "x", crop_width, ") must be at least the stride (",
                 stride, ") and at most 16384");
    DINEMO_CHECK(std::isfinite(focal) && focal > 0, "SynthFeatureOptions: focal must be > 0, got ", focal);
    DINEMO_CHECK(std::isfinite(noise) && noise >= 0 && noise <= 100,
                 "SynthFeatureOptions: noise must be in [0, 100], got ", noise);
    DINEMO_CHECK(clutter_cells >= 1 && clutter_cells <= 100000,
                 "SynthFeatureOptions: clutter_cells must be in 1..1e5, got ", clutter_cells);
    DINEMO_CHECK(distractor_prob >= 0 && distractor_prob <= 1,
                 "SynthFeatureOptions: distractor_prob must be in [0, 1], got ", distractor_prob);
    DINEMO_CHECK(features.num_background >= 1,
                 "SynthFeatureOptions: the clutter needs at least one background feature");
  }
  /// The crop camera (principal point at the crop centre).
  [[nodiscard]] PinholeCamerad CropCamera() const {
    return {focal, focal, 0.5 * crop_width, 0.5 * crop_height, crop_width, crop_height};
  }
  /// The feature-map camera: CropCamera().FeatureMap(stride).
  [[nodiscard]] PinholeCamerad FeatureCamera() const { return CropCamera().FeatureMap(stride); }
};

/// One generated record: the feature map, the visible-object mask and the annotation (file
/// names left empty: the writer chooses them).
struct FeatureSample {
  FeatureMap<float> features;           ///< H×W×D, unit pixels
  std::vector<std::uint8_t> mask;       ///< H·W, 255 visible object, 0 else
  std::vector<std::uint8_t> object;     ///< H·W, 255 where the object is rendered (before occluders)
  Occlusion occlusion;
  DatasetRecord record;
};

/// Rng stream ids of a scene (documented so other tools can reproduce single draws).
[[nodiscard]] inline std::uint64_t SceneStream(int scene, int purpose) {
  return 16ull * (static_cast<std::uint64_t>(scene) + 1) + static_cast<std::uint64_t>(purpose);
}

class SynthFeatureGenerator {
 public:
  explicit SynthFeatureGenerator(const SynthFeatureOptions& options) : o_(options) {
    o_.Check();
    template_ = BuildCuboidTemplate<double>(CarBox(), o_.target_vertices);
    Rng rng(o_.seed, 0);
    neural_mesh_ = MakeSymmetricNeuralMesh<float>(template_, o_.features, rng);
  }

  [[nodiscard]] const SynthFeatureOptions& options() const { return o_; }
  [[nodiscard]] const TriangleMesh<double>& template_mesh() const { return template_; }
  [[nodiscard]] const NeuralMesh<float>& neural_mesh() const { return neural_mesh_; }

  /// Scene `scene` (≥ 0) at `level`. Thread-safe (const, no shared scratch).
  [[nodiscard]] FeatureSample Generate(int scene, OcclusionLevel level) const {
    DINEMO_CHECK(scene >= 0, "SynthFeatureGenerator::Generate: scene must be >= 0, got ", scene);
    const PinholeCamerad cam = o_.FeatureCamera();
    const int W = cam.width, H = cam.height, D = o_.features.dim;
    const auto npix = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
    Rng rng_scene(o_.seed, SceneStream(scene, 1));
    FeatureSample out;
    DatasetRecord& rec = out.record;
    rec.viewpoint = SampleViewpoint(o_.pose, rng_scene);
    const TriangleMesh<double> shape = DeformTemplate(template_, o_.shape, rng_scene);
    const Rigid3d T_cam_obj = ViewpointToPose(rec.viewpoint);
    RasterBuffers raster;
    Rasterize(shape, T_cam_obj, cam, RasterOptions{}, raster);

    // Clean features.
    const auto& C = neural_mesh_.vertex_features;
    const auto& B = neural_mesh_.background_features;
    out.features = FeatureMap<float>(H, W, D, o_.stride);
    out.object.assign(npix, 0);
    Rng rng_clutter(o_.seed, SceneStream(scene, 2));
    std::vector<Eigen::Vector2d> seeds(static_cast<std::size_t>(o_.clutter_cells));
    std::vector<Eigen::VectorXf> cell(seeds.size());
    for (std::size_t k = 0; k < seeds.size(); ++k) {
      seeds[k] = {rng_clutter.Uniform(0, W), rng_clutter.Uniform(0, H)};
      if (rng_clutter.Bernoulli(o_.distractor_prob))
        cell[k] = C.row(rng_clutter.UniformInt(static_cast<std::uint32_t>(C.rows()))).transpose();
      else
        cell[k] = B.row(rng_clutter.UniformInt(static_cast<std::uint32_t>(B.rows()))).transpose();
    }
    for (int r = 0; r < H; ++r) {
      for (int c = 0; c < W; ++c) {
        const std::size_t p = static_cast<std::size_t>(r) * W + c;
        auto f = out.features.At(r, c);
        const std::int32_t face = raster.face_id[p];
        if (face >= 0) {
          out.object[p] = 255;
          Eigen::VectorXf mix = Eigen::VectorXf::Zero(D);
          for (int k = 0; k < 3; ++k)
            mix += raster.bary[3 * p + static_cast<std::size_t>(k)] * C.row(shape.faces(face, k)).transpose();
          const float n = mix.norm();
          f = n > 0 ? Eigen::VectorXf(mix / n) : mix;
        } else {
          std::size_t best = 0;
          double best_d = 1e300;
          for (std::size_t k = 0; k < seeds.size(); ++k) {
            const double d = (seeds[k] - Eigen::Vector2d(c + 0.5, r + 0.5)).squaredNorm();
            if (d < best_d) {
              best_d = d;
              best = k;
            }
          }
          f = cell[best];
        }
      }
    }
    // Occluders.
    Rng rng_occ(o_.seed, SceneStream(scene, 4 + static_cast<int>(level)));
    out.occlusion = GenerateOcclusion(out.object, W, H, level, o_.occluders, rng_occ);
    std::vector<Eigen::VectorXf> occ_feature;
    for (std::size_t k = 0; k < out.occlusion.shapes.size(); ++k)
      occ_feature.push_back(B.row(rng_occ.UniformInt(static_cast<std::uint32_t>(B.rows()))).transpose());
    // Noise (same draws at every level) and the mask.
    Rng rng_noise(o_.seed, SceneStream(scene, 3));
    const float sigma = static_cast<float>(o_.noise / std::sqrt(static_cast<double>(D)));
    out.mask.assign(npix, 0);
    Eigen::VectorXf g(D);
    for (std::size_t p = 0; p < npix; ++p) {
      const int r = static_cast<int>(p / static_cast<std::size_t>(W)), c = static_cast<int>(p % static_cast<std::size_t>(W));
      auto f = out.features.At(r, c);
      for (int k = 0; k < D; ++k) g(k) = static_cast<float>(rng_noise.Normal());
      const std::int16_t occ = out.occlusion.label[p];
      if (occ >= 0) f = occ_feature[static_cast<std::size_t>(occ)];
      f += sigma * g;
      const float n = f.norm();
      if (n > 0) f /= n;
      out.mask[p] = (out.object[p] && occ < 0) ? 255 : 0;
    }
    rec.SetCamera(cam);
    rec.level = static_cast<int>(level);
    rec.occlusion = out.occlusion.fraction;
    rec.scene = scene;
    return out;
  }

 private:
  SynthFeatureOptions o_;
  TriangleMesh<double> template_;
  NeuralMesh<float> neural_mesh_;
};

}  // namespace dinemo::synth
