#pragma once
// Writing simulated datasets in the interchange layout (docs/formats.md "Datasets"). Shared by the
// synth-features / synth-cars commands and the synth tests, so the tests check the bytes the CLI
// writes. The generators themselves live in include/dinemo/synth/.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/synth/feature_dataset.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/synth/occluder.hpp"
#include "dinemo/synth/synth_cars.hpp"

namespace dinemo::cli {

/// Zero-padded record name: at least 4 digits, more when the count needs them.
inline std::string RecordName(std::size_t index, std::size_t count) {
  std::string digits = std::to_string(index);
  const std::size_t width = std::max<std::size_t>(4, std::to_string(count > 0 ? count - 1 : 0).size());
  return std::string(width - std::min(width, digits.size()), '0') + digits;
}

/// "L0".."L3" or "all" → levels.
inline std::vector<synth::OcclusionLevel> ParseLevels(const std::string& text) {
  if (text == "all")
    return {synth::OcclusionLevel::kL0, synth::OcclusionLevel::kL1, synth::OcclusionLevel::kL2,
            synth::OcclusionLevel::kL3};
  return {synth::ParseOcclusionLevel(text, "--level")};
}

inline std::string LevelsText(const std::vector<synth::OcclusionLevel>& levels) {
  std::string s;
  for (auto l : levels) {
    if (!s.empty()) s += ',';
    s += synth::LevelName(l);
  }
  return s;
}

/// Writes `count` scenes × `levels` records: record j = scene · |levels| + level index, named
/// RecordName(j). Returns the records as written to annotations.jsonl.
inline std::vector<DatasetRecord> WriteSynthFeatureDataset(const std::filesystem::path& folder,
                                                           const synth::SynthFeatureOptions& options,
                                                           int count,
                                                           const std::vector<synth::OcclusionLevel>& levels) {
  DINEMO_CHECK(count >= 1, "synth-features: --count must be >= 1, got ", count);
  DINEMO_CHECK(!levels.empty(), "synth-features: no occlusion level");
  std::filesystem::create_directories(folder);
  const synth::SynthFeatureGenerator gen(options);
  io::WriteDatasetNeuralMesh(folder, gen.neural_mesh());
  std::vector<DatasetRecord> records;
  const std::size_t total = static_cast<std::size_t>(count) * levels.size();
  for (int scene = 0; scene < count; ++scene) {
    for (auto level : levels) {
      auto sample = gen.Generate(scene, level);
      sample.record.id = RecordName(records.size(), total);
      io::WriteFeatureRecordFiles(folder, sample.record.id, sample.features, sample.mask, sample.record);
      records.push_back(std::move(sample.record));
    }
  }
  io::WriteDatasetAnnotations(folder / "annotations.jsonl", records);
  const auto& o = options;
  const std::vector<io::MetadataField> meta = {
      {"generator", "dinemo synth-features"},
      {"seed", "", static_cast<double>(o.seed), true},
      {"count", "", static_cast<double>(count), true},
      {"levels", LevelsText(levels)},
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
  io::WriteDatasetMetadata(folder / "dataset.json", meta);
  return records;
}

/// The SynthCars reference instance: reference_car.off, reference_car_colours.npy (N×3 float32,
/// linear RGB), reference_car_parts.npy (F uint8, synth::CarPart), reference_car_keypoints.npy
/// (12×3 float64, kCarKeypointNames order).
inline void WriteReferenceCar(const std::filesystem::path& folder, const synth::CarModel& car) {
  io::WriteOff(folder / "reference_car.off", car.mesh);
  const std::vector<float> col(car.colours.data(), car.colours.data() + car.colours.size());
  io::WriteNpy<float>(folder / "reference_car_colours.npy", col, {static_cast<std::size_t>(car.colours.rows()), 3});
  std::vector<std::uint8_t> parts;
  for (auto p : car.face_part) parts.push_back(static_cast<std::uint8_t>(p));
  io::WriteNpy<std::uint8_t>(folder / "reference_car_parts.npy", parts, {parts.size()});
  std::vector<double> kp;
  for (const auto& k : car.keypoints) kp.insert(kp.end(), {k.x(), k.y(), k.z()});
  io::WriteNpy<double>(folder / "reference_car_keypoints.npy", kp, {12, 3});
}

/// Writes `count` scenes × `levels` SynthCars records, the reference car and up to `num_pairs`
/// pair files pairs/NNNN.json (listed in pairs.txt) among the records of the first level, each
/// with at least one keypoint visible in both images. Returns the records.
inline std::vector<DatasetRecord> WriteSynthCarDataset(const std::filesystem::path& folder,
                                                       const synth::SynthCarOptions& options, int count,
                                                       const std::vector<synth::OcclusionLevel>& levels,
                                                       int num_pairs) {
  DINEMO_CHECK(count >= 1, "synth-cars: --count must be >= 1, got ", count);
  DINEMO_CHECK(!levels.empty(), "synth-cars: no occlusion level");
  DINEMO_CHECK(num_pairs >= 0, "synth-cars: --pairs must be >= 0, got ", num_pairs);
  std::filesystem::create_directories(folder);
  const synth::SynthCarGenerator gen(options);
  WriteReferenceCar(folder, gen.ReferenceCar());
  std::vector<DatasetRecord> records;
  const std::size_t total = static_cast<std::size_t>(count) * levels.size();
  for (int scene = 0; scene < count; ++scene) {
    for (auto level : levels) {
      auto sample = gen.Generate(scene, level);
      sample.record.id = RecordName(records.size(), total);
      io::Image im{options.image_width, options.image_height, 3, std::move(sample.rgb)};
      io::WriteImageRecordFiles(folder, sample.record.id, im, sample.mask, sample.record);
      records.push_back(std::move(sample.record));
    }
  }
  io::WriteDatasetAnnotations(folder / "annotations.jsonl", records);
  synth::Rng rng(options.seed, 1);  // stream 1: pairs (scene streams start at 16)
  // Pairs from the first level only (SPair has no synthetic occluders; with L0 listed first they
  // are clean images).
  std::vector<DatasetRecord> first_level;
  for (const auto& r : records)
    if (r.level == static_cast<int>(levels.front())) first_level.push_back(r);
  const auto pairs = synth::MakeKeypointPairs(first_level, num_pairs, rng);
  std::string list;
  if (!pairs.empty()) std::filesystem::create_directories(folder / "pairs");
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    auto p = pairs[i];
    p.id = RecordName(i, pairs.size());
    io::WriteKeypointPair(folder / "pairs" / (p.id + ".json"), p);
    list += "pairs/" + p.id + ".json\n";
  }
  io::WriteFileAtomic(folder / "pairs.txt", list);
  const auto& o = options;
  const std::vector<io::MetadataField> meta = {
      {"generator", "dinemo synth-cars"},
      {"seed", "", static_cast<double>(o.seed), true},
      {"count", "", static_cast<double>(count), true},
      {"levels", LevelsText(levels)},
      {"pairs", "", static_cast<double>(pairs.size()), true},
      {"image_height", "", static_cast<double>(o.image_height), true},
      {"image_width", "", static_cast<double>(o.image_width), true},
      {"focal", "", o.focal, true},
      {"shape_variation", "", o.shape_variation, true},
      {"pixel_noise", "", o.pixel_noise, true},
      {"keypoint_names", [] {
         std::string s;
         for (auto n : synth::kCarKeypointNames) {
           if (!s.empty()) s += ',';
           s += n;
         }
         return s;
       }()},
  };
  io::WriteDatasetMetadata(folder / "dataset.json", meta);
  return records;
}

}  // namespace dinemo::cli
