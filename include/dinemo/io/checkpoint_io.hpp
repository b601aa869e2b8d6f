#pragma once
/// \file
/// Checkpoints of a training run in its output folder (docs/formats.md, `dinemo train` outputs):
/// `checkpoint.json` (`{"epoch": E, "step": S, "run": {...}, "threads": T, "state": {...}}`: E
/// epochs and S optimiser steps done, the settings of the run that wrote it, as text, for a resume
/// to compare with its own, and the trainer's state: named float32 tensors and integer counters),
/// `loss.csv` (the loss curve so far) and `checkpoint.glb` (the neural mesh after the epochs done,
/// for use and inspection; a resume does not read it).
///
/// checkpoint.json alone is the checkpoint: it holds all that a resume needs but the loss curve,
/// whose rows carry their step. Every file is written atomically, checkpoint.glb and loss.csv
/// first, so a process killed at any point leaves the checkpoint.json of the last complete
/// checkpoint, and a loss.csv that holds at least its rows (the reader cuts the ones after it).
/// A resume reads back exactly what was written (tensors bit-exact); a malformed checkpoint.json
/// raises dinemo::Error naming the file and the field.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "dinemo/core/neural_mesh_fwd.hpp"

namespace dinemo::io {

/// The checkpoint files of a training output folder.
struct TrainingCheckpointPaths {
  std::filesystem::path mesh;   ///< checkpoint.glb
  std::filesystem::path state;  ///< checkpoint.json
  std::filesystem::path loss;   ///< loss.csv
};
[[nodiscard]] TrainingCheckpointPaths CheckpointPaths(const std::filesystem::path& folder);

using CheckpointTensor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct TrainingCheckpoint {
  int epoch = 0;                        ///< epochs done (the next run starts at this epoch)
  int step = 0;                         ///< optimiser steps done (0 when the file omits it)
  std::optional<std::string> loss_csv;  ///< loss.csv (header and the first `step` rows); none when absent
  /// The run's provenance: setting → value, as the writer gave them (empty when the file has none).
  std::map<std::string, std::string> run;
  int threads = 0;  ///< threads of the loss in the run that wrote it (0: not recorded)
  /// The trainer's state by name (train::ExportTrainingState gives the names): float32 tensors,
  /// stored bit-exact, and integer counters. Both empty when the file has no state.
  std::map<std::string, CheckpointTensor> tensors;
  std::map<std::string, std::int64_t> counters;
};

/// Writes checkpoint.glb (`neural_mesh`), then loss.csv (when `checkpoint.loss_csv` is set), then
/// checkpoint.json into `folder` (which must exist). Epoch, step and threads must be >= 0, and a
/// name may not be both a tensor and a counter.
void WriteTrainingCheckpoint(const std::filesystem::path& folder, const NeuralMesh<float>& neural_mesh,
                             const TrainingCheckpoint& checkpoint);

/// The checkpoint of `folder`, or none when checkpoint.json is absent (a run that never finished
/// an epoch). checkpoint.json needs a non-negative integer 'epoch'; 'step', when present, must be
/// one too, 'threads' a positive integer, 'run' an object of strings, and 'state' an object
/// whose members are integers (counters) or tensors `{"shape": [rows, cols], "float32": base64}`
/// whose bytes are exactly rows · cols finite little-endian floats.
/// The tensors and counters are checked against 'state_sha256', the digest of 'state' that
/// the writer records, so a state changed after it was written is refused.
[[nodiscard]] std::optional<TrainingCheckpoint> ReadTrainingCheckpoint(const std::filesystem::path& folder);

/// Checks that checkpoint `c` of `folder` can be continued by a run with settings `run` (flag →
/// value, as the writer recorded them) and `steps_per_epoch`: the same settings, an epoch that
/// agrees with the optimiser steps done, and Adam's state of both banks at that step, so that the
/// resumed run ends with the model of the run that never stopped. dinemo::Error starting with
/// `what` (the flag, e.g. "train --resume") naming the file and the first difference otherwise.
void CheckCheckpointContinues(const TrainingCheckpoint& c, const std::map<std::string, std::string>& run,
                              int steps_per_epoch, const std::filesystem::path& folder, std::string_view what);

}  // namespace dinemo::io
