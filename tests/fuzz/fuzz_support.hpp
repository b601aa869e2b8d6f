// Shared by every fuzz target: the refusal rule, a per-process scratch folder for loaders that
// take a path, and splitting one input into several files.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <unistd.h>

#include "dinemo/core/error.hpp"

namespace dinemo::fuzz {

/// A folder of this process (created once, reused by every input, removed at exit).
inline const std::filesystem::path& ScratchDir() {
  struct Dir {
    std::filesystem::path path;
    Dir() {
      path = std::filesystem::temp_directory_path() / ("dinemo-fuzz-" + std::to_string(::getpid()));
      std::filesystem::create_directories(path);
    }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Dir dir;
  return dir.path;
}

/// Writes `bytes` to ScratchDir()/name (replacing it) and returns the path.
inline std::filesystem::path WriteScratch(const std::string& name, std::string_view bytes) {
  const auto path = ScratchDir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

/// Removes ScratchDir()/name if present (a part the input did not supply).
inline void RemoveScratch(const std::string& name) {
  std::error_code ec;
  std::filesystem::remove(ScratchDir() / name, ec);
}

/// The input split at each line "--8<--" (the separator and its newline dropped): one input can
/// carry an OBJ and its MTL, or a checkpoint.json and its checkpoint.glb.
inline std::vector<std::string_view> SplitParts(std::string_view data) {
  constexpr std::string_view kSep = "\n--8<--\n";
  std::vector<std::string_view> parts;
  for (;;) {
    const auto at = data.find(kSep);
    if (at == std::string_view::npos) break;
    parts.push_back(data.substr(0, at));
    data.remove_prefix(at + kSep.size());
  }
  parts.push_back(data);
  return parts;
}

/// Writes parts[first + i] to ScratchDir()/names[i], and removes names[i] where the input has no
/// such part, so that no file is left from an earlier input.
inline void WriteParts(const std::vector<std::string_view>& parts, std::size_t first,
                       std::initializer_list<const char*> names) {
  std::size_t i = first;
  for (const char* name : names) {
    if (i < parts.size()) (void)WriteScratch(name, parts[i]);
    else RemoveScratch(name);
    ++i;
  }
}

inline std::string_view AsText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// Runs `f`; a dinemo::Error is the loader's normal refusal of bad input. Any other exception
/// escapes, and libFuzzer (or the replay driver) reports it as a finding.
template <typename F>
void Refusable(F&& f) {
  try {
    f();
  } catch (const dinemo::Error&) {
  }
}

}  // namespace dinemo::fuzz

// libFuzzer's entry point, or, in the replay executable that holds every target in one unit
// (replay_targets.cpp, which tests/fuzz/CMakeLists.txt generates), the name that unit gives each target.
#ifndef DINEMO_FUZZ_TARGET_NAME
#define DINEMO_FUZZ_TARGET_NAME LLVMFuzzerTestOneInput
#endif
#define DINEMO_FUZZ_TARGET \
  extern "C" int DINEMO_FUZZ_TARGET_NAME(const std::uint8_t* data, std::size_t size)
