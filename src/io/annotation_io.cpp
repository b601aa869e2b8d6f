// Pose annotations: NeMo JSON (nlohmann), NeMo .npz (libzip + ParseNpy), PASCAL3D+ .mat (matio).
#include "dinemo/io/annotation_io.hpp"

#include <matio.h>

#include <cmath>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/limits.hpp"
#include "dinemo/io/npy.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A PASCAL3D+ annotation file holds a few kilobytes: these bounds are far above any real one.

// ---------------------------------------------------------------------------------------------
// JSON
// ---------------------------------------------------------------------------------------------
double JsonNumber(const json& j, const char* key, const std::string& source) {
  DINEMO_CHECK(j.is_number(), source, ": '", key, "' must be a number");
  const double v = j.get<double>();
  DINEMO_CHECK(std::isfinite(v), source, ": '", key, "' is not finite");
  return v;
}
double Required(const json& doc, const char* key, const std::string& source) {
  const auto it = doc.find(key);
  DINEMO_CHECK(it != doc.end(), source, ": missing required key '", key, "'");
  return JsonNumber(*it, key, source);
}
template <std::size_t N>
std::array<double, N> JsonArray(const json& doc, const char* key, const std::string& source,
                                std::array<double, N> fallback = {}) {
  const auto it = doc.find(key);
  if (it == doc.end()) return fallback;
  DINEMO_CHECK(it->is_array() && it->size() == N, source, ": '", key, "' must be an array of ", N,
               " numbers");
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = JsonNumber((*it)[i], key, source);
  return out;
}
bool JsonFlag(const json& doc, const char* key, const std::string& source) {
  const auto it = doc.find(key);
  if (it == doc.end()) return false;
  if (it->is_boolean()) return it->get<bool>();
  return JsonNumber(*it, key, source) != 0.0;
}
int JsonInt(const json& doc, const char* key, const std::string& source, int fallback) {
  const auto it = doc.find(key);
  if (it == doc.end()) return fallback;
  const double v = JsonNumber(*it, key, source);
  DINEMO_CHECK(v == std::floor(v) && std::abs(v) < 2e9, source, ": '", key, "' must be an integer");
  return static_cast<int>(v);
}

// ---------------------------------------------------------------------------------------------
// NPZ
// ---------------------------------------------------------------------------------------------
using Npz = std::map<std::string, NpyArray>;
std::vector<double> NpzValues(const Npz& npz, const char* key, const std::string& source) {
  const auto it = npz.find(key);
  DINEMO_CHECK(it != npz.end(), source, ": missing member '", key, ".npy'");
  const auto v = NpyAs<double>(it->second, source + "[" + key + "]");
  for (double x : v) DINEMO_CHECK(std::isfinite(x), source, ": '", key, "' is not finite");
  return v;
}
double NpzScalar(const Npz& npz, const char* key, const std::string& source) {
  const auto v = NpzValues(npz, key, source);
  DINEMO_CHECK(v.size() == 1, source, ": '", key, "' must hold one value, holds ", v.size());
  return v[0];
}
double NpzScalarOr(const Npz& npz, const char* key, const std::string& source, double fallback) {
  return npz.count(key) ? NpzScalar(npz, key, source) : fallback;
}
template <std::size_t N>
std::array<double, N> NpzArray(const Npz& npz, const char* key, const std::string& source) {
  if (!npz.count(key)) return {};
  const auto v = NpzValues(npz, key, source);
  DINEMO_CHECK(v.size() == N, source, ": '", key, "' must hold ", N, " values, holds ", v.size());
  std::array<double, N> out{};
  std::copy(v.begin(), v.end(), out.begin());
  return out;
}

int ToInt(double v, const char* key, const std::string& source) {
  DINEMO_CHECK(v == std::floor(v) && std::abs(v) < 2e9, source, ": '", key, "' must be an integer");
  return static_cast<int>(v);
}

// ---------------------------------------------------------------------------------------------
// MAT
// ---------------------------------------------------------------------------------------------
constexpr double kDegToRad = std::numbers::pi / 180.0;

