#pragma once
/// \file
/// Reading and writing the dataset interchange layout (eval/dataset.hpp, docs/formats.md
/// "Datasets"): annotations.jsonl records, SPair-style pair files.
///
/// Reading is lenient, since other tools write this layout too: unknown keys are ignored, and
/// optional keys take documented defaults (mask "", level 0, theta 0, distance 5, fy = fx,
/// cx = width/2, cy = height/2, id = the 1-based line number, keypoints none). Bad lines raise
/// dinemo::Error naming the file, the line number and the field.

#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <cstdint>

#include "dinemo/core/neural_mesh_fwd.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/core/feature_map.hpp"

namespace dinemo::io {

/// One annotations.jsonl line → record. `source` names it in errors ("annotations.jsonl:3").
[[nodiscard]] DatasetRecord ParseDatasetRecord(std::string_view json_line, std::string_view source,
                                               std::string_view default_id = "");
/// Record → one JSON line (no newline). Doubles are written in their shortest round-trip form,
/// so ParseDatasetRecord(SerializeDatasetRecord(r)) == r.
[[nodiscard]] std::string SerializeDatasetRecord(const DatasetRecord& record);

/// Reads `folder`/annotations.jsonl (blank lines skipped). Every record passes Check().
[[nodiscard]] Dataset ReadDataset(const std::filesystem::path& folder);

/// Marks the dataset's annotations, dataset.json, neural_mesh.glb and every record's feature,
/// image and mask files as inputs of this process (ProtectInput): no output of the run may
/// replace them. The CLI calls it for every dataset it reads.
void ProtectDatasetInputs(const Dataset& dataset);
/// Reads one annotations file; file names in the records stay relative to its folder. Two
/// records with one id, or a line over 1 MiB (refused before it is all read), are errors
/// naming the file and line.
[[nodiscard]] std::vector<DatasetRecord> ReadDatasetAnnotations(const std::filesystem::path& path);
/// Writes all records, one per line, atomically.
void WriteDatasetAnnotations(const std::filesystem::path& path, std::span<const DatasetRecord> records);

/// Pair file (SPair-71k layout: src_imname, trg_imname, src_kps, trg_kps, src_bndbox, trg_bndbox,
/// viewpoint_variation, kps_ids, category, plus dinemo's src_id, trg_id, kps_names, azimuth
/// difference). Atomic.
void WriteKeypointPair(const std::filesystem::path& path, const KeypointPair& pair);
/// Lenient reader of the same (missing kps_ids → 0..n−1; unknown keys ignored).
[[nodiscard]] KeypointPair ReadKeypointPair(const std::filesystem::path& path);

/// One field of dataset.json (how a dataset was made: generator, seed, options), a string or a
/// number. Readers need not look at it.
struct MetadataField {
  std::string key;
  std::string text;    ///< used when `is_number` is false
  double number = 0;
  bool is_number = false;
};
/// Writes dataset.json, a flat JSON object of the fields in order, atomically.
void WriteDatasetMetadata(const std::filesystem::path& path, std::span<const MetadataField> fields);

/// The neural mesh of a feature dataset as plain arrays and as glTF: `folder`/mesh.off,
/// vertex_features.npy (N×D float32), background_features.npy (K×D float32), neural_mesh.glb.
void WriteDatasetNeuralMesh(const std::filesystem::path& folder, const NeuralMesh<float>& nm);

/// Writes `folder`/features/`<name>`.npy ((H, W, D) float32) and, when `mask` is not empty,
/// `folder`/masks/`<name>`.png (8-bit grey, H·W values), creating the subfolders, and sets
/// record.features / record.mask to those relative names.
void WriteFeatureRecordFiles(const std::filesystem::path& folder, const std::string& name,
                             const FeatureMap<float>& features, std::span<const std::uint8_t> mask,
                             DatasetRecord& record);

/// Same for an image dataset: `folder`/images/`<name>`.png and masks/`<name>`.png; sets
/// record.image / record.mask.
void WriteImageRecordFiles(const std::filesystem::path& folder, const std::string& name,
                           const Image& image, std::span<const std::uint8_t> mask,
                           DatasetRecord& record);

/// An 8-bit grey mask image from H·W values.
[[nodiscard]] Image MaskImage(std::span<const std::uint8_t> mask, int width, int height);

}  // namespace dinemo::io
