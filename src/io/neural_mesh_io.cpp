// Neural mesh <-> glTF 2.0. The writer builds the JSON and the binary buffer itself (exact
// control of layout, padding and min/max); the reader goes through the shared, sandboxed glTF
// loader. Layout: docs/formats.md, "Neural mesh glTF layout".
#include <algorithm>
#include "dinemo/io/neural_mesh_io.hpp"

#include <cstring>
#include <limits>
#include <optional>

#include "dinemo/io/atomic_file.hpp"
#include "gltf_internal.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kFormatVersion = 1;
constexpr const char* kFeaturePrefix = "_FEATURE_";
constexpr int kFloat = 5126, kUint = 5125, kArrayBuffer = 34962, kElementArrayBuffer = 34963;

// RFC 3986 percent-encoding of a file name for a relative URI.
std::string UriEscape(const std::string& name) {
  std::string out;
  for (unsigned char c : name) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      out += static_cast<char>(c);
    } else {
      static constexpr char kHex[] = "0123456789ABCDEF";
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

// Appends raw bytes to the buffer and a bufferView for them; returns the view index.
int AddView(std::string& bin, json& views, const void* data, std::size_t bytes, int target) {
  const std::size_t offset = bin.size();
  bin.append(static_cast<const char*>(data), bytes);
  json v = {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes}};
  if (target != 0) v["target"] = target;
  views.push_back(v);
  return static_cast<int>(views.size()) - 1;
}

int AddAccessor(json& accessors, int view, int component_type, std::size_t count, const char* type) {
  accessors.push_back({{"bufferView", view}, {"componentType", component_type}, {"count", count}, {"type", type}});
  return static_cast<int>(accessors.size()) - 1;
}

void Pad4(std::string& s, char fill) {
  while (s.size() % 4 != 0) s += fill;
}

struct Encoded {
  json doc;
  std::string bin;
};

// A plain mesh (no features, no dinemo extras) when `features` is false; `colours` (N×3 linear,
// optional) become COLOR_0.
Encoded Encode(const NeuralMesh<float>& nm, bool features = true,
               const TexturedMesh::RowMatrixXf* colours = nullptr) {
  const auto nv = static_cast<std::size_t>(nm.NumVertices());
  const auto nf = static_cast<std::size_t>(nm.mesh.NumFaces());
  const auto dim = features ? static_cast<std::size_t>(nm.FeatureDim()) : std::size_t{0};
  const auto nbg = features ? static_cast<std::size_t>(nm.NumBackground()) : std::size_t{0};
  const std::size_t blocks = (dim + 3) / 4;

  Encoded e;
  json views = json::array(), accessors = json::array();

  // POSITION: N×3 float, row-major in memory already (TriangleMesh is row-major).
  std::vector<float> pos(nm.mesh.vertices.data(), nm.mesh.vertices.data() + nv * 3);
  std::vector<float> lo(3, std::numeric_limits<float>::infinity()), hi(3, -std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < nv; ++i)
    for (std::size_t k = 0; k < 3; ++k) lo[k] = std::min(lo[k], pos[3 * i + k]), hi[k] = std::max(hi[k], pos[3 * i + k]);
  const int pos_acc = AddAccessor(accessors, AddView(e.bin, views, pos.data(), pos.size() * 4, kArrayBuffer),
                                  kFloat, nv, "VEC3");
  accessors[pos_acc]["min"] = json::array({lo[0], lo[1], lo[2]});
  accessors[pos_acc]["max"] = json::array({hi[0], hi[1], hi[2]});

  std::vector<std::uint32_t> idx(nf * 3);
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<std::uint32_t>(nm.mesh.faces.data()[i]);
  const int idx_acc = AddAccessor(accessors, AddView(e.bin, views, idx.data(), idx.size() * 4, kElementArrayBuffer),
                                  kUint, idx.size(), "SCALAR");

  json attributes = {{"POSITION", pos_acc}};
  if (colours != nullptr && colours->rows() > 0) {
    const std::vector<float> rgb(colours->data(), colours->data() + nv * 3);
    attributes["COLOR_0"] =
        AddAccessor(accessors, AddView(e.bin, views, rgb.data(), rgb.size() * 4, kArrayBuffer), kFloat, nv, "VEC3");
  }
  std::vector<float> block(nv * 4);
  for (std::size_t b = 0; b < blocks; ++b) {
    for (std::size_t i = 0; i < nv; ++i)
      for (std::size_t c = 0; c < 4; ++c) {
        const std::size_t k = 4 * b + c;
        block[4 * i + c] = k < dim ? nm.vertex_features(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) : 0.0f;
      }
    const int acc = AddAccessor(accessors, AddView(e.bin, views, block.data(), block.size() * 4, kArrayBuffer),
                                kFloat, nv, "VEC4");
    attributes[kFeaturePrefix + std::to_string(b)] = acc;
  }

  json extras = {{"version", kFormatVersion},
                 {"category", nm.category},
                 {"feature_dim", dim},
                 {"feature_attribute_prefix", kFeaturePrefix},
                 {"num_feature_attributes", blocks},
                 {"background_count", nbg}};
  if (!nm.backbone.empty()) extras["backbone"] = nm.backbone;
  if (nbg > 0) {
    std::vector<float> bg(nbg * dim);
    for (std::size_t r = 0; r < nbg; ++r)
      for (std::size_t k = 0; k < dim; ++k)
        bg[r * dim + k] = nm.background_features(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(k));
    const int acc = AddAccessor(accessors, AddView(e.bin, views, bg.data(), bg.size() * 4, 0), kFloat,
                                bg.size(), "SCALAR");
    extras["background_accessor"] = acc;
  }

  json asset = {{"version", "2.0"}, {"generator", "dinemo::io::SaveNeuralMesh"}};
  json mesh = {{"primitives", json::array({{{"attributes", attributes}, {"indices", idx_acc}, {"mode", 4}}})}};
  if (features) {
    asset["extras"] = {{"dinemo_neural_mesh", {{"mesh", 0}, {"version", kFormatVersion}}}};
    mesh["extras"] = {{"dinemo", extras}};
  } else {
    asset["generator"] = "dinemo::io::WriteGltf";
  }
  e.doc = {
      {"asset", asset},
      {"scene", 0},
      {"scenes", json::array({{{"nodes", json::array({0})}}})},
      {"nodes", json::array({{{"mesh", 0}, {"name", nm.category.empty() ? "neural_mesh" : nm.category}}})},
      {"meshes", json::array({mesh})},
      {"accessors", accessors},
      {"bufferViews", views},
      {"buffers", json::array({{{"byteLength", e.bin.size()}}})},
  };
  return e;
}