bool IsEmpty(const matvar_t* v) {
  if (v == nullptr || v->rank <= 0 || v->dims == nullptr) return true;
  for (int k = 0; k < v->rank; ++k)
    if (v->dims[k] == 0) return true;
  return false;
}
// prod(dims); the largest size_t when the product overflows (no file holds that many elements).
std::size_t NumElems(const matvar_t* v) {
  std::size_t n = 1;
  for (int k = 0; k < v->rank; ++k)
    if (__builtin_mul_overflow(n, v->dims[k], &n)) return std::numeric_limits<std::size_t>::max();
  return n;
}

// Element i of a numeric or logical variable as double (matio stores data in the class type).
double MatNumber(const matvar_t* v, std::size_t i, const std::string& what) {
  DINEMO_CHECK(!IsEmpty(v) && v->data != nullptr && i < NumElems(v) && v->isComplex == 0, what,
               " is empty or not a real number");
  const void* d = v->data;
  switch (v->class_type) {
    case MAT_C_DOUBLE: return static_cast<const double*>(d)[i];
    case MAT_C_SINGLE: return static_cast<const float*>(d)[i];
    case MAT_C_INT8: return static_cast<const std::int8_t*>(d)[i];
    case MAT_C_UINT8: return static_cast<const std::uint8_t*>(d)[i];
    case MAT_C_INT16: return static_cast<const std::int16_t*>(d)[i];
    case MAT_C_UINT16: return static_cast<const std::uint16_t*>(d)[i];
    case MAT_C_INT32: return static_cast<const std::int32_t*>(d)[i];
    case MAT_C_UINT32: return static_cast<const std::uint32_t*>(d)[i];
    case MAT_C_INT64: return static_cast<double>(static_cast<const std::int64_t*>(d)[i]);
    case MAT_C_UINT64: return static_cast<double>(static_cast<const std::uint64_t*>(d)[i]);
    default: Fail(what, " is not numeric (class ", static_cast<int>(v->class_type), ")");
  }
}

std::string MatString(const matvar_t* v, const std::string& what) {
  if (IsEmpty(v)) return {};
  DINEMO_CHECK(v->class_type == MAT_C_CHAR && v->data != nullptr, what, " is not a char array");
  const std::size_t n = NumElems(v);
  std::string out;
  for (std::size_t i = 0; i < n; ++i) {
    unsigned cp = 0;
    switch (v->data_type) {
      case MAT_T_UINT8:
      case MAT_T_INT8:
      case MAT_T_UTF8: cp = static_cast<const unsigned char*>(v->data)[i]; break;
      case MAT_T_UINT16:
      case MAT_T_INT16:
      case MAT_T_UTF16: cp = static_cast<const std::uint16_t*>(v->data)[i]; break;
      default: Fail(what, " has an unsupported character encoding");
    }
    DINEMO_CHECK(cp < 0x80, what, " is not ASCII");  // class names are ASCII
    out += static_cast<char>(cp);
  }
  return out;
}

matvar_t* Field(matvar_t* s, const char* name, int index) {
  return Mat_VarGetStructFieldByName(s, name, static_cast<std::size_t>(index));
}

double RequiredNumber(matvar_t* s, const char* name, int index, const std::string& what) {
  matvar_t* f = Field(s, name, index);
  DINEMO_CHECK(f != nullptr, what, " has no field '", name, "'");
  return MatNumber(f, 0, what + "." + name);
}

// PASCAL3D+ keeps `azimuth`/`elevation` when the fine annotation exists and `*_coarse` always.
double Angle(matvar_t* vp, const char* fine, const char* coarse, int index, const std::string& what) {
  matvar_t* f = Field(vp, fine, index);
  if (f != nullptr && !IsEmpty(f)) return MatNumber(f, 0, what + "." + fine) * kDegToRad;
  matvar_t* c = Field(vp, coarse, index);
  DINEMO_CHECK(c != nullptr && !IsEmpty(c), what, " has neither '", fine, "' nor '", coarse, "'");
  return MatNumber(c, 0, what + "." + coarse) * kDegToRad;
}

