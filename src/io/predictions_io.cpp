// predictions.jsonl and the ground-truth sources of `dinemo evaluate`.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <unordered_map>

#include "dinemo/core/error.hpp"
#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/limits.hpp"
#include "dinemo/io/predictions_io.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {
constexpr double kDeg = 180.0 / std::numbers::pi;

json Number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

double NumberOrNan(const json& obj, const char* key, std::string_view source, bool required) {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    DINEMO_CHECK(!required, source, ": missing field '", key, "'");
    return std::numeric_limits<double>::quiet_NaN();
  }
  if (it->is_null()) return std::numeric_limits<double>::quiet_NaN();
  DINEMO_CHECK(it->is_number(), source, ": field '", key, "' must be a number or null");
  return it->get<double>();
}

// An angle field in radians: NAME_deg or NAME_rad (exactly one of them); a bare NAME, whose unit
// cannot be told, is refused.
double AngleRadians(const json& obj, const std::string& name, std::string_view source) {
  const bool deg = obj.contains(name + "_deg"), rad = obj.contains(name + "_rad");
  DINEMO_CHECK(!(deg && rad), source, ": both '", name, "_deg' and '", name, "_rad' are given");
  if (deg) return NumberOrNan(obj, (name + "_deg").c_str(), source, true) / kDeg;
  if (rad) return NumberOrNan(obj, (name + "_rad").c_str(), source, true);
  DINEMO_CHECK(!obj.contains(name), source, ": field '", name, "' has no unit: a prediction gives '", name,
               "_deg' or '", name, "_rad' (docs/formats.md)");
  Fail(source, ": missing field '", name, "_deg'");
}
}  // namespace

std::string SerializePrediction(const PosePrediction& p) {
  json j = {{"id", p.id},
            {"azimuth_deg", Number(p.viewpoint.azimuth * kDeg)},
            {"elevation_deg", Number(p.viewpoint.elevation * kDeg)},
            {"theta_deg", Number(p.viewpoint.theta * kDeg)},
            {"distance", Number(p.viewpoint.distance)},
            {"score", Number(p.score)},
            {"std_deg", json::array({Number(p.std_deg[0]), Number(p.std_deg[1]), Number(p.std_deg[2])})},
            {"iterations", p.iterations},
            {"time_ms", Number(p.time_ms)},
            {"status", p.status}};
  return j.dump();
}

PosePrediction ParsePrediction(std::string_view line, std::string_view source) {
  json j;
  try {
    j = json::parse(line);
  } catch (const json::exception& e) {
    Fail(source, ": not a JSON object (", e.what(), ")");
  }
  DINEMO_CHECK(j.is_object(), source, ": not a JSON object");
  PosePrediction p;
  const auto id = j.find("id");
  DINEMO_CHECK(id != j.end() && (id->is_string() || id->is_number_integer()), source,
               ": field 'id' must be a string or an integer");
  p.id = id->is_string() ? id->get<std::string>() : std::to_string(id->get<long long>());
  p.viewpoint.azimuth = AngleRadians(j, "azimuth", source);
  p.viewpoint.elevation = AngleRadians(j, "elevation", source);
  p.viewpoint.theta = AngleRadians(j, "theta", source);
  p.viewpoint.distance = NumberOrNan(j, "distance", source, false);
  p.score = NumberOrNan(j, "score", source, false);
  p.time_ms = NumberOrNan(j, "time_ms", source, false);
  p.std_deg.fill(std::numeric_limits<double>::quiet_NaN());
  if (const auto c = j.find("std_deg"); c != j.end()) {
    DINEMO_CHECK(c->is_array() && c->size() == 3, source, ": field 'std_deg' must be an array of 3 numbers or nulls");
    for (std::size_t k = 0; k < 3; ++k) {
      DINEMO_CHECK((*c)[k].is_number() || (*c)[k].is_null(), source, ": field 'std_deg' must hold numbers or nulls");
      p.std_deg[k] = (*c)[k].is_number() ? (*c)[k].get<double>() : std::numeric_limits<double>::quiet_NaN();
    }
  }
  if (const auto it = j.find("iterations"); it != j.end() && it->is_number_integer()) p.iterations = it->get<int>();
  if (const auto it = j.find("status"); it != j.end()) {
    DINEMO_CHECK(it->is_string(), source, ": field 'status' must be a string");
    p.status = it->get<std::string>();
  }
  return p;
}

std::vector<PosePrediction> ReadPredictions(const fs::path& path) {
  std::vector<PosePrediction> out;
  std::unordered_map<std::string, std::size_t> line_of_id;  // one prediction per record
  // A prediction is a few hundred bytes; a longer line is refused before it is all read.
  ForEachLine(path, CurrentInputLimits().jsonl_line_bytes, [&](std::string_view line, std::size_t number) {
    if (line.find_first_not_of(" \t\r") == std::string_view::npos) return;
    const std::string source = path.string() + ":" + std::to_string(number);
    out.push_back(ParsePrediction(line, source));
    const auto [it, fresh] = line_of_id.emplace(out.back().id, number);
    DINEMO_CHECK(fresh, source, ": id '", out.back().id, "' is also the id of line ", it->second);
  }, "jsonl_line_bytes");
  return out;
}

void WritePredictions(const fs::path& path, std::span<const PosePrediction> predictions) {
  std::string text;
  for (const auto& p : predictions) text += SerializePrediction(p) + "\n";
  WriteFileAtomic(path, text);
}

std::vector<PoseRecord> ReadGroundTruth(const fs::path& path, int level) {
  DINEMO_CHECK(fs::exists(path), path.string(), ": no such file or folder");
  std::vector<PoseRecord> out;
  const auto from_jsonl = [&](const fs::path& file) {
    for (const auto& r : ReadDatasetAnnotations(file)) out.push_back(r.ToPoseRecord());
  };
  if (fs::is_regular_file(path)) {
    DINEMO_CHECK(detail::LowerExtension(path) == ".jsonl", path.string(),
                 ": expected an annotations .jsonl file or a folder of annotations");
    from_jsonl(path);
    return out;
  }
  if (fs::exists(path / "annotations.jsonl")) {
    from_jsonl(path / "annotations.jsonl");
    return out;
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(path))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::map<std::string, fs::path> file_of_id;  // id = file stem: a.json and a.npz would both be 'a'
  for (const auto& f : files) {
    const std::string ext = detail::LowerExtension(f);
    if (ext != ".mat" && ext != ".npz" && ext != ".json") continue;
    const auto [it, fresh] = file_of_id.emplace(f.stem().string(), f);
    DINEMO_CHECK(fresh, f.string(), ": gives the same image id '", f.stem().string(), "' as ", it->second.string(),
                 "; keep one annotation file per image");
    if (ext == ".mat") {
      const auto objects = ReadPascal3DMat(f);
      const auto it = std::find_if(objects.begin(), objects.end(), [](const auto& o) { return o.has_viewpoint; });
      DINEMO_CHECK(it != objects.end(), f.string(), ": no object with a viewpoint");
      out.push_back({f.stem().string(), it->Viewpoint(), level});
    } else if (ext == ".npz") {
      out.push_back({f.stem().string(), ReadNemoAnnotationNpz(f).Viewpoint(), level});
    } else if (ext == ".json") {
      out.push_back({f.stem().string(), ReadNemoAnnotationJson(f).Viewpoint(), level});
    }
  }
  DINEMO_CHECK(!out.empty(), path.string(), ": no annotations.jsonl and no .mat/.npz/.json annotation files");
  return out;
}

}  // namespace dinemo::io
