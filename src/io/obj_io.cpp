// Wavefront OBJ via tinyobjloader (implementation in third_party_tinyobj.cpp, double precision).
#define TINYOBJLOADER_USE_DOUBLE
#include <tiny_obj_loader.h>

#include <climits>
#include <cmath>
#include <string_view>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace {
// tinyobjloader drops a face of fewer than three corners and wraps an index beyond int into
// another vertex; check the "f" lines' corner counts and vertex indices (1-based, or negative
// from the last of the `vertices_so_far` declared above the line; 0 is not an index) so such
// files are refused with the line number.
void CheckFaceLine(std::string_view line, const std::string& source, int line_no, long long vertices_so_far) {
  int corners = 0;
  while (true) {
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t' || line.front() == '\r')) line.remove_prefix(1);
    if (line.empty() || line.front() == '#') break;
    std::size_t j = 0;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    const std::string_view corner = line.substr(0, j);
    const std::string_view index = corner.substr(0, corner.find('/'));
    std::size_t k = index.starts_with('-') ? 1 : 0;
    long long value = 0;
    bool ok = k < index.size() && index.size() - k <= 10;
    for (; ok && k < index.size(); ++k) {
      ok = index[k] >= '0' && index[k] <= '9';
      value = 10 * value + (index[k] - '0');
    }
    ok = ok && value >= 1 && value <= INT_MAX;
    DINEMO_CHECK(ok, source, ":", line_no, ": face corner '", std::string(corner.substr(0, 32)),
                 "' has no vertex index in 1..", INT_MAX, " (or -1..-", INT_MAX, ")");
    DINEMO_CHECK(!index.starts_with('-') || value <= vertices_so_far, source, ":", line_no, ": face corner '",
                 std::string(corner.substr(0, 32)), "' counts back ", value, " vertices, but ", vertices_so_far,
                 " are declared above this line");
    ++corners;
    line.remove_prefix(j);
  }
  DINEMO_CHECK(corners >= 3, source, ":", line_no, ": a face needs at least 3 corners, this one has ", corners);
}

// tinyobjloader turns unparsable coordinates ("nan", "1e999", "x") into numbers silently; check
// the "v" lines first so such files are refused with the line number. Face lines: CheckFaceLine.
void CheckVertexLines(std::string_view text, const std::string& source) {
  std::size_t pos = 0;
  int line_no = 0;
  long long vertices = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    if (line.size() >= 2 && line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      CheckFaceLine(line.substr(2), source, line_no, vertices);
      continue;
    }
    if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
    ++vertices;
    line.remove_prefix(2);
    for (int k = 0; k < 3; ++k) {
      while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
      std::size_t j = 0;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
      const auto v = detail::ParseDouble(line.substr(0, j));
      DINEMO_CHECK(v.has_value(), source, ":", line_no, ": vertex coordinate ", k, " '",
                   std::string(line.substr(0, std::min<std::size_t>(j, 32))), "' is not a number");
      DINEMO_CHECK(std::isfinite(*v), source, ":", line_no, ": vertex coordinate ", k, " is not finite");
      line.remove_prefix(j);
    }
  }
}
// The mtllib files an OBJ names, concatenated. Each must be a relative path inside the OBJ's
// folder (the rule glTF URIs follow: no absolute path, no scheme, no way out of the folder).
std::string MaterialLibraries(std::string_view text, const fs::path& folder, const std::string& source) {
  std::string out;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.remove_suffix(1);
    if (!line.starts_with("mtllib ") && !line.starts_with("mtllib\t")) continue;
    const std::string name(line.substr(7));
    detail::CheckRelativeModelPath(name, source, "mtllib");
    const fs::path file = folder / name;
    std::error_code ec;  // a name from the file: too long a name is an error code, not an exception
    DINEMO_CHECK(fs::is_regular_file(file, ec), source, ": material library ", file.string(), " does not exist",
                 ec ? " (" + ec.message() + ")" : std::string());
    out += ReadFileText(file);
    out += "\n";
  }
  return out;
}