bool Flag(matvar_t* s, const char* name, int index, const std::string& what) {
  matvar_t* f = Field(s, name, index);
  if (f == nullptr || IsEmpty(f)) return false;
  return MatNumber(f, 0, what + "." + name) != 0.0;
}

}  // namespace

void Pascal3DObject::Check(std::string_view source) const {
  if (!has_viewpoint) return;
  const std::pair<const char*, double> finite[] = {{"azimuth", azimuth}, {"elevation", elevation}, {"theta", theta},
                                                   {"px", px}, {"py", py}};
  for (const auto& [key, v] : finite) DINEMO_CHECK(std::isfinite(v), source, ": '", key, "' must be finite");
  const std::pair<const char*, double> positive[] = {{"distance", distance}, {"focal", focal}, {"viewport", viewport}};
  for (const auto& [key, v] : positive)
    DINEMO_CHECK(std::isfinite(v) && v > 0, source, ": '", key, "' must be > 0, got ", v);
}

NemoAnnotation ReadNemoAnnotationJson(const fs::path& path) {
  const std::string source = path.string();
  const std::string text = ReadFileText(path, std::size_t(1) << 28);
  const json doc = json::parse(text, nullptr, /*allow_exceptions=*/false);
  DINEMO_CHECK(!doc.is_discarded(), source, ": not valid JSON");
  DINEMO_CHECK(doc.is_object(), source, ": the annotation must be a JSON object");
  NemoAnnotation a;
  a.azimuth = Required(doc, "azimuth", source);
  a.elevation = Required(doc, "elevation", source);
  a.theta = Required(doc, "theta", source);
  a.distance = Required(doc, "distance", source);
  const auto pp = doc.find("principal");
  DINEMO_CHECK(pp != doc.end(), source, ": missing required key 'principal'");
  const auto principal = JsonArray<2>(doc, "principal", source);
  a.px = principal[0];
  a.py = principal[1];
  if (doc.contains("focal")) a.focal = Required(doc, "focal", source);
  if (doc.contains("viewport")) a.viewport = Required(doc, "viewport", source);
  a.bbox = JsonArray<4>(doc, "bbox", source);
  a.box = JsonArray<6>(doc, "box", source);
  a.box_ori = JsonArray<6>(doc, "box_ori", source);
  a.box_obj = JsonArray<6>(doc, "box_obj", source);
  if (doc.contains("resize_rate")) a.resize_rate = Required(doc, "resize_rate", source);
  a.width = JsonInt(doc, "width", source, 0);
  a.height = JsonInt(doc, "height", source, 0);
  a.cad_index = JsonInt(doc, "cad_index", source, 0);
  a.truncated = JsonFlag(doc, "truncated", source);
  a.occluded = JsonFlag(doc, "occluded", source);
  a.difficult = JsonFlag(doc, "difficult", source);
  for (const char* key : {"name", "class", "cls"}) {
    const auto it = doc.find(key);
    if (it == doc.end()) continue;
    DINEMO_CHECK(it->is_string(), source, ": '", key, "' must be a string");
    (std::string_view(key) == "name" ? a.name : a.cls) = it->get<std::string>();
  }
  if (const auto it = doc.find("padding"); it != doc.end()) {
    DINEMO_CHECK(it->is_array() && it->size() == 3, source, ": 'padding' must be 3 pairs");
    for (std::size_t r = 0; r < 3; ++r) {
      DINEMO_CHECK((*it)[r].is_array() && (*it)[r].size() == 2, source, ": 'padding' must be 3 pairs");
      for (std::size_t c = 0; c < 2; ++c)
        a.padding[r][c] = ToInt(JsonNumber((*it)[r][c], "padding", source), "padding", source);
    }
  }
  if (const auto it = doc.find("cropped_kp_list"); it != doc.end()) {
    DINEMO_CHECK(it->is_array(), source, ": 'cropped_kp_list' must be an array of pairs");
    for (const auto& kp : *it) {
      DINEMO_CHECK(kp.is_array() && kp.size() == 2, source, ": 'cropped_kp_list' must be an array of pairs");
      a.cropped_keypoints.push_back({JsonNumber(kp[0], "cropped_kp_list", source),
                                     JsonNumber(kp[1], "cropped_kp_list", source)});
    }
  }
  if (const auto it = doc.find("visible"); it != doc.end()) {
    DINEMO_CHECK(it->is_array(), source, ": 'visible' must be an array");
    for (const auto& v : *it) a.keypoint_visible.push_back(ToInt(JsonNumber(v, "visible", source), "visible", source));
  }
  a.Check(source);
  return a;
}

