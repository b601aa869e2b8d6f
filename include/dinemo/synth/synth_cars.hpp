#pragma once
/// \file
/// SynthCars: procedural car instances (synth/car_model.hpp) rendered with dinemo's
/// rasteriser over random textured backgrounds, with optional occluders (L1–L3), at
/// PASCAL3D+-like poses in NeMo-style crops, annotated with the 12 PASCAL3D+ car keypoints.
///
/// Image: H × W (default 128 × 336, half of NeMo's 256 × 672 car crop, for speed), focal
/// 3000 · W / 672 (1500 by default) and the principal point at the centre, so a car at distance 5
/// fills the crop as in NeMo; with stride 8 the feature map is 16 × 42.
/// Shading: per-vertex part colour × (ambient + (1 − ambient) |n · ray|), a head light at the
/// camera; then occluders (random colours with stripes) and Gaussian pixel noise, gamma-encoded to
/// 8 bits (sRGB-like power 1/2.2).
/// Keypoint visibility: a keypoint is visible when it projects inside the image, a pixel of the
/// 3 × 3 block around its projection holds a face whose rasterised camera depth is within
/// `keypoint_depth_tolerance` of the keypoint's (the depth test), and no occluder covers its pixel.
/// Appearance: `kFixed` paints every instance with the part colours of car_model.hpp (the
/// reference car's); `kVaried` gives every instance its own random colour per part kind and a
/// random stripe texture on its painted parts (RecolourCar), so that colour does not identify a
/// part and only features that see shape can match an instance to the reference car.
/// Streams: scene s draws shape and pose from Rng(seed, SceneStream(s, 1)), background (2),
/// noise (3), occluders at level L (4 + L), appearance (8), so levels of a scene differ only
/// under occluders.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/synth/car_model.hpp"
#include "dinemo/synth/feature_dataset.hpp"
#include "dinemo/synth/occluder.hpp"
#include "dinemo/render/textured_shading.hpp"
#include "dinemo/synth/part_mesh.hpp"
#include "dinemo/synth/pose_distribution.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

/// How the instances are painted (file comment).
enum class CarAppearance { kFixed, kVaried };

[[nodiscard]] inline CarAppearance ParseCarAppearance(std::string_view s) {
  if (s == "fixed") return CarAppearance::kFixed;
  if (s == "varied") return CarAppearance::kVaried;
  Fail("appearance: expected fixed or varied, got '", s, "'");
}

/// Paints `car` with a random colour per part kind and, on the body and roof, a stripe texture
/// (RecolourParts). Deterministic in `rng`.
inline void RecolourCar(CarModel& car, Rng& rng) {
  RecolourParts<CarPart>(car.mesh, car.face_part, static_cast<int>(CarPart::kUnderside) + 1,
                         [](CarPart p) { return p == CarPart::kBody || p == CarPart::kRoof; }, car.colours, rng);
}

struct SynthCarOptions {
  std::uint64_t seed = 0;
  CarAppearance appearance = CarAppearance::kFixed;
  int image_height = 128, image_width = 336;
  double focal = 1500;                 ///< pixels; 3000 · image_width / 672 keeps NeMo's framing
  PoseDistributionOptions pose;
  double shape_variation = 0.12;       ///< SampleCarShape's relative variation
  int wheel_segments = 16;
  OccluderOptions occluders;
  double ambient = 0.35;
  double pixel_noise = 0.01;           ///< Gaussian σ per channel, linear intensity units
  double keypoint_depth_tolerance = 0.03;  ///< CAD units

  void Check() const {
    pose.Check();
    occluders.Check();
    DINEMO_CHECK(image_height >= 8 && image_width >= 8 && image_height <= 8192 && image_width <= 8192,
                 "SynthCarOptions: image size must be in 8..8192, got ", image_height, "x", image_width);
    DINEMO_CHECK(std::isfinite(focal) && focal > 0, "SynthCarOptions: focal must be > 0, got ", focal);
    DINEMO_CHECK(shape_variation >= 0 && shape_variation <= 0.4,
                 "SynthCarOptions: shape_variation must be in [0, 0.4], got ", shape_variation);
    DINEMO_CHECK(ambient >= 0 && ambient <= 1, "SynthCarOptions: ambient must be in [0, 1], got ", ambient);
    DINEMO_CHECK(std::isfinite(pixel_noise) && pixel_noise >= 0 && pixel_noise <= 1,
                 "SynthCarOptions: pixel_noise must be in [0, 1], got ", pixel_noise);
    DINEMO_CHECK(std::isfinite(keypoint_depth_tolerance) && keypoint_depth_tolerance > 0,
                 "SynthCarOptions: keypoint_depth_tolerance must be > 0");
  }
  [[nodiscard]] PinholeCamerad Camera() const {
    return {focal, focal, 0.5 * image_width, 0.5 * image_height, image_width, image_height};
  }
};

