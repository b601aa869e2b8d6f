#pragma once
/// \file
/// SynthChairs: procedural chairs (synth/chair_model.hpp) rendered exactly as SynthCars renders
/// cars (RenderSynthScene: random backgrounds, occluders, noise, keypoint visibility), a second
/// category of another shape and topology for the any-category benchmark (docs/benchmarks.md).
/// Streams as SynthCars': shape and pose from Rng(seed, SceneStream(s, 1)), appearance (8).

#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/synth/chair_model.hpp"
#include "dinemo/synth/synth_cars.hpp"

namespace dinemo::synth {

/// Scene options that frame a chair (about 0.9 tall) as SynthCars frames a car: a square
/// 160 × 160 image, focal 750; a keypoint depth tolerance below the back's thickness (0.03 at
/// the least), so the depth test tells the back's two faces apart.
[[nodiscard]] inline SynthCarOptions DefaultChairSceneOptions() {
  SynthCarOptions o;
  o.image_height = 160;
  o.image_width = 160;
  o.focal = 750;
  o.keypoint_depth_tolerance = 0.015;
  return o;
}

class SynthChairGenerator {
 public:
  explicit SynthChairGenerator(const SynthCarOptions& options) : o_(options) { o_.Check(); }
  [[nodiscard]] const SynthCarOptions& options() const { return o_; }

  /// Scene `scene` at `level` (CarSample::shape is left default). Thread-safe.
  [[nodiscard]] CarSample Generate(int scene, OcclusionLevel level) const {
    DINEMO_CHECK(scene >= 0, "SynthChairGenerator::Generate: scene must be >= 0, got ", scene);
    Rng rng_scene(o_.seed, SceneStream(scene, 1));
    ChairModel chair = BuildChair(SampleChairShape(rng_scene, o_.shape_variation));
    if (o_.appearance == CarAppearance::kVaried) {
      Rng rng_paint(o_.seed, SceneStream(scene, 8));
      RecolourChair(chair, rng_paint);
    }
    const Pascal3DViewpointd viewpoint = SampleViewpoint(o_.pose, rng_scene);
    return RenderSynthScene({ToTexturedMesh(chair), chair.keypoints, kChairKeypointNames}, viewpoint, o_, scene, level);
  }

 private:
  SynthCarOptions o_;
};

}  // namespace dinemo::synth