NemoAnnotation ReadNemoAnnotationNpz(const fs::path& path) {
  const std::string source = path.string();
  const Npz npz = ReadNpz(path);
  NemoAnnotation a;
  a.azimuth = NpzScalar(npz, "azimuth", source);
  a.elevation = NpzScalar(npz, "elevation", source);
  a.theta = NpzScalar(npz, "theta", source);
  a.distance = NpzScalar(npz, "distance", source);
  const auto principal = NpzArray<2>(npz, "principal", source);
  DINEMO_CHECK(npz.count("principal"), source, ": missing member 'principal.npy'");
  a.px = principal[0];
  a.py = principal[1];
  a.focal = NpzScalarOr(npz, "focal", source, 1.0);
  a.viewport = NpzScalarOr(npz, "viewport", source, 3000.0);
  a.resize_rate = NpzScalarOr(npz, "resize_rate", source, 1.0);
  a.bbox = NpzArray<4>(npz, "bbox", source);
  a.box = NpzArray<6>(npz, "box", source);
  a.box_ori = NpzArray<6>(npz, "box_ori", source);
  a.box_obj = NpzArray<6>(npz, "box_obj", source);
  a.width = ToInt(NpzScalarOr(npz, "width", source, 0), "width", source);
  a.height = ToInt(NpzScalarOr(npz, "height", source, 0), "height", source);
  a.cad_index = ToInt(NpzScalarOr(npz, "cad_index", source, 0), "cad_index", source);
  a.truncated = NpzScalarOr(npz, "truncated", source, 0) != 0;
  a.occluded = NpzScalarOr(npz, "occluded", source, 0) != 0;
  a.difficult = NpzScalarOr(npz, "difficult", source, 0) != 0;
  if (const auto it = npz.find("name"); it != npz.end()) a.name = NpyString(it->second, source + "[name]");
  for (const char* key : {"class", "cls"})
    if (const auto it = npz.find(key); it != npz.end()) a.cls = NpyString(it->second, source + "[" + key + "]");
  if (npz.count("padding")) {
    const auto v = NpzValues(npz, "padding", source);
    DINEMO_CHECK(v.size() == 6, source, ": 'padding' must be 3x2");
    for (std::size_t k = 0; k < 6; ++k) a.padding[k / 2][k % 2] = ToInt(v[k], "padding", source);
  }
  if (npz.count("cropped_kp_list")) {
    const auto v = NpzValues(npz, "cropped_kp_list", source);
    DINEMO_CHECK(v.size() % 2 == 0, source, ": 'cropped_kp_list' must be (K, 2)");
    for (std::size_t k = 0; k < v.size(); k += 2) a.cropped_keypoints.push_back({v[k], v[k + 1]});
  }
  if (npz.count("visible"))
    for (double v : NpzValues(npz, "visible", source)) a.keypoint_visible.push_back(ToInt(v, "visible", source));
  a.Check(source);
  return a;
}

