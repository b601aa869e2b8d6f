// glTF 2.0 / GLB reading: URI policy, sandboxed file callbacks, accessor reads, scene flattening.
#include <algorithm>
#include <climits>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <optional>
#include <cstring>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/limits.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "gltf_internal.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace detail {
namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// The sandbox the file callbacks enforce: only regular files under `root` are read.
struct Sandbox {
  fs::path root;  // canonical model folder
  std::string source;
  std::string refusal;

  bool Inside(const std::string& file) {
    if (!fs::path(file).is_absolute()) return false;  // tinygltf's "." fallback: never
    std::error_code ec;
    const fs::path canon = fs::weakly_canonical(fs::path(file), ec);
    if (ec) return false;
    const fs::path rel = canon.lexically_relative(root);
    if (rel.empty() || rel.is_absolute() || *rel.begin() == "..") {
      refusal = source + ": refusing to read " + file + ": it is outside the model folder " +
                root.string();
      return false;
    }
    return true;
  }
};

bool SandboxFileExists(const std::string& file, void* user) {
  auto* sb = static_cast<Sandbox*>(user);
  std::error_code ec;
  return sb->Inside(file) && fs::is_regular_file(file, ec);
}
std::string SandboxExpand(const std::string& file, void*) { return file; }  // no ~ or $VAR
bool SandboxRead(std::vector<unsigned char>* out, std::string* err, const std::string& file,
                 void* user) {
  auto* sb = static_cast<Sandbox*>(user);
  if (!sb->Inside(file)) {
    if (err) *err += "outside the model folder";
    return false;
  }
  try {
    const auto bytes = ReadFileBytes(file, CurrentInputLimits().gltf_bytes);
    out->resize(bytes.size());
    if (!bytes.empty()) std::memcpy(out->data(), bytes.data(), bytes.size());
    return true;
  } catch (const std::exception& e) {
    if (err) *err += e.what();
    return false;
  }
}
bool SandboxWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "dinemo's glTF reader never writes";
  return false;
}
// Textures are not needed for geometry: accept the bytes without decoding them.
bool SkipImage(tinygltf::Image*, const int, std::string*, std::string*, int, int,
               const unsigned char*, int, void*) {
  return true;
}

}  // namespace

std::string PercentDecode(const std::string& uri) {
  std::string decoded;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && HexValue(uri[i + 1]) >= 0 && HexValue(uri[i + 2]) >= 0) {
      decoded += static_cast<char>(HexValue(uri[i + 1]) * 16 + HexValue(uri[i + 2]));
      i += 2;
    } else {
      decoded += uri[i];
    }
  }
  return decoded;
}

