// glTF 2.0 / GLB reading: URI policy, sandboxed file callbacks, accessor reads, scene flattening.
#include <climits>
#include <cstring>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "gltf_internal.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace detail {
namespace {

constexpr std::size_t kMaxGltfBytes = std::size_t(1) << 31;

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
    const auto bytes = ReadFileBytes(file, kMaxGltfBytes);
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
  std::string decoded;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && HexValue(uri[i + 1]) >= 0 && HexValue(uri[i + 2]) >= 0) {
      decoded += static_cast<char>(HexValue(uri[i + 1]) * 16 + HexValue(uri[i + 2]));
      i += 2;
    } else {
      decoded += uri[i];
    }
  }
  DINEMO_CHECK(decoded.find('\0') == std::string::npos, source, ": ", what,
               " URI contains a NUL character");
  DINEMO_CHECK(decoded[0] != '/' && decoded[0] != '\\', source, ": ", what, " URI '",
               uri.substr(0, 64), "' is an absolute path; only paths relative to the model are allowed");
  DINEMO_CHECK(!(decoded.size() >= 2 && decoded[1] == ':'), source, ": ", what, " URI '",
               uri.substr(0, 64), "' is an absolute path");
  int depth = 0;
  std::size_t start = 0;
  while (start <= decoded.size()) {
    std::size_t end = decoded.find_first_of("/\\", start);
    if (end == std::string::npos) end = decoded.size();
    const std::string_view part(decoded.data() + start, end - start);
    if (part == "..") {
      --depth;
      DINEMO_CHECK(depth >= 0, source, ": ", what, " URI '", uri.substr(0, 64),
                   "' leaves the model folder");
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
  const auto bytes = ReadFileBytes(path, kMaxGltfBytes);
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

struct Flattener {
  const tinygltf::Model& model;
  const std::string& source;
  std::vector<double> vertices;
  std::vector<std::int32_t> faces;
  std::vector<char> on_path;

  void Visit(int node_index, const glm::dmat4& parent, std::size_t depth) {
    DINEMO_CHECK(node_index >= 0 && static_cast<std::size_t>(node_index) < model.nodes.size(), source,
                 ": node index ", node_index, " is out of range (", model.nodes.size(), " nodes)");
    const auto n = static_cast<std::size_t>(node_index);
    DINEMO_CHECK(!on_path[n] && depth <= model.nodes.size(), source, ": node ", n,
                 " is its own ancestor (the node hierarchy must be a tree)");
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
      DINEMO_CHECK(base + nv <= static_cast<std::size_t>(INT32_MAX), source, ": too many vertices");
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
    }
  }
};

}  // namespace

TriangleMesh<double> ReadGltf(const fs::path& path) {
  const std::string source = path.string();
  const detail::LoadedGltf gltf = detail::LoadGltf(path);
  const auto& model = gltf.model;
  DINEMO_CHECK(!model.scenes.empty(), source, ": the asset has no scene");
  const int scene = model.defaultScene >= 0 ? model.defaultScene : 0;
  DINEMO_CHECK(static_cast<std::size_t>(scene) < model.scenes.size(), source, ": default scene ",
               scene, " does not exist (", model.scenes.size(), " scenes)");
  Flattener flat{model, source, {}, {}, std::vector<char>(model.nodes.size(), 0)};
  for (int root : model.scenes[static_cast<std::size_t>(scene)].nodes) flat.Visit(root, glm::dmat4(1.0), 0);

  TriangleMesh<double> mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(flat.vertices.size() / 3), 3);
  std::copy(flat.vertices.begin(), flat.vertices.end(), mesh.vertices.data());
  mesh.faces.resize(static_cast<Eigen::Index>(flat.faces.size() / 3), 3);
  std::copy(flat.faces.begin(), flat.faces.end(), mesh.faces.data());
  mesh.Check(source);
  return mesh;
}

}  // namespace dinemo::io