// ReadObj; with `appearance`, also the materials (Kd, map_Kd), per-corner texture coordinates
// and per-face material indices.
TriangleMesh<double> ReadObjImpl(const fs::path& path, TexturedMesh* appearance) {
  const std::string text = ReadFileText(path);
  CheckVertexLines(text, path.string());
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  // Without `appearance` no other file is opened; with it, only the named material libraries and
  // textures inside the OBJ's folder.
  const std::string mtl = appearance ? MaterialLibraries(text, folder, path.string()) : std::string();
  if (!reader.ParseFromString(text, mtl, config) || !reader.Valid()) {
    std::string err = reader.Error();
    while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
    Fail(path.string(), ": not a valid OBJ file: ", err.empty() ? "parse failed" : err);
  }
  const auto& attrib = reader.GetAttrib();
  DINEMO_CHECK(attrib.vertices.size() % 3 == 0, path.string(), ": malformed vertex array");
  const std::size_t nv = attrib.vertices.size() / 3;
  DINEMO_CHECK(nv <= static_cast<std::size_t>(INT32_MAX), path.string(), ": too many vertices");

  TriangleMesh<double> mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(nv), 3);
  for (std::size_t i = 0; i < nv * 3; ++i) mesh.vertices.data()[i] = attrib.vertices[i];

  std::vector<std::int32_t> faces, face_material;
  std::vector<float> uv;
  bool any_uv = false;
  for (const auto& shape : reader.GetShapes()) {
    const auto& m = shape.mesh;
    std::size_t offset = 0;
    for (std::size_t f = 0; f < m.num_face_vertices.size(); ++f) {
      const std::size_t n = m.num_face_vertices[f];
      DINEMO_CHECK(offset + n <= m.indices.size(), path.string(), ": shape '", shape.name,
                   "' face ", f, " runs past the index list");
      DINEMO_CHECK(n == 3, path.string(), ": shape '", shape.name, "' face ", f, " has ", n,
                   " corners after triangulation");
      for (std::size_t k = 0; k < 3; ++k) {
        const int v = m.indices[offset + k].vertex_index;
        DINEMO_CHECK(v >= 0 && static_cast<std::size_t>(v) < nv, path.string(), ": shape '",
                     shape.name, "' face ", f, " refers to vertex ", v + 1, " of ", nv);
        faces.push_back(v);
        if (appearance) {
          const int t = m.indices[offset + k].texcoord_index;
          DINEMO_CHECK(t < 0 || 2 * static_cast<std::size_t>(t) + 1 < attrib.texcoords.size(), path.string(),
                       ": shape '", shape.name, "' face ", f, " refers to texture coordinate ", t + 1, " of ",
                       attrib.texcoords.size() / 2);
          // OBJ's v runs upwards from the bottom row; glTF's (TexturedMesh's) downwards from the top.
          uv.push_back(t < 0 ? 0.0f : static_cast<float>(attrib.texcoords[2 * static_cast<std::size_t>(t)]));
          uv.push_back(t < 0 ? 0.0f : static_cast<float>(1.0 - attrib.texcoords[2 * static_cast<std::size_t>(t) + 1]));
          any_uv = any_uv || t >= 0;
        }
      }
      if (appearance) {
        const int id = f < m.material_ids.size() ? m.material_ids[f] : -1;
        face_material.push_back(id >= 0 ? id : static_cast<std::int32_t>(reader.GetMaterials().size()));
      }
      offset += n;
    }
  }
  DINEMO_CHECK(faces.size() / 3 <= static_cast<std::size_t>(INT32_MAX), path.string(),
               ": too many faces");
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size() / 3), 3);
  std::copy(faces.begin(), faces.end(), mesh.faces.data());
  mesh.Check(path.string());
  if (appearance) {
    appearance->mesh = mesh;
    for (const auto& mat : reader.GetMaterials()) {
      SurfaceMaterial sm;
      const std::string what = path.string() + " material '" + mat.name + "'";
      for (int k = 0; k < 3; ++k) {
        DINEMO_CHECK(std::isfinite(mat.diffuse[k]) && mat.diffuse[k] >= 0 && mat.diffuse[k] <= 1, what,
                     ": Kd must lie in [0, 1]");
        sm.base_colour[k] = static_cast<float>(mat.diffuse[k]);
      }
      if (!mat.diffuse_texname.empty()) {
        detail::CheckRelativeModelPath(mat.diffuse_texname, what, "map_Kd");
        const Image img = ReadImage(folder / mat.diffuse_texname, 3);
        sm.texture = static_cast<int>(appearance->textures.size());
        appearance->textures.push_back({img.width, img.height, img.pixels});
      }
      appearance->materials.push_back(sm);
    }
    appearance->materials.push_back(SurfaceMaterial{});  // faces without usemtl
    appearance->face_material = std::move(face_material);
    if (any_uv) {
      appearance->corner_uv.resize(static_cast<Eigen::Index>(uv.size() / 2), 2);
      std::copy(uv.begin(), uv.end(), appearance->corner_uv.data());
    } else {
      for (auto& sm : appearance->materials)
        DINEMO_CHECK(sm.texture < 0, path.string(), ": a material has map_Kd but the faces have no texture coordinates");
    }
    appearance->Check(path.string());
  }
  return mesh;
}

}  // namespace

TriangleMesh<double> ReadObj(const fs::path& path) { return ReadObjImpl(path, nullptr); }

TexturedMesh ReadTexturedObj(const fs::path& path) {
  TexturedMesh out;
  (void)ReadObjImpl(path, &out);
  return out;
}

}  // namespace dinemo::io