namespace {

std::uint32_t ReadU32(const std::vector<std::byte>& b, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

std::size_t ComponentSize(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    case TINYGLTF_COMPONENT_TYPE_DOUBLE: return 8;
    default: return 0;
  }
}

std::size_t NumComponents(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

const char* TypeName(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return "SCALAR";
    case TINYGLTF_TYPE_VEC2: return "VEC2";
    case TINYGLTF_TYPE_VEC3: return "VEC3";
    case TINYGLTF_TYPE_VEC4: return "VEC4";
    default: return "other";
  }
}

}  // namespace
const char* ModeName(int mode);
const char* ModeName(int mode) {
  switch (mode) {
    case TINYGLTF_MODE_POINTS: return "POINTS";
    case TINYGLTF_MODE_LINE: return "LINES";
    case TINYGLTF_MODE_LINE_LOOP: return "LINE_LOOP";
    case 3: return "LINE_STRIP";
    case TINYGLTF_MODE_TRIANGLE_STRIP: return "TRIANGLE_STRIP";
    case TINYGLTF_MODE_TRIANGLE_FAN: return "TRIANGLE_FAN";
    default: return "unknown";
  }
}
namespace {

// The JSON part of a .gltf (whole file) or .glb (first chunk), for the URI pre-check.
nlohmann::json ParseGltfJson(const std::vector<std::byte>& bytes, bool binary,
                             const std::string& source) {
  const char* begin = reinterpret_cast<const char*>(bytes.data());
  std::size_t size = bytes.size();
  if (binary) {
    DINEMO_CHECK(bytes.size() >= 20, source, ": too short for a GLB header (", bytes.size(),
                 " bytes)");
    DINEMO_CHECK(std::memcmp(bytes.data(), "glTF", 4) == 0, source,
                 ": not a GLB file (bad magic)");
    DINEMO_CHECK(ReadU32(bytes, 4) == 2, source, ": GLB version ", ReadU32(bytes, 4),
                 " is not 2");
    DINEMO_CHECK(ReadU32(bytes, 8) <= bytes.size(), source, ": GLB header declares ",
                 ReadU32(bytes, 8), " bytes but the file has ", bytes.size(), " (truncated)");
    const std::uint32_t json_len = ReadU32(bytes, 12);
    DINEMO_CHECK(ReadU32(bytes, 16) == 0x4E4F534Au, source, ": first GLB chunk is not JSON");
    DINEMO_CHECK(json_len <= bytes.size() - 20, source, ": GLB JSON chunk of ", json_len,
                 " bytes runs past the end of the file");
    begin += 20;
    size = json_len;
  }
  nlohmann::json doc = nlohmann::json::parse(begin, begin + size, nullptr, /*allow_exceptions=*/false);
  DINEMO_CHECK(!doc.is_discarded(), source, ": the glTF JSON is not valid JSON");
  DINEMO_CHECK(doc.is_object(), source, ": the glTF JSON is not an object");
  return doc;
}

void CheckUris(const nlohmann::json& doc, const std::string& source) {
  for (const char* key : {"buffers", "images"}) {
    const auto it = doc.find(key);
    if (it == doc.end() || !it->is_array()) continue;
    for (std::size_t i = 0; i < it->size(); ++i) {
      const auto& entry = (*it)[i];
      if (!entry.is_object()) continue;
      const auto uri = entry.find("uri");
      if (uri == entry.end()) continue;
      DINEMO_CHECK(uri->is_string(), source, ": ", key, "[", i, "].uri is not a string");
      CheckGltfUri(uri->get<std::string>(), source, std::string(key) + "[" + std::to_string(i) + "]");
    }
  }
}

}  // namespace

void CheckGltfUri(const std::string& uri, const std::string& source, const std::string& what) {
  if (uri.rfind("data:", 0) == 0) return;
  DINEMO_CHECK(!uri.empty(), source, ": ", what, " has an empty URI");
  // RFC 3986 scheme: ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":" (also catches "C:").
  if (std::isalpha(static_cast<unsigned char>(uri[0]))) {
    std::size_t i = 1;
    while (i < uri.size() && (std::isalnum(static_cast<unsigned char>(uri[i])) || uri[i] == '+' ||
                              uri[i] == '-' || uri[i] == '.'))
      ++i;
    DINEMO_CHECK(i >= uri.size() || uri[i] != ':', source, ": ", what, " URI '", uri.substr(0, 64),
                 "' has a scheme; only relative paths and data: URIs are allowed");
  }
  CheckRelativeModelPath(PercentDecode(uri), source, what + " URI");
}

void CheckRelativeModelPath(const std::string& decoded, const std::string& source, const std::string& what) {
  DINEMO_CHECK(!decoded.empty(), source, ": ", what, " is empty");
  const std::string shown = decoded.substr(0, 64);
  DINEMO_CHECK(decoded.find('\0') == std::string::npos, source, ": ", what, " contains a NUL character");
  DINEMO_CHECK(decoded[0] != '/' && decoded[0] != '\\', source, ": ", what, " '", shown,
               "' is an absolute path; only paths relative to the model are allowed");
  DINEMO_CHECK(!(decoded.size() >= 2 && decoded[1] == ':'), source, ": ", what, " '", shown,
               "' is an absolute path");
  int depth = 0;
  std::size_t start = 0;
  while (start <= decoded.size()) {
    std::size_t end = decoded.find_first_of("/\\", start);
    if (end == std::string::npos) end = decoded.size();
    const std::string_view part(decoded.data() + start, end - start);
    if (part == "..") {
      --depth;
      DINEMO_CHECK(depth >= 0, source, ": ", what, " '", shown, "' leaves the model folder");
    } else if (!part.empty() && part != ".") {
      ++depth;
    }
    start = end + 1;
  }
}

