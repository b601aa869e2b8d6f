#pragma once
/// \file
/// Indexed triangle mesh, generic over the coordinate Scalar.

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross() is declared in Core but defined here
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>

#include "dinemo/core/error.hpp"
#include "dinemo/core/scalar.hpp"

namespace dinemo {

/// Result of TriangleMesh::Check(): what is wrong but tolerable.
struct MeshCheckReport {
  Eigen::Index num_vertices = 0;
  Eigen::Index num_faces = 0;
  /// Faces with zero area (repeated index or collinear corners). They are kept: a rasteriser
  /// covers no pixel with them, but a caller may want to know.
  Eigen::Index num_degenerate_faces = 0;
};

/// An indexed triangle mesh.
///
/// Storage: `vertices` is N×3 row-major (x, y, z of one vertex contiguous, the layout of OFF, glTF
/// and numpy files); `faces` is F×3 row-major int32 vertex indices, counter-clockwise seen from
/// the outside (front faces). Coordinates are in the object (CAD) frame.
template <typename Scalar>
struct TriangleMesh {
  using Vertices = Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>;
  using Faces = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

  Vertices vertices;  ///< N×3
  Faces faces;        ///< F×3

  [[nodiscard]] Eigen::Index NumVertices() const { return vertices.rows(); }
  [[nodiscard]] Eigen::Index NumFaces() const { return faces.rows(); }

  [[nodiscard]] Vec3 Vertex(Eigen::Index i) const { return vertices.row(i).transpose(); }

  /// Axis-aligned bounding box {min, max}; throws for an empty mesh.
  [[nodiscard]] std::pair<Vec3, Vec3> BoundingBox() const {
    DINEMO_CHECK(NumVertices() > 0, "TriangleMesh::BoundingBox: mesh has no vertices");
    return {vertices.colwise().minCoeff().transpose(), vertices.colwise().maxCoeff().transpose()};
  }

  /// Unnormalised face normal (b - a) × (c - a): its length is twice the face area.
  [[nodiscard]] Vec3 FaceCross(Eigen::Index f) const {
    const Vec3 a = Vertex(faces(f, 0));
    const Vec3 b = Vertex(faces(f, 1));
    const Vec3 c = Vertex(faces(f, 2));
    return (b - a).cross(c - a);
  }

  /// Unit face normals, F×3 (zero rows for degenerate faces).
  [[nodiscard]] Vertices FaceNormals() const {
    Vertices n(NumFaces(), 3);
    for (Eigen::Index f = 0; f < NumFaces(); ++f) {
      const Vec3 c = FaceCross(f);
      const Scalar len = c.norm();
      n.row(f) = (len > Scalar(0) ? Vec3(c / len) : Vec3::Zero()).transpose();
    }
    return n;
  }

  /// Face areas, F.
  [[nodiscard]] Eigen::Matrix<Scalar, Eigen::Dynamic, 1> FaceAreas() const {
    Eigen::Matrix<Scalar, Eigen::Dynamic, 1> a(NumFaces());
    for (Eigen::Index f = 0; f < NumFaces(); ++f) a(f) = Scalar(0.5) * FaceCross(f).norm();
    return a;
  }

  /// Validates the mesh. Throws dinemo::Error (naming `source`) for an index out of range or a
  /// non-finite coordinate; counts degenerate faces in the report.
  MeshCheckReport Check(std::string_view source = "mesh") const {
    MeshCheckReport r;
    r.num_vertices = NumVertices();
    r.num_faces = NumFaces();
    for (Eigen::Index i = 0; i < NumVertices(); ++i) {
      for (int k = 0; k < 3; ++k) {
        const double x = ToDouble(vertices(i, k));
        DINEMO_CHECK(std::isfinite(x), source, ": vertex ", i, " coordinate ", k,
                     " is not finite (", x, ")");
      }
    }
    for (Eigen::Index f = 0; f < NumFaces(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const std::int32_t v = faces(f, k);
        DINEMO_CHECK(v >= 0 && v < NumVertices(), source, ": face ", f, " index ", k, " = ", v,
                     " is out of range [0, ", NumVertices(), ")");
      }
      const bool repeated =
          faces(f, 0) == faces(f, 1) || faces(f, 1) == faces(f, 2) || faces(f, 0) == faces(f, 2);
      if (repeated || ToDouble(Scalar(FaceCross(f).squaredNorm())) == 0.0) ++r.num_degenerate_faces;
    }
    return r;
  }

  /// The same mesh with another coordinate type.
  template <typename Other>
  [[nodiscard]] TriangleMesh<Other> Cast() const {
    return TriangleMesh<Other>{vertices.template cast<Other>(), faces};
  }
};

/// Area-weighted unit vertex normals (N×3, object frame); zero for vertices of degenerate faces only.
template <typename Scalar>
[[nodiscard]] typename TriangleMesh<Scalar>::Vertices VertexNormals(const TriangleMesh<Scalar>& mesh) {
  typename TriangleMesh<Scalar>::Vertices n =
      TriangleMesh<Scalar>::Vertices::Zero(mesh.NumVertices(), 3);
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f) {
    const auto c = mesh.FaceCross(f);  // length = twice the area: area weighting for free
    for (int k = 0; k < 3; ++k) n.row(mesh.faces(f, k)) += c.transpose();
  }
  for (Eigen::Index i = 0; i < n.rows(); ++i) {
    const Scalar len = n.row(i).norm();
    if (len > Scalar(0)) n.row(i) /= len;
  }
  return n;
}

}  // namespace dinemo