/// One rendered record (file names left empty: the writer chooses them).
struct CarSample {
  std::vector<std::uint8_t> rgb;     ///< H·W·3
  std::vector<std::uint8_t> mask;    ///< H·W, 255 visible car
  std::vector<std::uint8_t> object;  ///< H·W, 255 where the car is rendered (before occluders)
  Occlusion occlusion;
  CarShape shape;
  DatasetRecord record;              ///< with keypoints and bbox (of the unoccluded car)
};

namespace detail {
/// Random texture: base colour + three colour gratings + a few flat rectangles (linear RGB).
inline std::vector<Eigen::Vector3d> Background(int w, int h, Rng& rng) {
  std::vector<Eigen::Vector3d> img(static_cast<std::size_t>(w) * h);
  const auto colour = [&] { return Eigen::Vector3d(rng.Uniform(), rng.Uniform(), rng.Uniform()); };
  const Eigen::Vector3d base = 0.6 * colour();
  struct Grating { double fx, fy, phase; Eigen::Vector3d amp; };
  std::vector<Grating> g;
  for (int k = 0; k < 3; ++k) {
    const double freq = rng.Uniform(0.01, 0.15), angle = rng.Uniform(0, std::numbers::pi);
    g.push_back({freq * std::cos(angle), freq * std::sin(angle), rng.Uniform(0, 2 * std::numbers::pi),
                 0.2 * colour()});
  }
  struct Rect { double x0, y0, x1, y1; Eigen::Vector3d c; };
  std::vector<Rect> rects;
  const int nr = 2 + static_cast<int>(rng.UniformInt(5));
  for (int k = 0; k < nr; ++k) {
    const double x = rng.Uniform(0, w), y = rng.Uniform(0, h);
    rects.push_back({x, y, x + rng.Uniform(4, 0.5 * w), y + rng.Uniform(4, 0.5 * h), colour()});
  }
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      Eigen::Vector3d v = base;
      for (const auto& q : g) v += q.amp * (0.5 + 0.5 * std::sin(2 * std::numbers::pi * (q.fx * c + q.fy * r) + q.phase));
      for (const auto& q : rects)
        if (c >= q.x0 && c < q.x1 && r >= q.y0 && r < q.y1) v = 0.5 * v + 0.5 * q.c;
      img[static_cast<std::size_t>(r) * w + c] = v;
    }
  return img;
}
}  // namespace detail

/// Projects 3-D keypoints (CAD frame, named by `names`) and tests their visibility (file comment).
[[nodiscard]] inline std::vector<DatasetKeypoint> ProjectKeypoints(
    std::span<const Eigen::Vector3d> keypoints, std::span<const std::string_view> names, const Rigid3d& T_cam_obj,
    const PinholeCamerad& cam, const RasterBuffers& raster, const Occlusion* occlusion, double depth_tolerance) {
  DINEMO_CHECK(keypoints.size() == names.size(), "ProjectKeypoints: ", keypoints.size(), " keypoints, ",
               names.size(), " names");
  std::vector<DatasetKeypoint> out;
  for (std::size_t k = 0; k < keypoints.size(); ++k) {
    const Eigen::Vector3d p = T_cam_obj * keypoints[k];
    DatasetKeypoint kp;
    kp.name = std::string(names[k]);
    if (p.z() > 0) {
      const Eigen::Vector2d uv = cam.Project<double>(p);
      kp.x = uv.x();
      kp.y = uv.y();
      const int c = static_cast<int>(std::floor(uv.x())), r = static_cast<int>(std::floor(uv.y()));
      if (c >= 0 && r >= 0 && c < cam.width && r < cam.height) {
        bool self = false;
        for (int dr = -1; dr <= 1 && !self; ++dr)
          for (int dc = -1; dc <= 1 && !self; ++dc) {
            const int rr = r + dr, cc = c + dc;
            if (rr < 0 || cc < 0 || rr >= cam.height || cc >= cam.width) continue;
            const std::size_t q = static_cast<std::size_t>(rr) * cam.width + cc;
            self = raster.face_id[q] >= 0 && std::abs(raster.depth[q] - p.z()) <= depth_tolerance;
          }
        const std::size_t px = static_cast<std::size_t>(r) * cam.width + c;
        kp.visible = self && !(occlusion && occlusion->Occluded(px));
      }
    }
    out.push_back(kp);
  }
  return out;
}