LoadedGltf LoadGltf(const fs::path& path) {
  const std::string source = path.string();
  const std::string ext = LowerExtension(path);
  DINEMO_CHECK(ext == ".gltf" || ext == ".glb", source, ": expected a .gltf or .glb file");
  const auto bytes = ReadFileBytes(path, CurrentInputLimits().gltf_bytes);
  // A .gltf that starts with the GLB magic is read as GLB (and vice versa is refused clearly).
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  DINEMO_CHECK(binary || ext == ".gltf", source, ": not a GLB file (bad magic)");

  LoadedGltf out;
  out.doc = ParseGltfJson(bytes, binary, source);
  CheckUris(out.doc, source);

  std::error_code ec;
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  Sandbox sandbox{fs::canonical(folder, ec), source, {}};
  DINEMO_CHECK(!ec, source, ": cannot resolve the model folder: ", ec.message());

  tinygltf::TinyGLTF loader;
  loader.SetFsCallbacks({&SandboxFileExists, &SandboxExpand, &SandboxRead, &SandboxWrite, &sandbox});
  loader.SetImageLoader(&SkipImage, nullptr);
  std::string err, warn;
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const auto size = static_cast<unsigned int>(bytes.size());
  const bool ok =
      binary ? loader.LoadBinaryFromMemory(&out.model, &err, &warn, data, size, sandbox.root.string())
             : loader.LoadASCIIFromString(&out.model, &err, &warn, reinterpret_cast<const char*>(data),
                                          size, sandbox.root.string());
  DINEMO_CHECK(sandbox.refusal.empty(), sandbox.refusal);
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    // tinygltf quotes a data: URI it cannot decode whole, which can be megabytes on one line.
    constexpr std::size_t kMaxMessage = 300;
    if (err.size() > kMaxMessage)
      err = err.substr(0, kMaxMessage) + "... (" + std::to_string(err.size() - kMaxMessage) + " more characters)";
    Fail(source, ": cannot load glTF: ", err.empty() ? std::string("unknown error") : err);
  }
  return out;
}

AccessorData ResolveAccessor(const tinygltf::Model& model, int index, int expected_type,
                             const std::string& source, const std::string& what) {
  DINEMO_CHECK(index >= 0 && static_cast<std::size_t>(index) < model.accessors.size(), source, ": ",
               what, " refers to accessor ", index, " of ", model.accessors.size());
  const auto& acc = model.accessors[static_cast<std::size_t>(index)];
  const std::string name = what + " (accessor " + std::to_string(index) + ")";
  DINEMO_CHECK(!acc.sparse.isSparse, source, ": ", name, " is sparse, which is not supported");
  DINEMO_CHECK(acc.type == expected_type, source, ": ", name, " has type ", TypeName(acc.type),
               ", expected ", TypeName(expected_type));
  DINEMO_CHECK(acc.bufferView >= 0 && static_cast<std::size_t>(acc.bufferView) < model.bufferViews.size(),
               source, ": ", name, " has no valid bufferView (", acc.bufferView, ")");
  const auto& bv = model.bufferViews[static_cast<std::size_t>(acc.bufferView)];
  DINEMO_CHECK(bv.buffer >= 0 && static_cast<std::size_t>(bv.buffer) < model.buffers.size(), source,
               ": ", name, ": bufferView ", acc.bufferView, " refers to buffer ", bv.buffer, " of ",
               model.buffers.size());
  const auto& buf = model.buffers[static_cast<std::size_t>(bv.buffer)];
  const std::size_t csize = ComponentSize(acc.componentType);
  const std::size_t ncomp = NumComponents(acc.type);
  DINEMO_CHECK(csize > 0 && ncomp > 0, source, ": ", name, " has an invalid component type ",
               acc.componentType);
  const std::size_t elem = csize * ncomp;
  const std::size_t stride = bv.byteStride > 0 ? bv.byteStride : elem;
  DINEMO_CHECK(stride >= elem, source, ": ", name, ": byteStride ", stride, " < element size ", elem);
  DINEMO_CHECK(bv.byteOffset <= buf.data.size() && bv.byteLength <= buf.data.size() - bv.byteOffset,
               source, ": ", name, ": bufferView ", acc.bufferView, " (offset ", bv.byteOffset,
               ", length ", bv.byteLength, ") runs past buffer ", bv.buffer, " (", buf.data.size(),
               " bytes)");
  AccessorData d;
  d.count = acc.count;
  d.stride = stride;
  d.num_components = ncomp;
  d.component_type = acc.componentType;
  if (d.count > 0) {
    const auto span = MulSize(d.count - 1, stride);
    DINEMO_CHECK(span && acc.byteOffset <= bv.byteLength && *span <= bv.byteLength - acc.byteOffset &&
                     elem <= bv.byteLength - acc.byteOffset - *span,
                 source, ": ", name, ": ", d.count, " elements at offset ", acc.byteOffset,
                 " run past bufferView ", acc.bufferView, " (", bv.byteLength, " bytes)");
  }
  d.base = buf.data.data() + bv.byteOffset + acc.byteOffset;
  return d;
}

