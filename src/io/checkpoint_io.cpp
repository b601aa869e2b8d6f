// Training checkpoints: checkpoint.glb, loss.csv, checkpoint.json (nlohmann-json).
#include "dinemo/io/checkpoint_io.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/file_digest.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

static_assert(std::endian::native == std::endian::little && sizeof(float) == 4,
              "checkpoint tensors are stored as little-endian float32");

/// A non-negative integer field that fits an int.
int Count(const json& doc, const char* key, const fs::path& file) {
  const auto it = doc.find(key);
  DINEMO_CHECK(it != doc.end(), file.string(), ": missing required field '", key, "'");
  DINEMO_CHECK(it->is_number_integer() && it->get<long long>() >= 0 &&
                   it->get<long long>() <= std::numeric_limits<int>::max(),
               file.string(), ": field '", key, "' must be a non-negative integer, got ", it->dump());
  return static_cast<int>(it->get<long long>());
}

json TensorJson(const CheckpointTensor& t) {
  const std::string_view bytes(reinterpret_cast<const char*>(t.data()), static_cast<std::size_t>(t.size()) * 4);
  return {{"shape", {t.rows(), t.cols()}}, {"float32", detail::Base64Encode(bytes)}};
}

/// The tensor of state member `name`: its bytes must be exactly the shape's, so nothing larger
/// than the file is allocated whatever the shape claims, and every value must be finite.
CheckpointTensor ParseTensor(const json& t, const std::string& name, const fs::path& file) {
  const std::string field = "'state." + name + "'";
  const auto shape = t.find("shape");
  const auto data = t.find("float32");
  DINEMO_CHECK(t.size() == 2 && shape != t.end() && data != t.end(), file.string(), ": field ", field,
               " must be a tensor {\"shape\": [rows, cols], \"float32\": base64} or an integer");
  DINEMO_CHECK(shape->is_array() && shape->size() == 2 && (*shape)[0].is_number_integer() &&
                   (*shape)[1].is_number_integer() && (*shape)[0].get<long long>() >= 0 &&
                   (*shape)[1].get<long long>() >= 0,
               file.string(), ": field ", field, " needs a shape of two non-negative integers, got ", shape->dump());
  DINEMO_CHECK(data->is_string(), file.string(), ": field ", field, ".float32 must be a base64 string");
  const auto rows = (*shape)[0].get<long long>(), cols = (*shape)[1].get<long long>();
  const auto count = detail::MulSize(static_cast<std::size_t>(rows), static_cast<std::size_t>(cols));
  const auto need = count ? detail::MulSize(*count, 4) : std::nullopt;
  DINEMO_CHECK(need.has_value(), file.string(), ": field ", field, " has a shape too large, ", rows, "x", cols);
  // The decoded bytes are bounded by the file's size, whatever the shape claims.
  const auto bytes = detail::Base64Decode(data->get_ref<const std::string&>());
  DINEMO_CHECK(bytes.has_value(), file.string(), ": field ", field, ".float32 is not valid base64");
  DINEMO_CHECK(bytes->size() == *need, file.string(), ": field ", field, " is ", rows, "x", cols, " (", *need,
               " bytes of float32) but holds ", bytes->size(), " bytes");
  CheckpointTensor out(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  if (out.size() > 0) std::memcpy(out.data(), bytes->data(), bytes->size());
  for (Eigen::Index i = 0; i < out.size(); ++i)
    DINEMO_CHECK(std::isfinite(out.data()[i]), file.string(), ": field ", field, " holds a value that is not finite (",
                 out.data()[i], " at ", i, ")");
  return out;
}

/// loss.csv up to its header and the first `steps` rows: a run killed after writing loss.csv
/// and before checkpoint.json leaves the rows of one more epoch.
std::string CutLossRows(const std::string& csv, int steps) {
  std::size_t end = 0;
  for (long long line = 0; line <= steps; ++line) {
    const std::size_t nl = csv.find('\n', end);
    if (nl == std::string::npos) return csv;
    end = nl + 1;
  }
  return csv.substr(0, end);
}

}  // namespace

TrainingCheckpointPaths CheckpointPaths(const fs::path& folder) {
  return {folder / "checkpoint.glb", folder / "checkpoint.json", folder / "loss.csv"};
}

