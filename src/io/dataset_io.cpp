// Dataset interchange layout: annotations.jsonl records and SPair-style pair files (nlohmann-json).
#include "dinemo/io/dataset_io.hpp"

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unordered_map>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/limits.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/io/npy.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;
// Ordered: keypoint objects keep the order they were written in.
using ojson = nlohmann::ordered_json;

namespace {

const ojson* Find(const ojson& doc, const char* key) {
  const auto it = doc.find(key);
  return it == doc.end() || it->is_null() ? nullptr : &*it;
}
double Number(const ojson& j, const char* key, std::string_view source) {
  DINEMO_CHECK(j.is_number(), source, ": field '", key, "' must be a number, got ", j.dump());
  const double v = j.get<double>();
  DINEMO_CHECK(std::isfinite(v), source, ": field '", key, "' is not finite");
  return v;
}
double RequiredNumber(const ojson& doc, const char* key, std::string_view source) {
  const ojson* j = Find(doc, key);
  DINEMO_CHECK(j, source, ": missing required field '", key, "'");
  return Number(*j, key, source);
}
double OptionalNumber(const ojson& doc, const char* key, std::string_view source, double fallback) {
  const ojson* j = Find(doc, key);
  return j ? Number(*j, key, source) : fallback;
}
int Integer(const ojson& j, const char* key, std::string_view source) {
  const double v = Number(j, key, source);
  DINEMO_CHECK(v == std::floor(v) && std::abs(v) < 2e9, source, ": field '", key,
               "' must be an integer, got ", j.dump());
  return static_cast<int>(v);
}
int RequiredInt(const ojson& doc, const char* key, std::string_view source) {
  const ojson* j = Find(doc, key);
  DINEMO_CHECK(j, source, ": missing required field '", key, "'");
  return Integer(*j, key, source);
}
std::string OptionalString(const ojson& doc, const char* key, std::string_view source) {
  const ojson* j = Find(doc, key);
  if (!j) return {};
  DINEMO_CHECK(j->is_string(), source, ": field '", key, "' must be a string, got ", j->dump());
  return j->get<std::string>();
}
/// An id may be written as a string or a number.
std::string IdString(const ojson& doc, std::string_view source, std::string_view fallback) {
  const ojson* j = Find(doc, "id");
  if (!j) return std::string(fallback);
  if (j->is_string()) return j->get<std::string>();
  if (j->is_number_integer()) return std::to_string(j->get<long long>());
  Fail(source, ": field 'id' must be a string or an integer, got ", j->dump());
}
int Level(const ojson& doc, std::string_view source) {
  const ojson* j = Find(doc, "level");
  if (!j) return 0;
  int level = -1;
  if (j->is_string()) {
    std::string t = j->get<std::string>();
    if (!t.empty() && (t[0] == 'L' || t[0] == 'l')) t.erase(0, 1);
    if (t.size() == 1 && t[0] >= '0' && t[0] <= '3') level = t[0] - '0';
  } else if (j->is_number()) {
    level = Integer(*j, "level", source);
  }
  DINEMO_CHECK(level >= 0 && level <= 3, source, ": field 'level' must be 0..3 or \"L0\"..\"L3\", got ",
               j->dump());
  return level;
}
DatasetKeypoint Keypoint(const ojson& v, std::string name, std::string_view source) {
  const std::string field = "keypoints." + name;
  DINEMO_CHECK(v.is_array() && (v.size() == 2 || v.size() == 3), source, ": field '", field,
               "' must be [x, y] or [x, y, visible], got ", v.dump());
  DatasetKeypoint k;
  k.name = std::move(name);
  k.x = Number(v[0], field.c_str(), source);
  k.y = Number(v[1], field.c_str(), source);
  k.visible = true;
  if (v.size() == 3) {
    if (v[2].is_boolean()) k.visible = v[2].get<bool>();
    else k.visible = Number(v[2], field.c_str(), source) > 0;
  }
  return k;
}
std::vector<DatasetKeypoint> Keypoints(const ojson& doc, std::string_view source) {
  const ojson* j = Find(doc, "keypoints");
  std::vector<DatasetKeypoint> out;
  if (!j) return out;
  if (j->is_object()) {
    for (const auto& [name, v] : j->items()) out.push_back(Keypoint(v, name, source));
  } else if (j->is_array()) {
    for (std::size_t i = 0; i < j->size(); ++i) out.push_back(Keypoint((*j)[i], std::to_string(i), source));
  } else {
    Fail(source, ": field 'keypoints' must be an object of name: [x, y, visible] or an array");
  }
  return out;
}

std::array<double, 4> Box(const ojson& doc, const char* key, std::string_view source) {
  const ojson* j = Find(doc, key);
  std::array<double, 4> b{};
  if (!j) return b;
  DINEMO_CHECK(j->is_array() && j->size() == 4, source, ": field '", key, "' must be [x1, y1, x2, y2]");
  for (std::size_t i = 0; i < 4; ++i) b[i] = Number((*j)[i], key, source);
  return b;
}
std::vector<std::array<double, 2>> Points(const ojson& doc, const char* key, std::string_view source) {
  const ojson* j = Find(doc, key);
  std::vector<std::array<double, 2>> out;
  if (!j) return out;
  DINEMO_CHECK(j->is_array(), source, ": field '", key, "' must be a list of [x, y]");
  for (const auto& p : *j) {
    DINEMO_CHECK(p.is_array() && p.size() >= 2, source, ": field '", key, "' must be a list of [x, y]");
    out.push_back({Number(p[0], key, source), Number(p[1], key, source)});
  }
  return out;
}

}  // namespace