std::vector<float> ReadFloatAccessor(const tinygltf::Model& model, int index, int expected_type,
                                     const std::string& source, const std::string& what) {
  const AccessorData d = ResolveAccessor(model, index, expected_type, source, what);
  DINEMO_CHECK(d.component_type == TINYGLTF_COMPONENT_TYPE_FLOAT, source, ": ", what,
               " (accessor ", index, ") must have FLOAT components, got component type ",
               d.component_type);
  std::vector<float> out(d.count * d.num_components);
  for (std::size_t i = 0; i < d.count; ++i)
    std::memcpy(out.data() + i * d.num_components, d.base + i * d.stride, 4 * d.num_components);
  return out;
}

std::vector<std::uint32_t> ReadIndexAccessor(const tinygltf::Model& model, int index,
                                             const std::string& source, const std::string& what) {
  const AccessorData d = ResolveAccessor(model, index, TINYGLTF_TYPE_SCALAR, source, what);
  std::vector<std::uint32_t> out(d.count);
  for (std::size_t i = 0; i < d.count; ++i) {
    const unsigned char* p = d.base + i * d.stride;
    switch (d.component_type) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out[i] = p[0]; break;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t v;
        std::memcpy(&v, p, 2);
        out[i] = v;
        break;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: std::memcpy(&out[i], p, 4); break;
      default:
        Fail(source, ": ", what, " (accessor ", index, ") must be UNSIGNED_BYTE/SHORT/INT, got ",
             d.component_type);
    }
  }
  return out;
}

}  // namespace detail

namespace {

glm::dmat4 LocalTransform(const tinygltf::Node& node, const std::string& source, std::size_t n) {
  if (!node.matrix.empty()) {
    DINEMO_CHECK(node.matrix.size() == 16, source, ": node ", n, " matrix has ", node.matrix.size(),
                 " values, expected 16");
    return glm::make_mat4(node.matrix.data());  // both column-major
  }
  glm::dmat4 t(1.0), r(1.0), s(1.0);
  if (!node.translation.empty()) {
    DINEMO_CHECK(node.translation.size() == 3, source, ": node ", n, " translation needs 3 values");
    t = glm::translate(glm::dmat4(1.0), glm::dvec3(node.translation[0], node.translation[1],
                                                   node.translation[2]));
  }
  if (!node.rotation.empty()) {
    DINEMO_CHECK(node.rotation.size() == 4, source, ": node ", n, " rotation needs 4 values");
    // glTF stores (x, y, z, w); glm's constructor takes (w, x, y, z).
    const glm::dquat q(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);
    r = glm::mat4_cast(q);
  }
  if (!node.scale.empty()) {
    DINEMO_CHECK(node.scale.size() == 3, source, ": node ", n, " scale needs 3 values");
    s = glm::scale(glm::dmat4(1.0), glm::dvec3(node.scale[0], node.scale[1], node.scale[2]));
  }
  return t * r * s;
}

// Limits of a flattened scene (docs/formats.md): the hierarchy's depth bounds the flattener's
// recursion, so it is fixed; node instances and vertices are InputLimits.
constexpr std::size_t kMaxGltfNodeDepth = 256;

struct Flattener {
  Flattener(const tinygltf::Model& m, const std::string& s) : model(m), source(s), on_path(m.nodes.size(), 0) {}

  const tinygltf::Model& model;
  const std::string& source;
  std::vector<double> vertices;
  std::vector<std::int32_t> faces;
  std::vector<char> on_path;
  std::size_t visits = 0;
  const InputLimits limits = CurrentInputLimits();
  // Appearance (ReadTexturedGltf only): per vertex linear RGB, per face material, per corner UV.
  bool appearance = false;
  std::vector<float> colours;
  bool any_colour = false;
  std::vector<std::int32_t> face_material;
  std::vector<float> corner_uv;
  bool any_uv = false;