std::string Glb(const json& doc, std::string bin) {
  std::string js = doc.dump();
  Pad4(js, ' ');
  Pad4(bin, '\0');
  const auto total = static_cast<std::uint32_t>(12 + 8 + js.size() + 8 + bin.size());
  std::string out;
  auto u32 = [&out](std::uint32_t v) { out.append(reinterpret_cast<const char*>(&v), 4); };
  out += "glTF";
  u32(2);
  u32(total);
  u32(static_cast<std::uint32_t>(js.size()));
  u32(0x4E4F534Au);  // "JSON"
  out += js;
  u32(static_cast<std::uint32_t>(bin.size()));
  u32(0x004E4942u);  // "BIN\0"
  out += bin;
  return out;
}

// Reads "extras": {"dinemo": {...}} values with type checks.
const json& Field(const json& obj, const char* key, const std::string& source) {
  const auto it = obj.find(key);
  DINEMO_CHECK(it != obj.end(), source, ": neural-mesh extras lack '", key, "'");
  return *it;
}
std::size_t SizeField(const json& obj, const char* key, const std::string& source) {
  const json& v = Field(obj, key, source);
  DINEMO_CHECK(v.is_number_unsigned() || (v.is_number_integer() && v.get<std::int64_t>() >= 0), source,
               ": neural-mesh extras '", key, "' must be a non-negative integer");
  return v.get<std::size_t>();
}

void WriteEncoded(const fs::path& path, Encoded e, const NeuralMeshWriteOptions& options);

}  // namespace

void SaveNeuralMesh(const fs::path& path, const NeuralMesh<float>& nm, const NeuralMeshWriteOptions& options) {
  options.Check();
  const std::string source = path.string();
  nm.Check(source);
  DINEMO_CHECK(nm.NumVertices() > 0 && nm.mesh.NumFaces() > 0, source,
               ": a neural mesh needs at least one vertex and one face");
  WriteEncoded(path, Encode(nm), options);
}

void WriteGltf(const fs::path& path, const TriangleMesh<double>& mesh, const NeuralMeshWriteOptions& options) {
  const std::string source = path.string();
  mesh.Check(source);
  DINEMO_CHECK(mesh.NumVertices() > 0 && mesh.NumFaces() > 0, source,
               ": a glTF mesh needs at least one vertex and one face");
  NeuralMesh<float> nm;
  nm.mesh = mesh.Cast<float>();
  WriteEncoded(path, Encode(nm, /*features=*/false), options);
}