DatasetRecord ParseDatasetRecord(std::string_view line, std::string_view source, std::string_view default_id) {
  ojson doc;
  try {
    doc = ojson::parse(line.begin(), line.end());
  } catch (const ojson::exception& e) {
    Fail(source, ": not valid JSON (", e.what(), ")");
  }
  DINEMO_CHECK(doc.is_object(), source, ": a record must be a JSON object");
  DatasetRecord r;
  r.id = IdString(doc, source, default_id);
  r.features = OptionalString(doc, "features", source);
  r.image = OptionalString(doc, "image", source);
  r.mask = OptionalString(doc, "mask", source);
  DINEMO_CHECK(!r.features.empty() || !r.image.empty(), source,
               ": missing required field 'features' or 'image'");
  // The pose is all or nothing: a record without any pose field is unlabeled; one with some of
  // them needs azimuth and elevation (theta and distance have defaults).
  r.has_pose = Find(doc, "azimuth") || Find(doc, "elevation") || Find(doc, "theta") || Find(doc, "distance");
  if (r.has_pose) {
    r.viewpoint.azimuth = RequiredNumber(doc, "azimuth", source);
    r.viewpoint.elevation = RequiredNumber(doc, "elevation", source);
    r.viewpoint.theta = OptionalNumber(doc, "theta", source, 0.0);
    r.viewpoint.distance = OptionalNumber(doc, "distance", source, 5.0);
  }
  r.width = RequiredInt(doc, "width", source);
  r.height = RequiredInt(doc, "height", source);
  r.fx = RequiredNumber(doc, "fx", source);
  r.fy = OptionalNumber(doc, "fy", source, r.fx);
  r.cx = OptionalNumber(doc, "cx", source, 0.5 * r.width);
  r.cy = OptionalNumber(doc, "cy", source, 0.5 * r.height);
  r.level = Level(doc, source);
  r.keypoints = Keypoints(doc, source);
  r.occlusion = OptionalNumber(doc, "occlusion", source, -1.0);
  if (const ojson* j = Find(doc, "scene")) r.scene = Integer(*j, "scene", source);
  if (Find(doc, "bbox")) r.bbox = Box(doc, "bbox", source);
  r.Check(source);
  return r;
}

std::string SerializeDatasetRecord(const DatasetRecord& r) {
  ojson j;
  j["id"] = r.id;
  if (!r.features.empty()) j["features"] = r.features;
  if (!r.image.empty()) j["image"] = r.image;
  if (!r.mask.empty()) j["mask"] = r.mask;
  if (r.has_pose) {
    j["azimuth"] = r.viewpoint.azimuth;
    j["elevation"] = r.viewpoint.elevation;
    j["theta"] = r.viewpoint.theta;
    j["distance"] = r.viewpoint.distance;
  }
  j["fx"] = r.fx;
  j["fy"] = r.fy;
  j["cx"] = r.cx;
  j["cy"] = r.cy;
  j["width"] = r.width;
  j["height"] = r.height;
  j["level"] = r.level;
  if (!r.keypoints.empty()) {
    ojson k = ojson::object();
    for (const auto& p : r.keypoints) k[p.name] = ojson::array({p.x, p.y, p.visible ? 1 : 0});
    j["keypoints"] = std::move(k);
  }
  if (r.occlusion >= 0) j["occlusion"] = r.occlusion;
  if (r.scene >= 0) j["scene"] = r.scene;
  if (r.bbox) j["bbox"] = *r.bbox;
  return j.dump();
}