  void Visit(int node_index, const glm::dmat4& parent, std::size_t depth) {
    DINEMO_CHECK(node_index >= 0 && static_cast<std::size_t>(node_index) < model.nodes.size(), source,
                 ": node index ", node_index, " is out of range (", model.nodes.size(), " nodes)");
    const auto n = static_cast<std::size_t>(node_index);
    DINEMO_CHECK(!on_path[n] && depth <= model.nodes.size(), source, ": node ", n,
                 " is its own ancestor (the node hierarchy must be a tree)");
    // Bounded before any work: a deep chain would exhaust the stack, and nodes that share children
    // instance them once per path (2^depth for a doubling chain).
    DINEMO_CHECK(depth < kMaxGltfNodeDepth, source, ": the node hierarchy is deeper than ", kMaxGltfNodeDepth,
                 " levels (at node ", n, ")");
    DINEMO_CHECK(++visits <= limits.gltf_node_instances, source, ": the scene instances more nodes than the limit ",
                 "gltf_node_instances = ", limits.gltf_node_instances,
                 " (nodes sharing children are instanced once per path)");
    on_path[n] = 1;
    const auto& node = model.nodes[n];
    const glm::dmat4 world = parent * LocalTransform(node, source, n);
    if (node.mesh >= 0) AddMesh(node.mesh, world, n);
    for (int child : node.children) Visit(child, world, depth + 1);
    on_path[n] = 0;
  }

