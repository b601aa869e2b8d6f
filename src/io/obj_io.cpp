// Wavefront OBJ via tinyobjloader (implementation in third_party_tinyobj.cpp, double precision).
#define TINYOBJLOADER_USE_DOUBLE
#include <tiny_obj_loader.h>

#include <climits>
#include <cmath>
#include <string_view>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace {
// tinyobjloader turns unparsable coordinates ("nan", "1e999", "x") into numbers silently; check
// the "v" lines first so such files are refused with the line number.
void CheckVertexLines(std::string_view text, const std::string& source) {
  std::size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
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
}  // namespace

TriangleMesh<double> ReadObj(const fs::path& path) {
  const std::string text = ReadFileText(path);
  CheckVertexLines(text, path.string());
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  // From a string with no material text: an OBJ never makes dinemo open other files.
  if (!reader.ParseFromString(text, "", config) || !reader.Valid()) {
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

  std::vector<std::int32_t> faces;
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
      }
      offset += n;
    }
  }
  DINEMO_CHECK(faces.size() / 3 <= static_cast<std::size_t>(INT32_MAX), path.string(),
               ": too many faces");
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size() / 3), 3);
  std::copy(faces.begin(), faces.end(), mesh.faces.data());
  mesh.Check(path.string());
  return mesh;
}

}  // namespace dinemo::io
