// OFF reader/writer and the extension dispatch of ReadMesh / WriteMesh.
#include <cmath>
#include <climits>
#include <string>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "internal.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace {

// Line-oriented tokenizer: OFF is whitespace-separated, but one vertex or face per line is what
// every writer does, and it is what lets errors point at a line and colour columns be skipped.
class LineReader {
 public:
  LineReader(std::string_view text, const fs::path& path) : text_(text), path_(path.string()) {}

  /// Next non-blank, non-comment line split into tokens; false at end of file.
  bool Next(std::vector<std::string_view>& tokens) {
    while (pos_ < text_.size()) {
      std::size_t end = text_.find('\n', pos_);
      if (end == std::string_view::npos) end = text_.size();
      std::string_view line = text_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_no_;
      if (const auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
      tokens.clear();
      std::size_t i = 0;
      while (i < line.size()) {
        while (i < line.size() && IsSpace(line[i])) ++i;
        std::size_t j = i;
        while (j < line.size() && !IsSpace(line[j])) ++j;
        if (j > i) tokens.push_back(line.substr(i, j - i));
        i = j;
      }
      if (!tokens.empty()) return true;
    }
    return false;
  }

  [[noreturn]] void Error(const std::string& what) const {
    Fail(path_, ":", line_no_, ": ", what);
  }
  [[nodiscard]] int line() const { return line_no_; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  static bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
  std::string_view text_;
  std::string path_;
  std::size_t pos_ = 0;
  int line_no_ = 0;
};

struct OffHeader {
  bool colours = false, normals = false, texcoords = false;
};

// Accepts [ST][C][N]OFF; "4OFF"/"nOFF" (other dimensions) and binary OFF are refused by name.
bool ParseHeaderKeyword(std::string_view kw, OffHeader& h) {
  if (kw.size() < 3 || kw.substr(kw.size() - 3) != "OFF") return false;
  std::string_view p = kw.substr(0, kw.size() - 3);
  if (p.starts_with("ST")) h.texcoords = true, p.remove_prefix(2);
  if (p.starts_with("C")) h.colours = true, p.remove_prefix(1);
  if (p.starts_with("N")) h.normals = true, p.remove_prefix(1);
  return p.empty();
}

// ReadOff; with `colours`, also the COFF vertex colours (N×3, linear; left empty without a C
// header): integer columns are 0..255, otherwise 0..1, both sRGB-encoded display values.
TriangleMesh<double> ReadOffImpl(const fs::path& path, TexturedMesh::RowMatrixXf* colours) {
  const std::string text = ReadFileText(path);
  LineReader in(text, path);
  std::vector<std::string_view> tok;
  if (!in.Next(tok)) Fail(path.string(), ": empty file, expected an OFF header");

  OffHeader header;
  if (tok[0].find("OFF") == std::string_view::npos)
    in.Error("expected the OFF header keyword, got '" + std::string(tok[0].substr(0, 32)) + "'");
  if (tok[0].find('4') != std::string_view::npos || tok[0].starts_with("n"))
    in.Error("'" + std::string(tok[0]) + "' (non-3D OFF) is not supported");
  if (!ParseHeaderKeyword(tok[0], header))
    in.Error("unknown OFF header keyword '" + std::string(tok[0].substr(0, 32)) + "'");
  if (tok.size() > 1 && tok[1] == "BINARY") in.Error("binary OFF is not supported");
  if (tok.size() == 1) {  // counts on the next line (the usual layout)
    if (!in.Next(tok)) in.Error("file ends before the vertex/face counts");
  } else {
    tok.erase(tok.begin());  // "OFF nv nf ne" on one line
  }
  if (tok.size() < 2 || tok.size() > 3)
    in.Error("expected 'num_vertices num_faces [num_edges]', got " + std::to_string(tok.size()) +
             " values");
  const auto nv = detail::ParseInt(tok[0]);
  const auto nf = detail::ParseInt(tok[1]);
  if (!nv || !nf || *nv < 0 || *nf < 0 || (tok.size() == 3 && !detail::ParseInt(tok[2])))
    in.Error("vertex/face/edge counts must be non-negative integers");
  if (*nv > INT32_MAX || *nf > INT32_MAX) in.Error("vertex/face count exceeds 2^31 - 1");
  // A file with n entries has at least 2n bytes; refusing bigger counts up front keeps a corrupt
  // header from allocating gigabytes.
  if (static_cast<std::uint64_t>(*nv + *nf) > text.size())
    in.Error("counts (" + std::to_string(*nv) + " vertices, " + std::to_string(*nf) +
             " faces) cannot fit in a file of " + std::to_string(text.size()) + " bytes");

  std::size_t min_cols = 3, max_cols = 3;
  if (header.normals) min_cols += 3, max_cols += 3;
  if (header.texcoords) min_cols += 2, max_cols += 2;
  if (header.colours) min_cols += 3, max_cols += 4;  // RGB or RGBA

  TriangleMesh<double> mesh;
  mesh.vertices.resize(*nv, 3);
  const bool want_colours = colours != nullptr && header.colours;
  std::vector<double> rgb;
  bool integer_colours = true;
  if (want_colours) rgb.reserve(3 * static_cast<std::size_t>(*nv));
  for (std::int64_t i = 0; i < *nv; ++i) {
    if (!in.Next(tok))
      in.Error("file ends after " + std::to_string(i) + " of " + std::to_string(*nv) +
               " vertices");
    if (tok.size() < min_cols || tok.size() > max_cols)
      in.Error("vertex " + std::to_string(i) + " has " + std::to_string(tok.size()) +
               " values, expected " +
               (min_cols == max_cols ? std::to_string(min_cols)
                                     : std::to_string(min_cols) + ".." + std::to_string(max_cols)));
    for (std::size_t k = 0; k < tok.size(); ++k) {
      const auto v = detail::ParseDouble(tok[k]);
      if (!v) in.Error("vertex " + std::to_string(i) + ": '" + std::string(tok[k].substr(0, 32)) +
                       "' is not a number");
      if (!std::isfinite(*v))
        in.Error("vertex " + std::to_string(i) + " value " + std::to_string(k) + " is not finite");
      if (k < 3) mesh.vertices(i, static_cast<Eigen::Index>(k)) = *v;
    }
    if (want_colours) {
      const std::size_t first = header.normals ? 6 : 3;  // x y z [nx ny nz] r g b [a] [u v]
      for (std::size_t k = first; k < first + 3; ++k) {
        const double c = *detail::ParseDouble(tok[k]);
        integer_colours = integer_colours && tok[k].find_first_of(".eE") == std::string_view::npos;
        rgb.push_back(c);
      }
    }
  }
  if (want_colours) {
    const double scale = integer_colours ? 1.0 / 255.0 : 1.0;
    colours->resize(*nv, 3);
    for (std::size_t j = 0; j < rgb.size(); ++j) {
      const double c = rgb[j] * scale;
      if (!(c >= 0.0 && c <= 1.0))
        Fail(path.string(), ": vertex ", j / 3, " colour value ", rgb[j], " is outside ",
             integer_colours ? "0..255" : "0..1");
      colours->data()[j] = SrgbToLinear(static_cast<std::uint8_t>(std::lround(255.0 * c)));
    }
  }

  std::vector<std::int32_t> faces;
  faces.reserve(static_cast<std::size_t>(*nf) * 3);
  for (std::int64_t f = 0; f < *nf; ++f) {
    if (!in.Next(tok))
      in.Error("file ends after " + std::to_string(f) + " of " + std::to_string(*nf) + " faces");
    const auto n = detail::ParseInt(tok[0]);
    if (!n || *n < 3)
      in.Error("face " + std::to_string(f) + ": vertex count must be an integer >= 3, got '" +
               std::string(tok[0].substr(0, 32)) + "'");
    if (static_cast<std::uint64_t>(*n) + 1 > tok.size())
      in.Error("face " + std::to_string(f) + " declares " + std::to_string(*n) + " vertices but has " +
               std::to_string(tok.size() - 1) + " values");
    const std::size_t extra = tok.size() - 1 - static_cast<std::size_t>(*n);
    if (extra > 4)
      in.Error("face " + std::to_string(f) + " has " + std::to_string(extra) +
               " values after its indices (at most 4 colour values allowed)");
    for (std::size_t k = static_cast<std::size_t>(*n) + 1; k < tok.size(); ++k) {
      const auto c = detail::ParseDouble(tok[k]);
      if (!c || !std::isfinite(*c))
        in.Error("face " + std::to_string(f) + ": colour value '" + std::string(tok[k].substr(0, 32)) +
                 "' is not a finite number");
    }
    std::vector<std::int32_t> poly(static_cast<std::size_t>(*n));
    for (std::size_t k = 0; k < poly.size(); ++k) {
      const auto idx = detail::ParseInt(tok[k + 1]);
      if (!idx) in.Error("face " + std::to_string(f) + ": index '" + std::string(tok[k + 1].substr(0, 32)) +
                         "' is not an integer");
      if (*idx < 0 || *idx >= *nv)
        in.Error("face " + std::to_string(f) + ": index " + std::to_string(*idx) +
                 " is out of range [0, " + std::to_string(*nv) + ")");
      poly[k] = static_cast<std::int32_t>(*idx);
    }
    for (std::size_t k = 1; k + 1 < poly.size(); ++k) {  // fan (0, k, k+1)
      faces.push_back(poly[0]);
      faces.push_back(poly[k]);
      faces.push_back(poly[k + 1]);
    }
    if (faces.size() / 3 > static_cast<std::size_t>(INT32_MAX)) in.Error("too many triangles");
  }
  if (in.Next(tok))
    in.Error("unexpected content after the last of " + std::to_string(*nf) + " faces: '" +
             std::string(tok[0].substr(0, 32)) + "'");

  mesh.faces.resize(static_cast<Eigen::Index>(faces.size() / 3), 3);
  std::copy(faces.begin(), faces.end(), mesh.faces.data());
  mesh.Check(path.string());
  return mesh;
}

}  // namespace

TriangleMesh<double> ReadOff(const fs::path& path) { return ReadOffImpl(path, nullptr); }

TexturedMesh ReadTexturedOff(const fs::path& path) {
  TexturedMesh out;
  out.mesh = ReadOffImpl(path, &out.vertex_colours);
  out.Check(path.string());
  return out;
}

void WriteOff(const fs::path& path, const TriangleMesh<double>& mesh) {
  mesh.Check(path.string());
  std::string out;
  out.reserve(static_cast<std::size_t>(mesh.NumVertices()) * 60 +
              static_cast<std::size_t>(mesh.NumFaces()) * 24 + 32);
  out += "OFF\n" + std::to_string(mesh.NumVertices()) + " " + std::to_string(mesh.NumFaces()) + " 0\n";
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    out += detail::ShortestDouble(mesh.vertices(i, 0)) + " " + detail::ShortestDouble(mesh.vertices(i, 1)) +
           " " + detail::ShortestDouble(mesh.vertices(i, 2)) + "\n";
  }
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    out += "3 " + std::to_string(mesh.faces(f, 0)) + " " + std::to_string(mesh.faces(f, 1)) + " " +
           std::to_string(mesh.faces(f, 2)) + "\n";
  }
  WriteFileAtomic(path, out);
}

