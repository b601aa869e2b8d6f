// The fuzz targets of the replay executable, by name (defined in the generated
// replay_targets.cpp, which compiles every target source in one unit).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace dinemo::fuzz {

struct ReplayTarget {
  const char* name;
  int (*run)(const std::uint8_t* data, std::size_t size);
};

extern const std::span<const ReplayTarget> kReplayTargets;

}  // namespace dinemo::fuzz
