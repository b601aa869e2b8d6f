#pragma once
/// \file
/// Checkpoints of a training run in its output folder (docs/formats.md, `dinemo train` outputs):
/// `checkpoint.glb` (the neural mesh after the epochs done), `loss.csv` (the loss curve so far)
/// and `checkpoint.json` (`{"epoch": E, "step": S, "run": {...}}`: E epochs and S optimiser steps
/// done, and the settings of the run that wrote it, as text, for a resume to compare with its own).
///
/// Every file is written atomically and checkpoint.json last, so a checkpoint.json on disk always
/// describes a mesh and a loss curve that are complete. A resume reads back exactly what was
/// written (the mesh bit-exact); a malformed checkpoint.json raises dinemo::Error naming the file
/// and the field.

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "dinemo/core/neural_mesh.hpp"

namespace dinemo::io {

/// The checkpoint files of a training output folder.
struct TrainingCheckpointPaths {
  std::filesystem::path mesh;   ///< checkpoint.glb
  std::filesystem::path state;  ///< checkpoint.json
  std::filesystem::path loss;   ///< loss.csv
};
[[nodiscard]] TrainingCheckpointPaths CheckpointPaths(const std::filesystem::path& folder);

struct TrainingCheckpoint {
  NeuralMesh<float> neural_mesh;          ///< banks after `epoch` epochs, on the template mesh
  int epoch = 0;                          ///< epochs done (the next run starts at this epoch)
  int step = 0;                           ///< optimiser steps done (0 when the file omits it)
  std::optional<std::string> loss_csv;    ///< loss.csv as written; none when the file is absent
  /// The run's provenance: setting → value, as the writer gave them (empty when the file has none).
  std::map<std::string, std::string> run;
};

/// Writes checkpoint.glb, then loss.csv, then checkpoint.json into `folder` (which must exist).
/// `epoch` and `step` must be >= 0; `run` is stored as the checkpoint's provenance.
void WriteTrainingCheckpoint(const std::filesystem::path& folder, const NeuralMesh<float>& neural_mesh, int epoch,
                             int step, std::string_view loss_csv, const std::map<std::string, std::string>& run = {});

/// The checkpoint of `folder`, or none when checkpoint.glb or checkpoint.json is absent (a run
/// that never finished an epoch). checkpoint.json needs a non-negative integer 'epoch'; 'step',
/// when present, must be one too.
[[nodiscard]] std::optional<TrainingCheckpoint> ReadTrainingCheckpoint(const std::filesystem::path& folder);

}  // namespace dinemo::io
