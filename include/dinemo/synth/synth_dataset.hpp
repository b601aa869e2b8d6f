#pragma once
/// \file
/// Whole simulated datasets in the interchange layout (docs/formats.md "Datasets"): what the
/// `synth-features` and `synth-cars` commands write, record by record.
///
/// synth/ does not depend on io/: the output is a writer passed in (io::DatasetWriter from
/// io/dataset_writer.hpp satisfies DatasetSink). These functions decide the records, their order
/// and names, the pairs and the metadata; the writer decides the files. The same options give the
/// same records, hence the same bytes.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/synth/car_model.hpp"
#include "dinemo/synth/part_mesh.hpp"
#include "dinemo/synth/feature_dataset.hpp"
#include "dinemo/synth/occluder.hpp"
#include "dinemo/synth/random.hpp"
#include "dinemo/synth/synth_cars.hpp"
#include "dinemo/synth/synth_chairs.hpp"

namespace dinemo::synth {

/// What the dataset functions need of their output (io::DatasetWriter provides it).
template <typename W>
concept DatasetSink = requires(const W& w, const std::string& name, DatasetRecord& record,
                               std::span<const std::uint8_t> bytes, std::span<const DatasetRecord> records,
                               std::span<const KeypointPair> pairs, std::span<const typename W::MetadataField> meta) {
  w.WriteNeuralMesh(NeuralMesh<float>{});
  w.WriteFeatureRecord(name, FeatureMap<float>{}, bytes, record);
  w.WriteImageRecord(name, 1, 1, bytes, bytes, record);
  w.WriteAnnotations(records);
  w.WritePairs(pairs);
  w.WriteMetadata(meta);
  w.WriteOffMesh(name, TriangleMesh<double>{});
  w.WriteTexturedMesh(name, TexturedMesh{});
  w.template WriteArray<float>(name, std::span<const float>{}, std::vector<std::size_t>{});
  w.template WriteArray<std::uint8_t>(name, bytes, std::vector<std::size_t>{});
  w.template WriteArray<double>(name, std::span<const double>{}, std::vector<std::size_t>{});
};

/// Zero-padded record name: at least 4 digits, more when `count` needs them.
[[nodiscard]] inline std::string DatasetRecordName(std::size_t index, std::size_t count) {
  std::string digits = std::to_string(index);
  const std::size_t width = std::max<std::size_t>(4, std::to_string(count > 0 ? count - 1 : 0).size());
  return std::string(width - std::min(width, digits.size()), '0') + digits;
}

/// "L0".."L3" (as ParseOcclusionLevel) or "all" → levels; errors name `source`.
[[nodiscard]] inline std::vector<OcclusionLevel> ParseOcclusionLevels(std::string_view text,
                                                                      std::string_view source = "level") {
  if (text == "all") return {OcclusionLevel::kL0, OcclusionLevel::kL1, OcclusionLevel::kL2, OcclusionLevel::kL3};
  return {ParseOcclusionLevel(text, source)};
}

/// "L0,L2": the levels' names, comma-separated (dataset.json's "levels").
[[nodiscard]] inline std::string OcclusionLevelsText(const std::vector<OcclusionLevel>& levels) {
  std::string s;
  for (auto l : levels) {
    if (!s.empty()) s += ',';
    s += LevelName(l);
  }
  return s;
}

/// Called after each record is written with (records written, records in all); a caller may
/// throw from it to stop (the CLI does on Ctrl-C), leaving a partial folder to the caller.
using SynthProgress = std::function<void(std::size_t done, std::size_t total)>;

/// A simulated feature dataset: the neural mesh, then `count` scenes × `levels` records, record
/// j = scene · |levels| + level index, named DatasetRecordName(j, total); annotations.jsonl and
/// dataset.json (generator, seed, count, levels and the options). Returns the records as written.
template <DatasetSink W>
std::vector<DatasetRecord> WriteSynthFeatureDataset(const W& writer, const SynthFeatureOptions& options, int count,
                                                    const std::vector<OcclusionLevel>& levels,
                                                    const SynthProgress& progress = {}) {
  DINEMO_CHECK(count >= 1, "WriteSynthFeatureDataset: count must be >= 1, got ", count);
  DINEMO_CHECK(!levels.empty(), "WriteSynthFeatureDataset: no occlusion level");
  const SynthFeatureGenerator gen(options);
  writer.WriteNeuralMesh(gen.neural_mesh());
  std::vector<DatasetRecord> records;
  const std::size_t total = static_cast<std::size_t>(count) * levels.size();
  for (int scene = 0; scene < count; ++scene) {
    for (auto level : levels) {
      auto sample = gen.Generate(scene, level);
      sample.record.id = DatasetRecordName(records.size(), total);
      writer.WriteFeatureRecord(sample.record.id, sample.features, sample.mask, sample.record);
      records.push_back(std::move(sample.record));
      if (progress) progress(records.size(), total);
    }
  }
  writer.WriteAnnotations(records);
  const auto& o = options;
  using Field = typename W::MetadataField;
  const std::vector<Field> meta = {
      {"generator", "dinemo synth-features"},
      {"seed", "", static_cast<double>(o.seed), true},
      {"count", "", static_cast<double>(count), true},
      {"levels", OcclusionLevelsText(levels)},
      {"dim", "", static_cast<double>(o.features.dim), true},
      {"num_background", "", static_cast<double>(o.features.num_background), true},
      {"front_back", "", o.features.front_back, true},
      {"left_right", "", o.features.left_right, true},
      {"smoothness", "", o.features.smoothness, true},
      {"length_scale", "", o.features.length_scale, true},
      {"noise", "", o.noise, true},
      {"clutter_cells", "", static_cast<double>(o.clutter_cells), true},
      {"distractor_prob", "", o.distractor_prob, true},
      {"scale_jitter", "", o.shape.scale_jitter, true},
      {"taper", "", o.shape.taper, true},
      {"slant", "", o.shape.slant, true},
      {"crop_height", "", static_cast<double>(o.crop_height), true},
      {"crop_width", "", static_cast<double>(o.crop_width), true},
      {"stride", "", static_cast<double>(o.stride), true},
      {"focal", "", o.focal, true},
  };
  writer.WriteMetadata(meta);
  return records;
}

/// The SynthCars reference instance: reference_car.glb (mesh and vertex colours, what
/// `dinemo train --reference` reads), reference_car.off, reference_car_colours.npy (N×3 float32,
/// linear RGB), reference_car_parts.npy (F uint8, CarPart), reference_car_keypoints.npy (12×3
/// float64, kCarKeypointNames order).
template <DatasetSink W>
void WriteReferenceCar(const W& writer, const CarModel& car) {
  writer.WriteTexturedMesh("reference_car.glb", ToTexturedMesh(car));
  writer.WriteOffMesh("reference_car.off", car.mesh);
  const std::vector<float> col(car.colours.data(), car.colours.data() + car.colours.size());
  writer.template WriteArray<float>("reference_car_colours.npy", col,
                                    {static_cast<std::size_t>(car.colours.rows()), 3});
  std::vector<std::uint8_t> parts;
  for (auto p : car.face_part) parts.push_back(static_cast<std::uint8_t>(p));
  writer.template WriteArray<std::uint8_t>("reference_car_parts.npy", parts, {parts.size()});
  std::vector<double> kp;
  for (const auto& k : car.keypoints) kp.insert(kp.end(), {k.x(), k.y(), k.z()});
  writer.template WriteArray<double>("reference_car_keypoints.npy", kp, {12, 3});
}

/// The records, pairs and metadata of a SynthCars-style dataset from `gen` (any generator with
/// `CarSample Generate(int scene, OcclusionLevel)`): `count` scenes × `levels` records named as
/// in WriteSynthFeatureDataset, annotations.jsonl, up to `num_pairs` pairs among the records of
/// the first level (each with at least one keypoint visible in both images; Rng stream 1 of the
/// seed) listed in pairs.txt, and dataset.json (`generator`, the options, `keypoint_names`).
/// Returns the records as written.
template <DatasetSink W, typename Generator>
std::vector<DatasetRecord> WriteSynthSceneDataset(const W& writer, const Generator& gen, const SynthCarOptions& options,
                                                  int count, const std::vector<OcclusionLevel>& levels, int num_pairs,
                                                  const std::string& generator,
                                                  std::span<const std::string_view> keypoint_names,
                                                  const SynthProgress& progress = {}) {
  DINEMO_CHECK(count >= 1, generator, ": count must be >= 1, got ", count);
  DINEMO_CHECK(!levels.empty(), generator, ": no occlusion level");
  DINEMO_CHECK(num_pairs >= 0, generator, ": num_pairs must be >= 0, got ", num_pairs);
  std::vector<DatasetRecord> records;
  const std::size_t total = static_cast<std::size_t>(count) * levels.size();
  for (int scene = 0; scene < count; ++scene) {
    for (auto level : levels) {
      auto sample = gen.Generate(scene, level);
      sample.record.id = DatasetRecordName(records.size(), total);
      writer.WriteImageRecord(sample.record.id, options.image_width, options.image_height, sample.rgb, sample.mask,
                              sample.record);
      records.push_back(std::move(sample.record));
      if (progress) progress(records.size(), total);
    }
  }
  writer.WriteAnnotations(records);
  Rng rng(options.seed, 1);  // stream 1: pairs (scene streams start at 16)
  // Pairs from the first level only: SPair has no synthetic occluders, and with L0 listed first
  // they are clean images.
  std::vector<DatasetRecord> first_level;
  for (const auto& r : records)
    if (r.level == static_cast<int>(levels.front())) first_level.push_back(r);
  auto pairs = MakeKeypointPairs(first_level, num_pairs, rng);
  for (std::size_t i = 0; i < pairs.size(); ++i) pairs[i].id = DatasetRecordName(i, pairs.size());
  writer.WritePairs(pairs);
  const auto& o = options;
  using Field = typename W::MetadataField;
  std::string names;
  for (auto n : keypoint_names) {
    if (!names.empty()) names += ',';
    names += n;
  }
  const std::vector<Field> meta = {
      {"generator", generator},
      {"seed", "", static_cast<double>(o.seed), true},
      {"count", "", static_cast<double>(count), true},
      {"levels", OcclusionLevelsText(levels)},
      {"pairs", "", static_cast<double>(pairs.size()), true},
      {"image_height", "", static_cast<double>(o.image_height), true},
      {"image_width", "", static_cast<double>(o.image_width), true},
      {"focal", "", o.focal, true},
      {"shape_variation", "", o.shape_variation, true},
      {"pixel_noise", "", o.pixel_noise, true},
      {"appearance", o.appearance == CarAppearance::kVaried ? "varied" : "fixed"},
      {"keypoint_names", names},
  };
  writer.WriteMetadata(meta);
  return records;
}

/// A SynthCars dataset: the reference car (WriteReferenceCar) and WriteSynthSceneDataset of
/// SynthCarGenerator.
template <DatasetSink W>
std::vector<DatasetRecord> WriteSynthCarDataset(const W& writer, const SynthCarOptions& options, int count,
                                                const std::vector<OcclusionLevel>& levels, int num_pairs,
                                                const SynthProgress& progress = {}) {
  const SynthCarGenerator gen(options);
  WriteReferenceCar(writer, gen.ReferenceCar());
  return WriteSynthSceneDataset(writer, gen, options, count, levels, num_pairs, "dinemo synth-cars",
                                kCarKeypointNames, progress);
}

/// A SynthChairs dataset: reference_chair_K.glb for the CAD-like reference chairs
/// (ReferenceChairShapes, fixed part colours) and WriteSynthSceneDataset of SynthChairGenerator.
template <DatasetSink W>
std::vector<DatasetRecord> WriteSynthChairDataset(const W& writer, const SynthCarOptions& options, int count,
                                                  const std::vector<OcclusionLevel>& levels, int num_pairs,
                                                  const SynthProgress& progress = {}) {
  const SynthChairGenerator gen(options);
  const auto refs = ReferenceChairShapes();
  for (std::size_t k = 0; k < refs.size(); ++k)
    writer.WriteTexturedMesh("reference_chair_" + std::to_string(k) + ".glb", ToTexturedMesh(BuildChair(refs[k])));
  return WriteSynthSceneDataset(writer, gen, options, count, levels, num_pairs, "dinemo synth-chairs",
                                kChairKeypointNames, progress);
}

}  // namespace dinemo::synth