void WriteTexturedGltf(const fs::path& path, const TexturedMesh& mesh, const NeuralMeshWriteOptions& options) {
  const std::string source = path.string();
  mesh.Check(source);
  DINEMO_CHECK(mesh.mesh.NumVertices() > 0 && mesh.mesh.NumFaces() > 0, source,
               ": a glTF mesh needs at least one vertex and one face");
  DINEMO_CHECK(mesh.textures.empty() && std::all_of(mesh.materials.begin(), mesh.materials.end(),
                                                    [](const SurfaceMaterial& m) { return m.base_colour.isOnes(); }),
               source, ": WriteTexturedGltf writes vertex colours only, not materials or textures");
  NeuralMesh<float> nm;
  nm.mesh = mesh.mesh.Cast<float>();
  WriteEncoded(path, Encode(nm, /*features=*/false, &mesh.vertex_colours), options);
}

namespace {
void WriteEncoded(const fs::path& path, Encoded e, const NeuralMeshWriteOptions& options) {
  if (detail::LowerExtension(path) != ".gltf") {
    WriteFileAtomic(path, Glb(e.doc, std::move(e.bin)));
    return;
  }
  if (options.embed_buffer) {
    e.doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + detail::Base64Encode(e.bin);
  } else {
    const fs::path bin_path = fs::path(path).replace_extension(".bin");
    e.doc["buffers"][0]["uri"] = UriEscape(bin_path.filename().string());
    WriteFileAtomic(bin_path, e.bin);  // before the .gltf, so a visible .gltf has its data
  }
  WriteFileAtomic(path, e.doc.dump(1) + "\n");
}
}  // namespace

namespace {

// The first mesh that carries extras.dinemo (the writer uses mesh 0); model.meshes.size() if none.
std::size_t NeuralMeshIndex(const detail::LoadedGltf& gltf) {
  const auto meshes = gltf.doc.find("meshes");
  if (meshes == gltf.doc.end() || !meshes->is_array()) return gltf.model.meshes.size();
  for (std::size_t m = 0; m < meshes->size() && m < gltf.model.meshes.size(); ++m) {
    const json& jm = (*meshes)[m];
    if (jm.is_object() && jm.contains("extras") && jm["extras"].is_object() && jm["extras"].contains("dinemo"))
      return m;
  }
  return gltf.model.meshes.size();
}

// The neural mesh of a loaded asset whose mesh `mesh_index` carries extras.dinemo.
NeuralMesh<float> NeuralMeshFromGltf(const detail::LoadedGltf& gltf, std::size_t mesh_index,
                                     const std::string& source) {
  const auto& model = gltf.model;
  const json& ex = gltf.doc["meshes"][mesh_index]["extras"]["dinemo"];
  DINEMO_CHECK(ex.is_object(), source, ": extras.dinemo is not an object");
  const std::size_t version = SizeField(ex, "version", source);
  DINEMO_CHECK(version == kFormatVersion, source, ": neural-mesh format version ", version,
               " is not supported (expected ", kFormatVersion, ")");
  const std::size_t dim = SizeField(ex, "feature_dim", source);
  const std::size_t blocks = SizeField(ex, "num_feature_attributes", source);
  const std::size_t nbg = SizeField(ex, "background_count", source);
  DINEMO_CHECK(dim > 0 && dim <= (1u << 20) && blocks == (dim + 3) / 4, source, ": feature_dim ", dim,
               " and num_feature_attributes ", blocks, " are inconsistent");
  const json& prefix_j = Field(ex, "feature_attribute_prefix", source);
  DINEMO_CHECK(prefix_j.is_string(), source, ": feature_attribute_prefix must be a string");
  const std::string prefix = prefix_j.get<std::string>();

  const auto& mesh = model.meshes[mesh_index];
  DINEMO_CHECK(mesh.primitives.size() == 1, source, ": neural mesh must have exactly one primitive, has ",
               mesh.primitives.size());
  const auto& prim = mesh.primitives[0];
  DINEMO_CHECK(prim.mode == 4, source, ": neural mesh primitive mode must be TRIANGLES (4), got ", prim.mode);
  const auto pos = prim.attributes.find("POSITION");
  DINEMO_CHECK(pos != prim.attributes.end(), source, ": neural mesh primitive has no POSITION");
  const auto xyz = detail::ReadFloatAccessor(model, pos->second, TINYGLTF_TYPE_VEC3, source, "POSITION");
  const std::size_t nv = xyz.size() / 3;
  DINEMO_CHECK(nv > 0 && nv <= static_cast<std::size_t>(INT32_MAX), source, ": bad vertex count ", nv);
  DINEMO_CHECK(prim.indices >= 0, source, ": neural mesh primitive has no indices");
  const auto idx = detail::ReadIndexAccessor(model, prim.indices, source, "indices");
  DINEMO_CHECK(idx.size() % 3 == 0, source, ": ", idx.size(), " indices, not a multiple of 3");

  NeuralMesh<float> nm;
  nm.mesh.vertices.resize(static_cast<Eigen::Index>(nv), 3);
  std::memcpy(nm.mesh.vertices.data(), xyz.data(), xyz.size() * sizeof(float));
  nm.mesh.faces.resize(static_cast<Eigen::Index>(idx.size() / 3), 3);
  for (std::size_t i = 0; i < idx.size(); ++i) {
    DINEMO_CHECK(idx[i] < nv, source, ": index ", i, " = ", idx[i], " is out of range [0, ", nv, ")");
    nm.mesh.faces.data()[i] = static_cast<std::int32_t>(idx[i]);
  }

  nm.vertex_features.resize(static_cast<Eigen::Index>(nv), static_cast<Eigen::Index>(dim));
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::string name = prefix + std::to_string(b);
    const auto it = prim.attributes.find(name);
    DINEMO_CHECK(it != prim.attributes.end(), source, ": missing feature attribute ", name);
    const auto v = detail::ReadFloatAccessor(model, it->second, TINYGLTF_TYPE_VEC4, source, name);
    DINEMO_CHECK(v.size() == nv * 4, source, ": ", name, " has ", v.size() / 4, " elements for ", nv,
                 " vertices");
    for (std::size_t i = 0; i < nv; ++i)
      for (std::size_t c = 0; c < 4 && 4 * b + c < dim; ++c)
        nm.vertex_features(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(4 * b + c)) = v[4 * i + c];
  }