std::vector<Pascal3DObject> ReadPascal3DMat(const fs::path& path) {
  const std::string source = path.string();
  DINEMO_CHECK(fs::is_regular_file(path), source, ": no such file");
  // matio sizes its allocations from the file's counts: they are checked against the bytes first.
  const InputLimits limits = CurrentInputLimits();
  detail::CheckMat5Structure(ReadFileBytes(path, limits.mat_file_bytes), source, limits.mat_inflated_bytes);
  const std::unique_ptr<mat_t, int (*)(mat_t*)> mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY), Mat_Close);
  DINEMO_CHECK(mat != nullptr, source, ": not a readable MATLAB .mat file");
  const std::unique_ptr<matvar_t, void (*)(matvar_t*)> record(Mat_VarRead(mat.get(), "record"), Mat_VarFree);
  DINEMO_CHECK(record != nullptr, source, ": no variable 'record'");
  DINEMO_CHECK(record->class_type == MAT_C_STRUCT && !IsEmpty(record.get()), source,
               ": 'record' is not a struct");
  matvar_t* objects = Field(record.get(), "objects", 0);
  DINEMO_CHECK(objects != nullptr, source, ": record has no field 'objects'");
  if (IsEmpty(objects)) return {};
  DINEMO_CHECK(objects->class_type == MAT_C_STRUCT, source, ": record.objects is not a struct array");
  const std::size_t n = NumElems(objects);
  // The dims are the file's word: the struct's field pointers (n × fields) must be there too.
  const std::size_t fields = Mat_VarGetNumberOfFields(objects);
  const std::size_t held = objects->data == nullptr || fields == 0 ? 0 : objects->nbytes / sizeof(matvar_t*) / fields;
  DINEMO_CHECK(n <= held && n <= static_cast<std::size_t>(std::numeric_limits<int>::max()), source,
               ": record.objects claims ", n, " elements, the file holds ", held);
  std::vector<Pascal3DObject> out;
  out.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const int i = static_cast<int>(k);
    const std::string what = source + ": record.objects(" + std::to_string(k + 1) + ")";
    Pascal3DObject o;
    o.cls = MatString(Field(objects, "class", i), what + ".class");
    if (matvar_t* bb = Field(objects, "bbox", i); bb != nullptr && !IsEmpty(bb)) {
      DINEMO_CHECK(NumElems(bb) == 4, what, ".bbox must have 4 values");
      for (std::size_t j = 0; j < 4; ++j) o.bbox[j] = MatNumber(bb, j, what + ".bbox");
    }
    o.truncated = Flag(objects, "truncated", i, what);
    o.occluded = Flag(objects, "occluded", i, what);
    o.difficult = Flag(objects, "difficult", i, what);
    if (matvar_t* ci = Field(objects, "cad_index", i); ci != nullptr && !IsEmpty(ci))
      o.cad_index = ToInt(MatNumber(ci, 0, what + ".cad_index"), "cad_index", what);
    matvar_t* vp = Field(objects, "viewpoint", i);
    if (vp == nullptr || IsEmpty(vp)) {
      o.has_viewpoint = false;
    } else {
      DINEMO_CHECK(vp->class_type == MAT_C_STRUCT, what, ".viewpoint is not a struct");
      const std::string vw = what + ".viewpoint";
      o.azimuth = Angle(vp, "azimuth", "azimuth_coarse", 0, vw);
      o.elevation = Angle(vp, "elevation", "elevation_coarse", 0, vw);
      o.theta = RequiredNumber(vp, "theta", 0, vw) * kDegToRad;
      o.distance = RequiredNumber(vp, "distance", 0, vw);
      o.focal = RequiredNumber(vp, "focal", 0, vw);
      o.px = RequiredNumber(vp, "px", 0, vw);
      o.py = RequiredNumber(vp, "py", 0, vw);
      o.viewport = RequiredNumber(vp, "viewport", 0, vw);
      for (double v : {o.azimuth, o.elevation, o.theta, o.distance, o.focal, o.px, o.py, o.viewport})
        DINEMO_CHECK(std::isfinite(v), vw, " has a non-finite value");
    }
    out.push_back(std::move(o));
  }
  return out;
}

}  // namespace dinemo::io
