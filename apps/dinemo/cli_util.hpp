#pragma once
// Small helpers shared by the CLI commands: option parsing of vectors, JSON output, the input
// options of an extractor, gnuplot pictures.

#include <CLI/CLI.hpp>

#include <Eigen/Core>
#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"

namespace dinemo::cli {

/// `text` as a finite double when all of it is one number (std::stod's syntax), else none.
inline std::optional<double> ParseFinite(const std::string& text) {
  // strtod, not std::stod: stod throws on a subnormal such as 1e-320 (ERANGE), which is finite.
  if (text.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end == text.c_str() + text.size() && std::isfinite(v)) return v;
  return std::nullopt;
}

/// Parses "a,b,c" into exactly n finite doubles; throws naming the option.
inline std::vector<double> ParseDoubles(const std::string& text, std::size_t n, const std::string& option) {
  std::vector<double> out;
  std::string item;
  std::stringstream ss(text);
  while (std::getline(ss, item, ',')) {
    const auto v = ParseFinite(item);
    DINEMO_CHECK(v.has_value(), option, ": '", item, "' is not a finite number");
    out.push_back(*v);
  }
  DINEMO_CHECK(out.size() == n, option, ": expected ", n, " comma-separated numbers, got ", out.size());
  return out;
}

/// Checks of a numeric option: a finite number, > 0 (Positive) or ≥ 0 (NonNegative). CLI11's
/// PositiveNumber accepts NaN and prints its upper bound, DBL_MAX, with all 309 digits.
inline CLI::Validator NumberCheck(bool allow_zero) {
  return CLI::Validator(
      [allow_zero](std::string& text) -> std::string {
        const auto v = ParseFinite(text);
        if (!v) return "'" + text + "' is not a finite number";
        if (allow_zero ? *v < 0 : *v <= 0) return "must be " + std::string(allow_zero ? ">= 0" : "> 0") + ", got " + text;
        return {};
      },
      allow_zero ? "NONNEGATIVE" : "POSITIVE");
}
inline const CLI::Validator kPositive = NumberCheck(false);
inline const CLI::Validator kNonNegative = NumberCheck(true);

/// Any finite number (an angle, a coordinate): NaN, infinities and text are refused.
inline const CLI::Validator kFinite(
    [](std::string& text) -> std::string {
      return ParseFinite(text) ? std::string() : "'" + text + "' is not a finite number";
    },
    "FINITE");

/// Formats a bound of a range for a message: integers without a decimal point.
inline std::string BoundText(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

/// A finite number in [lo, hi] (CLI::Range lets NaN through: every comparison with it is false).
inline CLI::Validator NumberIn(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        const auto v = ParseFinite(text);
        if (!v || *v < lo || *v > hi)
          return "must be a number in [" + BoundText(lo) + ", " + BoundText(hi) + "], got " + text;
        return {};
      },
      "[" + BoundText(lo) + ", " + BoundText(hi) + "]");
}

/// An integer in [lo, hi], written in decimal.
inline CLI::Validator IntegerIn(long long lo, long long hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        long long v = 0;
        const char* begin = text.data() + (text.starts_with('+') ? 1 : 0);
        const auto [end, ec] = std::from_chars(begin, text.data() + text.size(), v);
        if (ec != std::errc() || end != text.data() + text.size() || v < lo || v > hi)
          return "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + text;
        return {};
      },
      "INT in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

/// Every --threads-like option: 0 means every core.
inline const CLI::Validator kThreads = IntegerIn(0, 256);

/// The existing files that kOutputFile options name (PrintReplacedOutputs).
inline std::vector<std::string>& ReplacedOutputs() {
  static std::vector<std::string> paths;
  return paths;
}

/// An output file option: checked when the command line is read (io::CheckOutputFile: not a
/// folder, a device, a link or an input), before any work. An existing regular file is
/// replaced atomically when the command succeeds, and a note on stderr then says so.
inline const CLI::Validator kOutputFile(
    [](std::string& path) -> std::string {
      try {
        dinemo::io::CheckOutputFile(path, "");
      } catch (const dinemo::Error& e) {
        return e.what();
      }
      std::error_code ec;
      if (std::filesystem::exists(path, ec)) ReplacedOutputs().push_back(path);
      return {};
    },
    "FILE");

/// After a command succeeded: one note on stderr per existing file it replaced.
inline void PrintReplacedOutputs() {
  for (const std::string& path : ReplacedOutputs()) std::cerr << "dinemo: note: replaced the existing " << path << "\n";
}

