#pragma once
/// \file
/// A dataset folder in the interchange layout (eval/dataset.hpp, docs/formats.md "Datasets"),
/// written piece by piece: records with their feature, image and mask files, annotations.jsonl,
/// SPair-style pair files with their list, dataset.json, the neural mesh and extra meshes and
/// arrays.
///
/// Every file is written atomically (io/atomic_file.hpp) and the same calls give the same bytes.
/// Generators that may not depend on io/ (synth/synth_dataset.hpp) take a DatasetWriter as their
/// output: they decide what to write, the writer decides how.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/neural_mesh_fwd.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/npy.hpp"

namespace dinemo::io {

class DatasetWriter {
 public:
  using MetadataField = io::MetadataField;

  /// Writes into `folder`, which is created if absent.
  explicit DatasetWriter(std::filesystem::path folder);

  [[nodiscard]] const std::filesystem::path& folder() const { return folder_; }

  /// mesh.off, vertex_features.npy, background_features.npy, neural_mesh.glb
  /// (WriteDatasetNeuralMesh).
  void WriteNeuralMesh(const NeuralMesh<float>& neural_mesh) const;
  /// features/`name`.npy and, for a non-empty mask (H·W values), masks/`name`.png; sets
  /// record.features and record.mask to those names.
  void WriteFeatureRecord(const std::string& name, const FeatureMap<float>& features,
                          std::span<const std::uint8_t> mask, DatasetRecord& record) const;
  /// images/`name`.png from `rgb` (width·height·3 bytes, row-major) and, for a non-empty mask,
  /// masks/`name`.png; sets record.image and record.mask to those names.
  void WriteImageRecord(const std::string& name, int width, int height, std::span<const std::uint8_t> rgb,
                        std::span<const std::uint8_t> mask, DatasetRecord& record) const;
  /// annotations.jsonl, one record per line in order.
  void WriteAnnotations(std::span<const DatasetRecord> records) const;
  /// pairs/`id`.json for every pair and pairs.txt listing their relative names in order, one per
  /// line (written, empty, when there is no pair).
  void WritePairs(std::span<const KeypointPair> pairs) const;
  /// dataset.json: the fields in order.
  void WriteMetadata(std::span<const MetadataField> fields) const;
  /// An OFF mesh at `name` (relative to the folder).
  void WriteOffMesh(const std::string& name, const TriangleMesh<double>& mesh) const;
  /// `name` (.glb/.gltf) with the mesh's vertex colours (WriteTexturedGltf).
  void WriteTexturedMesh(const std::string& name, const TexturedMesh& mesh) const;
  /// A .npy array at `name` (relative to the folder): `values` in C order, prod(shape) of them.
  template <NpyElement T>
  void WriteArray(const std::string& name, std::span<const T> values, std::vector<std::size_t> shape) const {
    WriteNpy<T>(folder_ / name, values, std::move(shape));
  }

 private:
  std::filesystem::path folder_;
};

}  // namespace dinemo::io
