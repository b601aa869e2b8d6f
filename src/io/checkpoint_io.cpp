// Training checkpoints: checkpoint.glb, loss.csv, checkpoint.json (nlohmann-json).
#include "dinemo/io/checkpoint_io.hpp"

#include <limits>
#include <nlohmann/json.hpp>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/neural_mesh_io.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

/// A non-negative integer field that fits an int.
int Count(const json& doc, const char* key, const fs::path& file) {
  const auto it = doc.find(key);
  DINEMO_CHECK(it != doc.end(), file.string(), ": missing required field '", key, "'");
  DINEMO_CHECK(it->is_number_integer() && it->get<long long>() >= 0 &&
                   it->get<long long>() <= std::numeric_limits<int>::max(),
               file.string(), ": field '", key, "' must be a non-negative integer, got ", it->dump());
  return static_cast<int>(it->get<long long>());
}

}  // namespace

TrainingCheckpointPaths CheckpointPaths(const fs::path& folder) {
  return {folder / "checkpoint.glb", folder / "checkpoint.json", folder / "loss.csv"};
}

void WriteTrainingCheckpoint(const fs::path& folder, const NeuralMesh<float>& neural_mesh, int epoch, int step,
                             std::string_view loss_csv, const std::map<std::string, std::string>& run) {
  const auto paths = CheckpointPaths(folder);
  DINEMO_CHECK(epoch >= 0 && step >= 0, paths.state.string(), ": epoch and step must be >= 0, got ", epoch, " and ",
               step);
  SaveNeuralMesh(paths.mesh, neural_mesh);
  WriteFileAtomic(paths.loss, loss_csv);
  WriteFileAtomic(paths.state, json{{"epoch", epoch}, {"step", step}, {"run", run}}.dump() + "\n");
}

std::optional<TrainingCheckpoint> ReadTrainingCheckpoint(const fs::path& folder) {
  const auto paths = CheckpointPaths(folder);
  if (!fs::exists(paths.mesh) || !fs::exists(paths.state)) return std::nullopt;
  json doc;
  try {
    doc = json::parse(ReadFileText(paths.state));
  } catch (const json::exception& e) {
    Fail(paths.state.string(), ": not valid JSON (", e.what(), ")");
  }
  DINEMO_CHECK(doc.is_object(), paths.state.string(), ": a checkpoint state must be a JSON object");
  TrainingCheckpoint c;
  c.epoch = Count(doc, "epoch", paths.state);
  if (doc.contains("step")) c.step = Count(doc, "step", paths.state);
  if (const auto it = doc.find("run"); it != doc.end()) {
    DINEMO_CHECK(it->is_object(), paths.state.string(), ": 'run' must be an object of strings");
    for (const auto& [key, value] : it->items()) {
      DINEMO_CHECK(value.is_string(), paths.state.string(), ": 'run.", key, "' must be a string");
      c.run[key] = value.get<std::string>();
    }
  }
  c.neural_mesh = LoadNeuralMesh(paths.mesh);
  if (fs::exists(paths.loss)) c.loss_csv = ReadFileText(paths.loss);
  return c;
}

}  // namespace dinemo::io