std::vector<DatasetRecord> ReadDatasetAnnotations(const fs::path& path) {
  std::vector<DatasetRecord> out;
  std::unordered_map<std::string, std::size_t> line_of_id;  // predictions and pairs name records by id
  // A record is a few hundred bytes (keypoints included); parsing a huge line as JSON costs
  // several times its size in memory, so a longer line is refused before it is all read.
  ForEachLine(path, CurrentInputLimits().jsonl_line_bytes, [&](std::string_view line, std::size_t number) {
    if (line.find_first_not_of(" \t") == std::string_view::npos) return;
    const std::string source = path.string() + " line " + std::to_string(number);
    out.push_back(ParseDatasetRecord(line, source, std::to_string(number)));
    const auto [it, fresh] = line_of_id.emplace(out.back().id, number);
    DINEMO_CHECK(fresh, source, ": id '", out.back().id, "' is also the id of line ", it->second);
  }, "jsonl_line_bytes");
  return out;
}

Dataset ReadDataset(const fs::path& folder) {
  DINEMO_CHECK(fs::is_directory(folder), "ReadDataset: ", folder.string(), " is not a folder");
  Dataset d;
  d.folder = folder;
  d.records = ReadDatasetAnnotations(folder / "annotations.jsonl");
  return d;
}

void ProtectDatasetInputs(const Dataset& dataset) {
  for (const char* file : {"annotations.jsonl", "dataset.json", "neural_mesh.glb"}) ProtectInput(dataset.folder / file);
  for (const auto& r : dataset.records)
    for (const std::string* file : {&r.features, &r.image, &r.mask})
      if (!file->empty()) ProtectInput(dataset.folder / *file);
}

void WriteDatasetAnnotations(const fs::path& path, std::span<const DatasetRecord> records) {
  std::string text;
  for (const auto& r : records) {
    r.Check("WriteDatasetAnnotations: record '" + r.id + "'");
    text += SerializeDatasetRecord(r);
    text += '\n';
  }
  WriteFileAtomic(path, text);
}

void WriteKeypointPair(const fs::path& path, const KeypointPair& p) {
  DINEMO_CHECK(p.src_kps.size() == p.trg_kps.size() && p.kps_ids.size() == p.src_kps.size(),
               "WriteKeypointPair: ", path.string(), ": src_kps, trg_kps and kps_ids differ in length");
  ojson j;
  j["filename"] = p.id;
  j["category"] = p.category;
  j["src_imname"] = p.src_image;
  j["trg_imname"] = p.trg_image;
  j["src_id"] = p.src_id;
  j["trg_id"] = p.trg_id;
  const auto points = [](const std::vector<std::array<double, 2>>& v) {
    ojson a = ojson::array();
    for (const auto& q : v) a.push_back({q[0], q[1]});
    return a;
  };
  j["src_kps"] = points(p.src_kps);
  j["trg_kps"] = points(p.trg_kps);
  j["kps_ids"] = p.kps_ids;
  j["kps_names"] = p.kps_names;
  j["src_bndbox"] = p.src_bndbox;
  j["trg_bndbox"] = p.trg_bndbox;
  j["viewpoint_variation"] = p.viewpoint_variation;
  j["azimuth_difference"] = p.azimuth_difference;
  WriteFileAtomic(path, j.dump(1) + "\n");
}