void WriteTrainingCheckpoint(const fs::path& folder, const NeuralMesh<float>& neural_mesh,
                             const TrainingCheckpoint& c) {
  const auto paths = CheckpointPaths(folder);
  DINEMO_CHECK(c.epoch >= 0 && c.step >= 0 && c.threads >= 0, paths.state.string(),
               ": epoch, step and threads must be >= 0, got ", c.epoch, ", ", c.step, " and ", c.threads);
  json state = json::object();
  for (const auto& [name, t] : c.tensors) state[name] = TensorJson(t);
  for (const auto& [name, value] : c.counters) {
    DINEMO_CHECK(!state.contains(name), paths.state.string(), ": '", name, "' is both a tensor and a counter");
    state[name] = value;
  }
  json doc{{"epoch", c.epoch}, {"step", c.step}, {"run", c.run}};
  if (c.threads > 0) doc["threads"] = c.threads;
  if (!state.empty()) {
    doc["state_sha256"] = Sha256Bytes(state.dump());
    doc["state"] = std::move(state);
  }
  const std::string text = doc.dump() + "\n";
  // checkpoint.json last: until it is renamed into place, the previous one stays the checkpoint.
  SaveNeuralMesh(paths.mesh, neural_mesh);
  if (c.loss_csv) WriteFileAtomic(paths.loss, *c.loss_csv);
  WriteFileAtomic(paths.state, text);
}

std::optional<TrainingCheckpoint> ReadTrainingCheckpoint(const fs::path& folder) {
  const auto paths = CheckpointPaths(folder);
  if (!fs::exists(paths.state)) return std::nullopt;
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
  if (doc.contains("threads")) {
    c.threads = Count(doc, "threads", paths.state);
    DINEMO_CHECK(c.threads > 0, paths.state.string(), ": field 'threads' must be >= 1, got 0");
  }
  if (const auto it = doc.find("run"); it != doc.end()) {
    DINEMO_CHECK(it->is_object(), paths.state.string(), ": 'run' must be an object of strings");
    for (const auto& [key, value] : it->items()) {
      DINEMO_CHECK(value.is_string(), paths.state.string(), ": 'run.", key, "' must be a string");
      c.run[key] = value.get<std::string>();
    }
  }
  if (const auto it = doc.find("state"); it != doc.end()) {
    DINEMO_CHECK(it->is_object(), paths.state.string(), ": 'state' must be an object of tensors and integers");
    for (const auto& [name, value] : it->items()) {
      if (value.is_number_integer()) {
        DINEMO_CHECK((!value.is_number_unsigned() ||
                                                   value.get<std::uint64_t>() <=
                                                       static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())),
                     paths.state.string(), ": field 'state.", name, "' is out of range");
        c.counters[name] = value.get<std::int64_t>();
      } else {
        DINEMO_CHECK(value.is_object(), paths.state.string(), ": field 'state.", name,
                     "' must be a tensor {\"shape\": [rows, cols], \"float32\": base64} or an integer, got ",
                     value.type_name());
        c.tensors[name] = ParseTensor(value, name, paths.state);
      }
    }
    // Every field above is well formed; the digest tells whether they are the ones written.
    const auto digest = doc.find("state_sha256");
    DINEMO_CHECK(digest != doc.end() && digest->is_string(), paths.state.string(),
                 ": 'state_sha256' is missing (the digest of 'state' that the writer records)");
    DINEMO_CHECK(digest->get<std::string>() == Sha256Bytes(it->dump()), paths.state.string(),
                 ": 'state' does not match its digest 'state_sha256': the file was changed after it was written");
  }
  if (fs::exists(paths.loss)) c.loss_csv = CutLossRows(ReadFileText(paths.loss), c.step);
  return c;
}

void CheckCheckpointContinues(const TrainingCheckpoint& c, const std::map<std::string, std::string>& run,
                              int steps_per_epoch, const fs::path& folder, std::string_view what) {
  const std::string state = CheckpointPaths(folder).state.string();
  DINEMO_CHECK(!c.run.empty() && !c.tensors.empty(), what, ": ", state, " records no ",
               c.run.empty() ? "settings" : "optimiser state", " (an older dinemo wrote it); start afresh with --force");
  for (const auto& [flag, value] : run) {
    const auto it = c.run.find(flag);
    DINEMO_CHECK(it != c.run.end() && it->second == value, what, ": ", state, " was made with ", flag, " '",
                 it == c.run.end() ? std::string("(not recorded)") : it->second, "', this run has '", value,
                 "'; resume with the same settings, or start afresh with --force");
  }
  DINEMO_CHECK(steps_per_epoch >= 1, what, ": steps per epoch must be >= 1, got ", steps_per_epoch);
  DINEMO_CHECK(c.step == static_cast<long long>(c.epoch) * steps_per_epoch, what, ": ", state, ": epoch ", c.epoch,
               " and step ", c.step, " disagree (", steps_per_epoch, " steps per epoch): the file was changed");
  // Adam steps both banks at every step, so its state of each records all the steps done.
  for (const char* bank : {"vertex_bank", "background_bank"}) {
    if (c.step == 0) continue;
    const std::string field = std::string("adam.") + bank + ".step";
    const auto it = c.counters.find(field);
    DINEMO_CHECK(it != c.counters.end() && it->second == c.step, what, ": ", state, ": 'state.", field, "' is ",
                 it == c.counters.end() ? std::string("missing") : std::to_string(it->second), ", expected the ",
                 c.step, " steps done: the optimiser state was changed");
  }
}

}  // namespace dinemo::io
