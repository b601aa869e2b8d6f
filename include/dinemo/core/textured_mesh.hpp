#pragma once
/// \file
/// A triangle mesh with its appearance: what a CAD model of the category brings to the template
/// views (docs/method.md §4). The colour of a surface point is the glTF 2.0 base colour rule,
/// material factor × interpolated vertex colour × texture sample, each factor 1 where absent.
/// An OBJ material's Kd and map_Kd, and an OFF file's vertex colours, map onto the same terms.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "dinemo/core/error.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

/// An 8-bit RGB texture as stored in the file (sRGB-encoded), row-major H×W×3. Texture
/// coordinates follow glTF: (0, 0) is the top-left corner of the first row, v grows downwards.
struct Texture {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  ///< H·W·3

  void Check(std::string_view source) const {
    DINEMO_CHECK(width > 0 && height > 0, source, ": texture of ", width, "x", height, " pixels");
    DINEMO_CHECK(rgb.size() == static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3, source,
                 ": texture of ", width, "x", height, " pixels has ", rgb.size(), " bytes");
  }
};

/// A surface material: linear RGB base colour in [0, 1] and an optional texture.
struct SurfaceMaterial {
  Eigen::Vector3f base_colour = Eigen::Vector3f::Ones();
  int texture = -1;  ///< index into TexturedMesh::textures, −1 = none
};

/// Shapes: N vertices, F faces. Every optional part is empty (zero rows) when the file has none.
struct TexturedMesh {
  using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  TriangleMesh<double> mesh;
  RowMatrixXf vertex_colours;            ///< N×3 linear RGB in [0, 1], or empty
  std::vector<SurfaceMaterial> materials;     ///< empty: one white material
  std::vector<std::int32_t> face_material;    ///< F material indices, or empty (material 0)
  RowMatrixXf corner_uv;                 ///< (3F)×2 texture coordinates per face corner, or empty
  std::vector<Texture> textures;

  /// Whether any colour is given (vertex colours, a non-white material or a texture). A mesh
  /// without renders as shaded white.
  [[nodiscard]] bool HasAppearance() const {
    if (vertex_colours.rows() > 0 || !textures.empty()) return true;
    for (const auto& m : materials)
      if (!m.base_colour.isOnes()) return true;
    return false;
  }

  /// Throws dinemo::Error naming `source` for inconsistent sizes, indices out of range or
  /// colours outside [0, 1].
  void Check(std::string_view source) const {
    mesh.Check(source);
    const Eigen::Index n = mesh.NumVertices(), f = mesh.NumFaces();
    DINEMO_CHECK(vertex_colours.rows() == 0 || (vertex_colours.rows() == n && vertex_colours.cols() == 3), source,
                 ": ", vertex_colours.rows(), "x", vertex_colours.cols(), " vertex colours for ", n, " vertices");
    DINEMO_CHECK(vertex_colours.allFinite() && (vertex_colours.array() >= 0).all() &&
                     (vertex_colours.array() <= 1).all(),
                 source, ": vertex colours must lie in [0, 1]");
    DINEMO_CHECK(face_material.empty() || face_material.size() == static_cast<std::size_t>(f), source, ": ",
                 face_material.size(), " face materials for ", f, " faces");
    for (const std::int32_t m : face_material)
      DINEMO_CHECK(m >= 0 && static_cast<std::size_t>(m) < std::max<std::size_t>(materials.size(), 1), source,
                   ": face material ", m, " of ", materials.size());
    for (std::size_t i = 0; i < materials.size(); ++i) {
      const auto& m = materials[i];
      DINEMO_CHECK(m.base_colour.allFinite() && (m.base_colour.array() >= 0).all() &&
                       (m.base_colour.array() <= 1).all(),
                   source, ": material ", i, " base colour (", m.base_colour.transpose(), ") is not in [0, 1]");
      DINEMO_CHECK(m.texture >= -1 && m.texture < static_cast<int>(textures.size()), source, ": material ", i,
                   " refers to texture ", m.texture, " of ", textures.size());
      DINEMO_CHECK(m.texture < 0 || corner_uv.rows() > 0, source, ": material ", i,
                   " has a texture but the mesh has no texture coordinates");
    }
    DINEMO_CHECK(corner_uv.rows() == 0 || (corner_uv.rows() == 3 * f && corner_uv.cols() == 2), source, ": ",
                 corner_uv.rows(), " texture coordinates for ", f, " faces (need 3 per face)");
    DINEMO_CHECK(corner_uv.allFinite(), source, ": texture coordinates are not finite");
    for (std::size_t i = 0; i < textures.size(); ++i) textures[i].Check(std::string(source) + " texture " +
                                                                        std::to_string(i));
  }
};

/// 8-bit sRGB value → linear intensity in [0, 1] (the IEC 61966-2-1 curve).
[[nodiscard]] inline float SrgbToLinear(std::uint8_t v) {
  const double c = v / 255.0;
  return static_cast<float>(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
}

}  // namespace dinemo