  nm.background_features.resize(static_cast<Eigen::Index>(nbg), static_cast<Eigen::Index>(dim));
  if (nbg > 0) {
    const json& acc_j = Field(ex, "background_accessor", source);
    DINEMO_CHECK(acc_j.is_number_integer(), source, ": background_accessor must be an integer");
    const auto bg = detail::ReadFloatAccessor(model, acc_j.get<int>(), TINYGLTF_TYPE_SCALAR, source,
                                              "background bank");
    DINEMO_CHECK(detail::MulSize(nbg, dim) == bg.size(), source, ": background bank has ", bg.size(),
                 " values, expected ", nbg, " x ", dim);
    for (std::size_t r = 0; r < nbg; ++r)
      for (std::size_t k = 0; k < dim; ++k)
        nm.background_features(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(k)) = bg[r * dim + k];
  }
  const json& cat = Field(ex, "category", source);
  DINEMO_CHECK(cat.is_string(), source, ": category must be a string");
  nm.category = cat.get<std::string>();
  if (const auto bb = ex.find("backbone"); bb != ex.end()) {
    DINEMO_CHECK(bb->is_string(), source, ": neural-mesh extras 'backbone' must be a string");
    nm.backbone = bb->get<std::string>();
  }
  nm.Check(source);
  return nm;
}

}  // namespace

NeuralMesh<float> LoadNeuralMesh(const fs::path& path) {
  const std::string source = path.string();
  const detail::LoadedGltf gltf = detail::LoadGltf(path);
  const std::size_t mesh_index = NeuralMeshIndex(gltf);
  DINEMO_CHECK(mesh_index < gltf.model.meshes.size(), source,
               ": no mesh with extras.dinemo: not a dinemo neural mesh");
  return NeuralMeshFromGltf(gltf, mesh_index, source);
}

MeshFile ReadMeshFile(const fs::path& path) {
  const std::string ext = detail::LowerExtension(path);
  MeshFile out;
  if (ext != ".glb" && ext != ".gltf") {
    out.mesh = ReadMesh(path);
    return out;
  }
  const std::string source = path.string();
  const detail::LoadedGltf gltf = detail::LoadGltf(path);
  const std::size_t mesh_index = NeuralMeshIndex(gltf);
  if (mesh_index == gltf.model.meshes.size()) {
    out.mesh = detail::FlattenGltf(gltf, source);
    return out;
  }
  out.neural_mesh = NeuralMeshFromGltf(gltf, mesh_index, source);
  out.mesh = out.neural_mesh->mesh.Cast<double>();
  return out;
}

}  // namespace dinemo::io