/// ProjectKeypoints of the car's 12 keypoints.
[[nodiscard]] inline std::vector<DatasetKeypoint> ProjectCarKeypoints(
    const CarModel& car, const Rigid3d& T_cam_obj, const PinholeCamerad& cam, const RasterBuffers& raster,
    const Occlusion* occlusion, double depth_tolerance) {
  return ProjectKeypoints(car.keypoints, kCarKeypointNames, T_cam_obj, cam, raster, occlusion, depth_tolerance);
}

/// One procedural instance as a scene shows it: its coloured mesh and named surface keypoints.
struct SynthInstance {
  TexturedMesh mesh;                              ///< vertex colours, CAD frame
  std::span<const Eigen::Vector3d> keypoints;     ///< on the surface, CAD frame
  std::span<const std::string_view> keypoint_names;
};

/// Scene `scene` of a SynthCars-style dataset: `instance` at `viewpoint` over the scene's random
/// background, with the occluders of `level`, pixel noise and the keypoints' visibility (file
/// comment; streams 2, 3 and 4 + level of the scene). `options` gives camera, shading, noise and
/// occluders; every category's generator renders through here. `shape` is left default.
[[nodiscard]] inline CarSample RenderSynthScene(const SynthInstance& instance, const Pascal3DViewpointd& viewpoint,
                                                const SynthCarOptions& options, int scene, OcclusionLevel level) {
  const PinholeCamerad cam = options.Camera();
  const int W = cam.width, H = cam.height;
  const auto npix = static_cast<std::size_t>(W) * H;
  CarSample out;
  DatasetRecord& rec = out.record;
  rec.viewpoint = viewpoint;
  const Rigid3d T = ViewpointToPose(rec.viewpoint);
  RasterBuffers raster;
  Rng rng_bg(options.seed, SceneStream(scene, 2));
  std::vector<Eigen::Vector3d> img = detail::Background(W, H, rng_bg);
  ShadeTexturedMesh(instance.mesh, SurfaceColourSampler(instance.mesh), T, cam, options.ambient, raster, img);
  out.object.assign(npix, 0);
  int c0 = W, r0 = H, c1 = -1, r1 = -1;
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < W; ++c) {
      const std::size_t p = static_cast<std::size_t>(r) * W + c;
      if (raster.face_id[p] < 0) continue;
      out.object[p] = 255;
      c0 = std::min(c0, c); c1 = std::max(c1, c); r0 = std::min(r0, r); r1 = std::max(r1, r);
    }
  if (c1 >= 0) rec.bbox = std::array<double, 4>{double(c0), double(r0), double(c1 + 1), double(r1 + 1)};

  Rng rng_occ(options.seed, SceneStream(scene, 4 + static_cast<int>(level)));
  out.occlusion = GenerateOcclusion(out.object, W, H, level, options.occluders, rng_occ);
  struct Paint { Eigen::Vector3d a, b; double fx, fy; };
  std::vector<Paint> paints;
  for (std::size_t k = 0; k < out.occlusion.shapes.size(); ++k) {
    const double freq = rng_occ.Uniform(0.05, 0.3), angle = rng_occ.Uniform(0, std::numbers::pi);
    paints.push_back({Eigen::Vector3d(rng_occ.Uniform(), rng_occ.Uniform(), rng_occ.Uniform()),
                      Eigen::Vector3d(rng_occ.Uniform(), rng_occ.Uniform(), rng_occ.Uniform()),
                      freq * std::cos(angle), freq * std::sin(angle)});
  }
  Rng rng_noise(options.seed, SceneStream(scene, 3));
  out.rgb.resize(3 * npix);
  out.mask.assign(npix, 0);
  for (std::size_t p = 0; p < npix; ++p) {
    const std::int16_t occ = out.occlusion.label[p];
    Eigen::Vector3d v = img[p];
    if (occ >= 0) {
      const auto& q = paints[static_cast<std::size_t>(occ)];
      const double s = std::sin(2 * std::numbers::pi * (q.fx * double(p % W) + q.fy * double(p / W)));
      v = s > 0 ? q.a : q.b;
    }
    for (int k = 0; k < 3; ++k)
      out.rgb[3 * p + static_cast<std::size_t>(k)] = EncodeGamma(v[k] + options.pixel_noise * rng_noise.Normal());
    out.mask[p] = (out.object[p] && occ < 0) ? 255 : 0;
  }
  rec.keypoints = ProjectKeypoints(instance.keypoints, instance.keypoint_names, T, cam, raster, &out.occlusion,
                                   options.keypoint_depth_tolerance);
  rec.SetCamera(cam);
  rec.level = static_cast<int>(level);
  rec.occlusion = out.occlusion.fraction;
  rec.scene = scene;
  return out;
}

