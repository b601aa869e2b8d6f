// A dataset folder in the interchange layout, written piece by piece.
#include "dinemo/io/dataset_writer.hpp"

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

DatasetWriter::DatasetWriter(fs::path folder) : folder_(std::move(folder)) {
  DINEMO_CHECK(!folder_.empty(), "DatasetWriter: no folder given");
  fs::create_directories(folder_);
}

void DatasetWriter::WriteNeuralMesh(const NeuralMesh<float>& neural_mesh) const {
  WriteDatasetNeuralMesh(folder_, neural_mesh);
}

void DatasetWriter::WriteFeatureRecord(const std::string& name, const FeatureMap<float>& features,
                                       std::span<const std::uint8_t> mask, DatasetRecord& record) const {
  WriteFeatureRecordFiles(folder_, name, features, mask, record);
}

void DatasetWriter::WriteImageRecord(const std::string& name, int width, int height, std::span<const std::uint8_t> rgb,
                                     std::span<const std::uint8_t> mask, DatasetRecord& record) const {
  const Image image{width, height, 3, std::vector<std::uint8_t>(rgb.begin(), rgb.end())};
  image.Check("DatasetWriter::WriteImageRecord: image '" + name + "'");
  WriteImageRecordFiles(folder_, name, image, mask, record);
}

void DatasetWriter::WriteAnnotations(std::span<const DatasetRecord> records) const {
  WriteDatasetAnnotations(folder_ / "annotations.jsonl", records);
}

void DatasetWriter::WritePairs(std::span<const KeypointPair> pairs) const {
  std::string list;
  if (!pairs.empty()) fs::create_directories(folder_ / "pairs");
  for (const auto& p : pairs) {
    DINEMO_CHECK(!p.id.empty(), "DatasetWriter::WritePairs: a pair has no id (its file name)");
    WriteKeypointPair(folder_ / "pairs" / (p.id + ".json"), p);
    list += "pairs/" + p.id + ".json\n";
  }
  WriteFileAtomic(folder_ / "pairs.txt", list);
}

void DatasetWriter::WriteMetadata(std::span<const MetadataField> fields) const {
  WriteDatasetMetadata(folder_ / "dataset.json", fields);
}

void DatasetWriter::WriteOffMesh(const std::string& name, const TriangleMesh<double>& mesh) const {
  WriteOff(folder_ / name, mesh);
}

void DatasetWriter::WriteTexturedMesh(const std::string& name, const TexturedMesh& mesh) const {
  WriteTexturedGltf(folder_ / name, mesh);
}

}  // namespace dinemo::io
