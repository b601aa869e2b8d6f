#pragma once
// Small helpers shared by the CLI commands: option parsing of vectors, JSON output.

#include <CLI/CLI.hpp>

#include <Eigen/Core>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo::cli {

/// Parses "a,b,c" into exactly n finite doubles; throws naming the option.
inline std::vector<double> ParseDoubles(const std::string& text, std::size_t n, const std::string& option) {
  std::vector<double> out;
  std::string item;
  std::stringstream ss(text);
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      const double v = std::stod(item, &used);
      DINEMO_CHECK(used == item.size() && std::isfinite(v), "");
      out.push_back(v);
    } catch (...) {
      Fail(option, ": '", item, "' is not a finite number");
    }
  }
  DINEMO_CHECK(out.size() == n, option, ": expected ", n, " comma-separated numbers, got ", out.size());
  return out;
}

inline nlohmann::json ToJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace dinemo::cli