  void AddMesh(int mesh_index, const glm::dmat4& world, std::size_t node) {
    DINEMO_CHECK(static_cast<std::size_t>(mesh_index) < model.meshes.size(), source, ": node ", node,
                 " refers to mesh ", mesh_index, " of ", model.meshes.size());
    const auto& mesh = model.meshes[static_cast<std::size_t>(mesh_index)];
    for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
      const auto& prim = mesh.primitives[p];
      const std::string what = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(p);
      DINEMO_CHECK(prim.mode == TINYGLTF_MODE_TRIANGLES, source, ": ", what, " has mode ",
                   detail::ModeName(prim.mode), " (", prim.mode, "); only TRIANGLES (4) is supported");
      const auto pos = prim.attributes.find("POSITION");
      DINEMO_CHECK(pos != prim.attributes.end(), source, ": ", what, " has no POSITION attribute");
      const auto xyz =
          detail::ReadFloatAccessor(model, pos->second, TINYGLTF_TYPE_VEC3, source, what + " POSITION");
      const std::size_t nv = xyz.size() / 3;
      const std::size_t base = vertices.size() / 3;
      DINEMO_CHECK(base + nv <= limits.gltf_vertices, source, ": ", what, " brings the scene to ", base + nv,
                   " vertices, more than the limit gltf_vertices = ", limits.gltf_vertices);
      for (std::size_t i = 0; i < nv; ++i) {
        const glm::dvec4 w = world * glm::dvec4(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2], 1.0);
        vertices.insert(vertices.end(), {w.x, w.y, w.z});
      }
      std::vector<std::uint32_t> idx;
      if (prim.indices >= 0) {
        idx = detail::ReadIndexAccessor(model, prim.indices, source, what + " indices");
      } else {
        idx.resize(nv);
        for (std::size_t i = 0; i < nv; ++i) idx[i] = static_cast<std::uint32_t>(i);
      }
      DINEMO_CHECK(idx.size() % 3 == 0, source, ": ", what, " has ", idx.size(),
                   " indices, not a multiple of 3");
      for (std::size_t i = 0; i < idx.size(); ++i) {
        DINEMO_CHECK(idx[i] < nv, source, ": ", what, " index ", i, " = ", idx[i],
                     " is out of range [0, ", nv, ")");
        faces.push_back(static_cast<std::int32_t>(base + idx[i]));
      }
      if (appearance) AddAppearance(prim, what, nv, idx);
    }
  }

  // COLOR_0 (VEC3/VEC4; FLOAT, or normalised UNSIGNED_BYTE/SHORT), TEXCOORD_0 (VEC2, same
  // component rules) and the material of one primitive. A primitive without colours gets white,
  // one without texture coordinates (0, 0); a primitive without a material gets glTF's default
  // material, which Read appends after the asset's own.
  void AddAppearance(const tinygltf::Primitive& prim, const std::string& what, std::size_t nv,
                     const std::vector<std::uint32_t>& idx) {
    const auto col = prim.attributes.find("COLOR_0");
    if (col != prim.attributes.end()) {
      const auto c = ReadNormalised(col->second, what + " COLOR_0", {3, 4}, nv);
      const std::size_t k = c.size() / nv;
      for (std::size_t i = 0; i < nv; ++i) colours.insert(colours.end(), {c[k * i], c[k * i + 1], c[k * i + 2]});
      any_colour = true;
    } else {
      colours.insert(colours.end(), 3 * nv, 1.0f);
    }
    const int material = prim.material >= 0 ? prim.material : static_cast<int>(model.materials.size());
    DINEMO_CHECK(static_cast<std::size_t>(material) <= model.materials.size(), source, ": ", what,
                 " refers to material ", material, " of ", model.materials.size());
    face_material.insert(face_material.end(), idx.size() / 3, material);
    const auto tc = prim.attributes.find("TEXCOORD_0");
    if (tc != prim.attributes.end()) {
      const auto uv = ReadNormalised(tc->second, what + " TEXCOORD_0", {2}, nv);
      for (const std::uint32_t i : idx) corner_uv.insert(corner_uv.end(), {uv[2 * i], uv[2 * i + 1]});
      any_uv = true;
    } else {
      corner_uv.insert(corner_uv.end(), 2 * idx.size(), 0.0f);
    }
  }

  std::vector<float> ReadNormalised(int index, const std::string& what, std::initializer_list<std::size_t> sizes,
                                    std::size_t count) {
    DINEMO_CHECK(index >= 0 && static_cast<std::size_t>(index) < model.accessors.size(), source, ": ", what,
                 " refers to accessor ", index, " of ", model.accessors.size());
    const int type = model.accessors[static_cast<std::size_t>(index)].type;
    const detail::AccessorData d = detail::ResolveAccessor(model, index, type, source, what);
    DINEMO_CHECK(std::find(sizes.begin(), sizes.end(), d.num_components) != sizes.end(), source, ": ", what,
                 " (accessor ", index, ") has ", d.num_components, " components per element");
    DINEMO_CHECK(d.count == count, source, ": ", what, " (accessor ", index, ") has ", d.count,
                 " elements for ", count, " vertices");
    std::vector<float> out(d.count * d.num_components);
    for (std::size_t i = 0; i < d.count; ++i) {
      const unsigned char* p = d.base + i * d.stride;
      for (std::size_t k = 0; k < d.num_components; ++k) {
        float v = 0;
        switch (d.component_type) {
          case TINYGLTF_COMPONENT_TYPE_FLOAT: std::memcpy(&v, p + 4 * k, 4); break;
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: v = p[k] / 255.0f; break;
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            std::uint16_t u;
            std::memcpy(&u, p + 2 * k, 2);
            v = u / 65535.0f;
            break;
          }
          default:
            Fail(source, ": ", what, " (accessor ", index, ") must have FLOAT or normalised UNSIGNED_BYTE/SHORT ",
                 "components, got component type ", d.component_type);
        }
        DINEMO_CHECK(std::isfinite(v), source, ": ", what, " element ", i, " is not finite");
        out[i * d.num_components + k] = v;
      }
    }
    return out;
  }
};

/// Node instances and vertices the scene's node graph would produce, counted before anything is
/// instanced: per node once (memoised), saturating, so a DAG whose shared children multiply per
/// path is measured in O(nodes) and refused before 2^depth instances are built. Malformed
/// graphs (bad indices, cycles, depth) are left to Flattener::Visit, which names them.
class SceneCounter {
 public:
  explicit SceneCounter(const tinygltf::Model& m) : model_(m), memo_(m.nodes.size()), on_path_(m.nodes.size(), 0) {}

  struct Count {
    std::size_t instances = 0, vertices = 0;
  };

  Count Node(int node_index, std::size_t depth) {
    if (node_index < 0 || static_cast<std::size_t>(node_index) >= model_.nodes.size() || depth >= kMaxGltfNodeDepth)
      return {};
    const auto n = static_cast<std::size_t>(node_index);
    if (on_path_[n]) return {};
    if (memo_[n]) return *memo_[n];
    on_path_[n] = 1;
    Count c{1, MeshVertices(model_.nodes[n].mesh)};
    for (const int child : model_.nodes[n].children) {
      const Count k = Node(child, depth + 1);
      c.instances = Add(c.instances, k.instances);
      c.vertices = Add(c.vertices, k.vertices);
    }
    on_path_[n] = 0;
    memo_[n] = c;
    return c;
  }