KeypointPair ReadKeypointPair(const fs::path& path) {
  const std::string source = path.string();
  const std::string text = ReadFileText(path);
  ojson doc;
  try {
    doc = ojson::parse(text);
  } catch (const ojson::exception& e) {
    Fail(source, ": not valid JSON (", e.what(), ")");
  }
  DINEMO_CHECK(doc.is_object(), source, ": a pair file must be a JSON object");
  KeypointPair p;
  p.id = OptionalString(doc, "filename", source);
  if (p.id.empty()) p.id = path.stem().string();
  if (const ojson* c = Find(doc, "category"); c && c->is_string()) p.category = c->get<std::string>();
  p.src_image = OptionalString(doc, "src_imname", source);
  p.trg_image = OptionalString(doc, "trg_imname", source);
  DINEMO_CHECK(!p.src_image.empty() && !p.trg_image.empty(), source,
               ": missing required field 'src_imname' or 'trg_imname'");
  p.src_id = OptionalString(doc, "src_id", source);
  p.trg_id = OptionalString(doc, "trg_id", source);
  p.src_kps = Points(doc, "src_kps", source);
  p.trg_kps = Points(doc, "trg_kps", source);
  DINEMO_CHECK(p.src_kps.size() == p.trg_kps.size(), source, ": src_kps has ", p.src_kps.size(),
               " points but trg_kps has ", p.trg_kps.size());
  if (const ojson* ids = Find(doc, "kps_ids")) {
    DINEMO_CHECK(ids->is_array() && ids->size() == p.src_kps.size(), source,
                 ": field 'kps_ids' must list one id per keypoint");
    for (const auto& v : *ids) p.kps_ids.push_back(Integer(v, "kps_ids", source));
  } else {
    for (std::size_t i = 0; i < p.src_kps.size(); ++i) p.kps_ids.push_back(static_cast<int>(i));
  }
  if (const ojson* names = Find(doc, "kps_names"); names && names->is_array())
    for (const auto& v : *names) p.kps_names.push_back(v.is_string() ? v.get<std::string>() : v.dump());
  p.src_bndbox = Box(doc, "src_bndbox", source);
  p.trg_bndbox = Box(doc, "trg_bndbox", source);
  if (const ojson* v = Find(doc, "viewpoint_variation")) p.viewpoint_variation = Integer(*v, "viewpoint_variation", source);
  p.azimuth_difference = OptionalNumber(doc, "azimuth_difference", source, 0.0);
  return p;
}

void WriteDatasetMetadata(const fs::path& path, std::span<const MetadataField> fields) {
  ojson j = ojson::object();
  for (const auto& f : fields) {
    if (f.is_number) j[f.key] = f.number;
    else j[f.key] = f.text;
  }
  WriteFileAtomic(path, j.dump(2) + "\n");
}

void WriteDatasetNeuralMesh(const fs::path& folder, const NeuralMesh<float>& nm) {
  nm.Check("WriteDatasetNeuralMesh");
  fs::create_directories(folder);
  WriteOff(folder / "mesh.off", nm.mesh.Cast<double>());
  const auto write = [&](const char* name, const NeuralMesh<float>::Features& m) {
    const std::vector<float> v(m.data(), m.data() + m.size());  // row-major: C order
    WriteNpy<float>(folder / name, v, {static_cast<std::size_t>(m.rows()), static_cast<std::size_t>(m.cols())});
  };
  write("vertex_features.npy", nm.vertex_features);
  write("background_features.npy", nm.background_features);
  SaveNeuralMesh(folder / "neural_mesh.glb", nm);
}

Image MaskImage(std::span<const std::uint8_t> mask, int width, int height) {
  DINEMO_CHECK(width > 0 && height > 0 && mask.size() == static_cast<std::size_t>(width) * height,
               "MaskImage: ", mask.size(), " values for ", width, "x", height);
  Image im;
  im.width = width;
  im.height = height;
  im.channels = 1;
  im.pixels.assign(mask.begin(), mask.end());
  return im;
}

void WriteFeatureRecordFiles(const fs::path& folder, const std::string& name, const FeatureMap<float>& features,
                             std::span<const std::uint8_t> mask, DatasetRecord& record) {
  fs::create_directories(folder / "features");
  record.features = "features/" + name + ".npy";
  WriteFeatureMapNpy(folder / record.features, features);
  record.mask.clear();
  if (!mask.empty()) {
    fs::create_directories(folder / "masks");
    record.mask = "masks/" + name + ".png";
    WritePng(folder / record.mask, MaskImage(mask, features.width(), features.height()));
  }
}

void WriteImageRecordFiles(const fs::path& folder, const std::string& name, const Image& image,
                           std::span<const std::uint8_t> mask, DatasetRecord& record) {
  image.Check("WriteImageRecordFiles");
  fs::create_directories(folder / "images");
  record.image = "images/" + name + ".png";
  WritePng(folder / record.image, image);
  record.mask.clear();
  if (!mask.empty()) {
    fs::create_directories(folder / "masks");
    record.mask = "masks/" + name + ".png";
    WritePng(folder / record.mask, MaskImage(mask, image.width, image.height));
  }
}

}  // namespace dinemo::io
