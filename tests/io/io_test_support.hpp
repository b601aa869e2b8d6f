#pragma once
// Helpers of the io tests: running the oracle scripts, writing fixture files.

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "test_support.hpp"

namespace dinemo::test {

inline std::filesystem::path OraclesDir() { return DINEMO_ORACLES_DIR; }

/// Single-quoted for /bin/sh.
inline std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

struct CommandResult {
  int status = -1;
  std::string output;  ///< stdout and stderr
};

inline CommandResult RunCommand(const std::string& cmd) {
  CommandResult r;
  std::FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

/// Runs an oracle script with the Debian python; `args` are already quoted.
inline CommandResult RunPython(const std::string& script, const std::string& args) {
  return RunCommand(Python() + " " + Quote((OraclesDir() / script).string()) + " " + args);
}

/// True when /usr/bin/python3 has numpy (and scipy when asked); otherwise a loud skip.
inline bool HavePython(bool scipy = false) {
  const auto r = RunCommand(Python() + (scipy ? " -c 'import numpy, scipy.io'" : " -c 'import numpy'"));
  if (r.status == 0) return true;
  std::cerr << "\n*** SKIPPED: " << Python() << " lacks numpy" << (scipy ? "/scipy" : "") << " ***\n";
  WARN("SKIPPED: python oracle unavailable");
  return false;
}

/// Concatenation by append (GCC 12's -Wrestrict misfires on "x" + std::to_string(n) + ...).
template <typename... Parts>
std::string Cat(const Parts&... parts) {
  std::string out;
  (out.append(std::string_view(parts)), ...);
  return out;
}

inline void WriteText(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

inline std::string ReadAll(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace dinemo::test