class SynthCarGenerator {
 public:
  explicit SynthCarGenerator(const SynthCarOptions& options) : o_(options) { o_.Check(); }
  [[nodiscard]] const SynthCarOptions& options() const { return o_; }

  /// The reference instance (CarShape defaults) that stands in for the category's CAD model.
  [[nodiscard]] CarModel ReferenceCar() const { return BuildCar(CarShape{}, o_.wheel_segments); }

  /// Scene `scene` at `level`. Thread-safe.
  [[nodiscard]] CarSample Generate(int scene, OcclusionLevel level) const {
    DINEMO_CHECK(scene >= 0, "SynthCarGenerator::Generate: scene must be >= 0, got ", scene);
    Rng rng_scene(o_.seed, SceneStream(scene, 1));
    const CarShape shape = SampleCarShape(rng_scene, o_.shape_variation);
    CarModel car = BuildCar(shape, o_.wheel_segments);
    if (o_.appearance == CarAppearance::kVaried) {
      Rng rng_paint(o_.seed, SceneStream(scene, 8));
      RecolourCar(car, rng_paint);
    }
    const Pascal3DViewpointd viewpoint = SampleViewpoint(o_.pose, rng_scene);
    CarSample out = RenderSynthScene({ToTexturedMesh(car), car.keypoints, kCarKeypointNames}, viewpoint, o_, scene,
                                     level);
    out.shape = shape;
    return out;
  }

 private:
  SynthCarOptions o_;
};

/// SPair-style pairs among `records` (records with keypoints): up to `count` random ordered pairs
/// of different scenes sharing at least `min_common` keypoints visible in both images, each
/// listing those keypoints. Deterministic in `rng`.
[[nodiscard]] inline std::vector<KeypointPair> MakeKeypointPairs(const std::vector<DatasetRecord>& records,
                                                                 int count, Rng& rng, int min_common = 1) {
  DINEMO_CHECK(count >= 0, "MakeKeypointPairs: count must be >= 0");
  std::vector<KeypointPair> pairs;
  if (records.size() < 2 || count == 0) return pairs;
  const auto n = static_cast<std::uint32_t>(records.size());
  for (int attempt = 0; static_cast<int>(pairs.size()) < count && attempt < 100 * count; ++attempt) {
    const auto& s = records[rng.UniformInt(n)];
    const auto& t = records[rng.UniformInt(n)];
    if (&s == &t || (s.scene >= 0 && s.scene == t.scene)) continue;
    DINEMO_CHECK(s.keypoints.size() == t.keypoints.size(), "MakeKeypointPairs: records '", s.id, "' and '", t.id,
                 "' have different keypoint counts");
    KeypointPair p;
    p.src_image = s.image;
    p.trg_image = t.image;
    p.src_id = s.id;
    p.trg_id = t.id;
    for (std::size_t k = 0; k < s.keypoints.size(); ++k) {
      if (!s.keypoints[k].visible || !t.keypoints[k].visible) continue;
      p.kps_ids.push_back(static_cast<int>(k));
      p.kps_names.push_back(s.keypoints[k].name);
      p.src_kps.push_back({s.keypoints[k].x, s.keypoints[k].y});
      p.trg_kps.push_back({t.keypoints[k].x, t.keypoints[k].y});
    }
    if (static_cast<int>(p.kps_ids.size()) < min_common) continue;
    if (s.bbox) p.src_bndbox = *s.bbox;
    if (t.bbox) p.trg_bndbox = *t.bbox;
    p.azimuth_difference = AzimuthDifference(s.viewpoint.azimuth, t.viewpoint.azimuth);
    p.viewpoint_variation = ViewpointVariation(p.azimuth_difference);
    pairs.push_back(std::move(p));
  }
  return pairs;
}

}  // namespace dinemo::synth
