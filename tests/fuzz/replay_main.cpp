// A main() for the fuzz targets without libFuzzer: `fuzz_replay TARGET PATH...` runs the target
// once on every file named (folders are walked, in sorted order). Exits 1 at the first input that
// lets an exception other than dinemo::Error escape, naming the input; 2 for a bad command line.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "replay_targets.hpp"

int main(int argc, char** argv) {
  const dinemo::fuzz::ReplayTarget* target = nullptr;
  if (argc >= 2)
    for (const auto& t : dinemo::fuzz::kReplayTargets)
      if (std::strcmp(t.name, argv[1]) == 0) target = &t;
  if (!target) {
    std::fprintf(stderr, "replay: usage: fuzz_replay TARGET PATH...; TARGET is one of");
    for (const auto& t : dinemo::fuzz::kReplayTargets) std::fprintf(stderr, " %s", t.name);
    std::fprintf(stderr, "\n");
    return 2;
  }
  std::vector<std::filesystem::path> inputs;
  for (int i = 2; i < argc; ++i) {
    const std::filesystem::path arg = argv[i];
    if (std::filesystem::is_directory(arg)) {
      for (const auto& e : std::filesystem::recursive_directory_iterator(arg))
        if (e.is_regular_file()) inputs.push_back(e.path());
    } else {
      inputs.push_back(arg);
    }
  }
  std::sort(inputs.begin(), inputs.end());
  if (inputs.empty()) {
    std::fprintf(stderr, "replay: no inputs\n");
    return 2;
  }
  for (const auto& p : inputs) {
    std::ifstream in(p, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    try {
      (void)target->run(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "replay: %s: escaped exception: %s\n", p.string().c_str(), e.what());
      return 1;
    } catch (...) {
      std::fprintf(stderr, "replay: %s: escaped exception of unknown type\n", p.string().c_str());
      return 1;
    }
  }
  std::printf("replay: %s: %zu inputs, no finding\n", target->name, inputs.size());
  return 0;
}