  static std::size_t Add(std::size_t a, std::size_t b) { return a > kCap - b ? kCap : a + b; }

 private:
  static constexpr std::size_t kCap = std::numeric_limits<std::size_t>::max() / 2;

  std::size_t MeshVertices(int mesh_index) const {
    if (mesh_index < 0 || static_cast<std::size_t>(mesh_index) >= model_.meshes.size()) return 0;
    std::size_t v = 0;
    for (const auto& prim : model_.meshes[static_cast<std::size_t>(mesh_index)].primitives) {
      const auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end() || pos->second < 0 ||
          static_cast<std::size_t>(pos->second) >= model_.accessors.size())
        continue;
      v = Add(v, model_.accessors[static_cast<std::size_t>(pos->second)].count);
    }
    return v;
  }

  const tinygltf::Model& model_;
  std::vector<std::optional<Count>> memo_;
  std::vector<char> on_path_;
};

// Visits the default scene (scene 0 if none is marked) into `flat`.
void FlattenScene(Flattener& flat) {
  const auto& model = flat.model;
  DINEMO_CHECK(!model.scenes.empty(), flat.source, ": the asset has no scene");
  const int scene = model.defaultScene >= 0 ? model.defaultScene : 0;
  DINEMO_CHECK(static_cast<std::size_t>(scene) < model.scenes.size(), flat.source, ": default scene ",
               scene, " does not exist (", model.scenes.size(), " scenes)");
  const auto& roots = model.scenes[static_cast<std::size_t>(scene)].nodes;
  SceneCounter counter(model);
  SceneCounter::Count total;
  for (const int root : roots) {
    const auto c = counter.Node(root, 0);
    total.instances = SceneCounter::Add(total.instances, c.instances);
    total.vertices = SceneCounter::Add(total.vertices, c.vertices);
  }
  DINEMO_CHECK(total.instances <= flat.limits.gltf_node_instances, flat.source, ": the scene instances ",
               total.instances, " nodes, more than the limit gltf_node_instances = ", flat.limits.gltf_node_instances,
               " (nodes sharing children are instanced once per path)");
  DINEMO_CHECK(total.vertices <= flat.limits.gltf_vertices, flat.source, ": the scene has ", total.vertices,
               " vertices once its nodes are instanced, more than the limit gltf_vertices = ",
               flat.limits.gltf_vertices);
  for (int root : roots) flat.Visit(root, glm::dmat4(1.0), 0);
}

TriangleMesh<double> ToMesh(const Flattener& flat) {
  TriangleMesh<double> mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(flat.vertices.size() / 3), 3);
  std::copy(flat.vertices.begin(), flat.vertices.end(), mesh.vertices.data());
  mesh.faces.resize(static_cast<Eigen::Index>(flat.faces.size() / 3), 3);
  std::copy(flat.faces.begin(), flat.faces.end(), mesh.faces.data());
  return mesh;
}

// The encoded bytes of image `i`: a bufferView, a data: URI or a file beside the model (its URI
// passed CheckGltfUri when the asset was loaded).
std::vector<std::byte> ImageBytes(const tinygltf::Model& model, std::size_t i, const fs::path& folder,
                                  const std::string& source) {
  const auto& image = model.images[i];
  const std::string what = source + " image " + std::to_string(i);
  if (image.bufferView >= 0) {
    DINEMO_CHECK(static_cast<std::size_t>(image.bufferView) < model.bufferViews.size(), what, ": bufferView ",
                 image.bufferView, " of ", model.bufferViews.size());
    const auto& bv = model.bufferViews[static_cast<std::size_t>(image.bufferView)];
    DINEMO_CHECK(bv.buffer >= 0 && static_cast<std::size_t>(bv.buffer) < model.buffers.size(), what,
                 ": bufferView refers to buffer ", bv.buffer);
    const auto& buf = model.buffers[static_cast<std::size_t>(bv.buffer)].data;
    DINEMO_CHECK(bv.byteOffset <= buf.size() && bv.byteLength <= buf.size() - bv.byteOffset, what,
                 ": bufferView runs past its buffer");
    const auto* p = reinterpret_cast<const std::byte*>(buf.data() + bv.byteOffset);
    return {p, p + bv.byteLength};
  }
  DINEMO_CHECK(!image.uri.empty(), what, " has neither a bufferView nor a URI");
  if (tinygltf::IsDataURI(image.uri)) {
    std::vector<unsigned char> data;
    std::string mime;
    DINEMO_CHECK(tinygltf::DecodeDataURI(&data, mime, image.uri, 0, false), what, ": cannot decode its data: URI");
    const auto* p = reinterpret_cast<const std::byte*>(data.data());
    return {p, p + data.size()};
  }
  const fs::path file = folder / fs::path(detail::PercentDecode(image.uri));
  std::error_code ec;  // a name from the file: too long a name is an error code, not an exception
  DINEMO_CHECK(fs::is_regular_file(file, ec), what, ": texture file ", file.string(), " does not exist",
               ec ? " (" + ec.message() + ")" : std::string());
  return ReadFileBytes(file, CurrentInputLimits().gltf_bytes);
}

}  // namespace

