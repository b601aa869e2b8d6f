#pragma once
// Helpers shared by the tests: reference-data location, scratch folders, loud skips.

#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

namespace dinemo::test {

/// Folder of the real reference data (CMake cache variable DINEMO_DATA_DIR).
inline std::filesystem::path DataDir() { return DINEMO_DATA_DIR; }
inline std::filesystem::path SourceDir() { return DINEMO_SOURCE_DIR; }

/// True when `relative` exists under DataDir(); otherwise prints a loud skip message.
inline bool HaveData(const std::string& relative) {
  const auto p = DataDir() / relative;
  if (std::filesystem::exists(p)) return true;
  std::cerr << "\n*** SKIPPED: reference data " << p.string()
            << " is absent (set -DDINEMO_DATA_DIR=...) ***\n";
  WARN("SKIPPED: reference data " << p.string() << " is absent");
  return false;
}

/// A fresh scratch folder for one test, under the build tree.
inline std::filesystem::path ScratchDir(const std::string& name) {
  const char* env = std::getenv("DINEMO_TEST_TMP");
  std::filesystem::path root = env ? env : std::filesystem::temp_directory_path() / "dinemo-test";
  auto dir = root / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

/// The Debian python with numpy/torch (the first python3 on PATH may be a bare pyenv).
inline std::string Python() { return "/usr/bin/python3"; }

}  // namespace dinemo::test