TexturedMesh ReadTexturedMesh(const fs::path& path) {
  const std::string ext = detail::LowerExtension(path);
  if (ext == ".off") return ReadTexturedOff(path);
  if (ext == ".obj") return ReadTexturedObj(path);
  if (ext == ".gltf" || ext == ".glb") return ReadTexturedGltf(path);
  Fail(path.string(), ": unknown mesh extension '", ext, "' (expected .off, .obj, .gltf or .glb)");
}

TriangleMesh<double> ReadMesh(const fs::path& path) {
  const std::string ext = detail::LowerExtension(path);
  TriangleMesh<double> mesh;
  if (ext == ".off") mesh = ReadOff(path);
  else if (ext == ".obj") mesh = ReadObj(path);
  else if (ext == ".gltf" || ext == ".glb") mesh = ReadGltf(path);
  else Fail(path.string(), ": unknown mesh extension '", ext, "' (expected .off, .obj, .gltf or .glb)");
  // Every use of a mesh (its box, a template, a render) needs vertices.
  DINEMO_CHECK(mesh.NumVertices() > 0, path.string(), ": the mesh has no vertices");
  return mesh;
}

void WriteMesh(const fs::path& path, const TriangleMesh<double>& mesh) {
  const std::string ext = detail::LowerExtension(path);
  if (ext == ".off") return WriteOff(path, mesh);
  if (ext == ".gltf" || ext == ".glb") return WriteGltf(path, mesh);
  Fail(path.string(), ": cannot write mesh extension '", ext, "' (expected .off, .gltf or .glb)");
}

}  // namespace dinemo::io