TriangleMesh<double> detail::FlattenGltf(const LoadedGltf& gltf, const std::string& source) {
  Flattener flat(gltf.model, source);
  FlattenScene(flat);
  TriangleMesh<double> mesh = ToMesh(flat);
  mesh.Check(source);
  return mesh;
}

TriangleMesh<double> ReadGltf(const fs::path& path) {
  const std::string source = path.string();
  return detail::FlattenGltf(detail::LoadGltf(path), source);
}

TexturedMesh ReadTexturedGltf(const fs::path& path) {
  const std::string source = path.string();
  const detail::LoadedGltf gltf = detail::LoadGltf(path);
  const auto& model = gltf.model;
  Flattener flat(model, source);
  flat.appearance = true;
  FlattenScene(flat);
  TexturedMesh out;
  out.mesh = ToMesh(flat);
  out.mesh.Check(source);
  const auto nv = static_cast<Eigen::Index>(flat.vertices.size() / 3);
  if (flat.any_colour) {
    out.vertex_colours.resize(nv, 3);
    std::copy(flat.colours.begin(), flat.colours.end(), out.vertex_colours.data());
  }
  // Materials: the asset's, then glTF's default (white, untextured) for primitives without one.
  std::vector<int> texture_of_image(model.images.size(), -1);
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  for (std::size_t m = 0; m < model.materials.size(); ++m) {
    const auto& pbr = model.materials[m].pbrMetallicRoughness;
    const std::string what = source + " material " + std::to_string(m);
    SurfaceMaterial mat;
    DINEMO_CHECK(pbr.baseColorFactor.size() == 4, what, ": baseColorFactor needs 4 values");
    mat.base_colour = Eigen::Vector3d(pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2]).cast<float>();
    if (pbr.baseColorTexture.index >= 0) {
      const auto t = static_cast<std::size_t>(pbr.baseColorTexture.index);
      DINEMO_CHECK(t < model.textures.size(), what, ": baseColorTexture ", t, " of ", model.textures.size());
      DINEMO_CHECK(pbr.baseColorTexture.texCoord == 0, what, ": baseColorTexture uses TEXCOORD_",
                   pbr.baseColorTexture.texCoord, "; only TEXCOORD_0 is supported");
      const int img = model.textures[t].source;
      DINEMO_CHECK(img >= 0 && static_cast<std::size_t>(img) < model.images.size(), what, ": texture ", t,
                   " has no image source (", img, ")");
      auto& slot = texture_of_image[static_cast<std::size_t>(img)];
      if (slot < 0) {
        const Image decoded =
            DecodeImage(ImageBytes(model, static_cast<std::size_t>(img), folder, source), 3,
                        source + " image " + std::to_string(img));
        slot = static_cast<int>(out.textures.size());
        out.textures.push_back({decoded.width, decoded.height, decoded.pixels});
      }
      mat.texture = slot;
    }
    out.materials.push_back(mat);
  }
  out.materials.push_back(SurfaceMaterial{});
  out.face_material = std::move(flat.face_material);
  if (flat.any_uv) {
    out.corner_uv.resize(static_cast<Eigen::Index>(flat.corner_uv.size() / 2), 2);
    std::copy(flat.corner_uv.begin(), flat.corner_uv.end(), out.corner_uv.data());
  }
  for (auto& mat : out.materials)
    DINEMO_CHECK(mat.texture < 0 || flat.any_uv, source, ": a material has a texture but no primitive has TEXCOORD_0");
  out.Check(source);
  return out;
}

}  // namespace dinemo::io