/// --seed: an integer in [0, 2^53], so that dataset.json and checkpoint.json, which hold numbers
/// as doubles, record it exactly (CLI11 would take 2^64 as 2^64 − 1 without a word).
inline const CLI::Validator kSeed(
    [](std::string& text) -> std::string {
      std::uint64_t v = 0;
      const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
      if (ec != std::errc() || end != text.data() + text.size() || v > (std::uint64_t{1} << 53))
        return "must be an integer in [0, 2^53 = 9007199254740992], got " + text;
      return {};
    },
    "SEED");

/// A `--camera` value, the same in every command: "fx,fy,cx,cy" or "fx,fy,cx,cy,W,H" (pixels). A
/// camera without a size has width = height = 0, which a command fills from its input or refuses.
inline PinholeCamerad ParseCamera(const std::string& text, const std::string& option) {
  const auto n = static_cast<std::size_t>(std::count(text.begin(), text.end(), ',')) + 1;
  DINEMO_CHECK(n == 4 || n == 6, option, ": expected fx,fy,cx,cy or fx,fy,cx,cy,W,H, got ", n, " numbers in '",
               text, "'");
  const auto v = ParseDoubles(text, n, option);
  DINEMO_CHECK(v[0] > 0 && v[1] > 0, option, ": the focal lengths fx and fy must be > 0, got ", v[0], " and ", v[1]);
  if (n == 4) return {v[0], v[1], v[2], v[3], 0, 0};
  DINEMO_CHECK(v[4] == std::floor(v[4]) && v[5] == std::floor(v[5]) && v[4] >= 1 && v[5] >= 1 && v[4] <= 65536 &&
                   v[5] <= 65536,
               option, ": W and H must be integers in [1, 65536], got ", v[4], " and ", v[5]);
  return {v[0], v[1], v[2], v[3], static_cast<int>(v[4]), static_cast<int>(v[5])};
}

inline nlohmann::json ToJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace dinemo::cli

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "dinemo/features/mask.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/record_input.hpp"

namespace dinemo::cli {

/// Inputs of images through `extractor` (held by reference), masks through MaskToFeatureMap.
template <typename Extractor>
dinemo::io::FeatureInputOptions ExtractorInputOptions(Extractor& extractor) {
  dinemo::io::FeatureInputOptions o;
  o.extract = [&extractor](const dinemo::ImageViewU8& image) { return extractor.Extract(image); };
  o.mask_to_features = &dinemo::MaskToFeatureMap;
  return o;
}

/// Draws `png` with gnuplot: `commands` are gnuplot commands after the terminal/output setup
/// (they read CSVs the caller wrote). The PNG appears atomically (temporary name, then rename).
/// A path as a single-quoted gnuplot string (a quote inside is doubled, gnuplot's escape).
inline std::string GnuplotQuoted(const std::filesystem::path& p) {
  std::string out = "'";
  for (char c : p.string()) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

/// Draws `commands` (gnuplot, paths quoted with GnuplotQuoted) into `png`, written atomically.
/// gnuplot runs without a shell; on failure no temporary is left and the error says how gnuplot
/// ended.
inline void GnuplotPng(const std::filesystem::path& png, const std::string& commands, int width = 720,
                       int height = 480) {
  const auto dir = png.parent_path().empty() ? std::filesystem::path(".") : png.parent_path();
  const auto tmp = dir / ("." + png.filename().string() + ".tmp");
  const auto gp = dir / ("." + png.filename().string() + ".gp");
  dinemo::io::WriteFileAtomic(gp, "set terminal pngcairo size " + std::to_string(width) + "," +
                                      std::to_string(height) + "; set output " + GnuplotQuoted(tmp) + ";\n" +
                                      commands + "\n");
  const std::string gp_arg = gp.string();
  char* argv[] = {const_cast<char*>("gnuplot"), const_cast<char*>(gp_arg.c_str()), nullptr};
  pid_t pid = 0;
  int status = -1;
  const int spawned = ::posix_spawnp(&pid, "gnuplot", nullptr, nullptr, argv, environ);
  if (spawned == 0) ::waitpid(pid, &status, 0);
  std::error_code ec;
  std::filesystem::remove(gp, ec);
  const bool drawn =
      spawned == 0 && WIFEXITED(status) && WEXITSTATUS(status) == 0 && std::filesystem::exists(tmp, ec);
  if (!drawn) {
    std::filesystem::remove(tmp, ec);
    DINEMO_CHECK(spawned == 0, "cannot run gnuplot to draw ", png.string(), ": ", std::strerror(spawned),
                 " (is gnuplot installed?)");
    Fail("gnuplot failed to draw ", png.string(), " (exit status ", WIFEXITED(status) ? WEXITSTATUS(status) : -1,
         "; its message is above)");
  }
  std::filesystem::rename(tmp, png);
}

}  // namespace dinemo::cli
