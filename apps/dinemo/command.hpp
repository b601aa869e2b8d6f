#pragma once
// Subcommand registry of the dinemo CLI. A command file defines
//   static const dinemo::cli::Registrar kReg{"name", "one-line description", &Setup};
// where Setup(CLI::App& sub) adds the options and a callback. No algorithm lives in the CLI:
// callbacks parse, call the library, and report.

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

#include "dinemo/io/atomic_file.hpp"

namespace dinemo::cli {

struct Command {
  std::string name;
  std::string description;
  std::function<void(CLI::App&)> setup;
};

inline std::vector<Command>& Registry() {
  static std::vector<Command> commands;
  return commands;
}

struct Registrar {
  Registrar(std::string name, std::string description, std::function<void(CLI::App&)> setup) {
    Registry().push_back({std::move(name), std::move(description), std::move(setup)});
  }
};

/// CLI::ExistingFile that also marks the file as an input of this run (io::ProtectInput), so
/// that no output of the run can replace it. Every input file option checks with it.
inline const CLI::Validator kInputFile(
    [](std::string& path) {
      std::string problem = CLI::ExistingFile(path);
      if (problem.empty()) dinemo::io::ProtectInput(path);
      return problem;
    },
    "FILE");

}  // namespace dinemo::cli
