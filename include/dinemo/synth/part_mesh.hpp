#pragma once
/// \file
/// Building procedural instances of a category from boxes and quads, each face labelled with a
/// part and each vertex coloured by its part: what SynthCars' cars and chairs are made of. Every
/// quad has its own four vertices, so a vertex belongs to exactly one part.

#include <Eigen/Core>
#include <array>
#include <concepts>
#include <cstdint>
#include <functional>
#include <numbers>
#include <vector>

#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/synth/random.hpp"

namespace dinemo::synth {

/// Triangles oriented outwards, vertex colours from `colour(part, position)`.
template <typename Part>
struct PartMeshBuilder {
  std::vector<Eigen::Vector3d> v;
  std::vector<Eigen::Vector3f> col;
  std::vector<std::array<std::int32_t, 3>> f;
  std::vector<Part> part;
  std::function<Eigen::Vector3f(Part, const Eigen::Vector3d&)> colour;

  std::int32_t Vertex(const Eigen::Vector3d& x, Part p) {
    v.push_back(x);
    col.push_back(colour(p, x));
    return static_cast<std::int32_t>(v.size() - 1);
  }
  /// A triangle oriented so its normal points away from `inside`.
  void Tri(std::int32_t a, std::int32_t b, std::int32_t c, const Eigen::Vector3d& inside, Part p) {
    const Eigen::Vector3d n = (v[static_cast<std::size_t>(b)] - v[static_cast<std::size_t>(a)])
                                  .cross(v[static_cast<std::size_t>(c)] - v[static_cast<std::size_t>(a)]);
    const Eigen::Vector3d centroid =
        (v[static_cast<std::size_t>(a)] + v[static_cast<std::size_t>(b)] + v[static_cast<std::size_t>(c)]) / 3;
    if (n.dot(centroid - inside) >= 0) f.push_back({a, b, c});
    else f.push_back({a, c, b});
    part.push_back(p);
  }
  /// Quad p0 p1 p2 p3 (in cyclic order), own vertices, outward from `inside`.
  void Quad(const std::array<Eigen::Vector3d, 4>& q, const Eigen::Vector3d& inside, Part p) {
    std::array<std::int32_t, 4> id{};
    for (int k = 0; k < 4; ++k) id[static_cast<std::size_t>(k)] = Vertex(q[static_cast<std::size_t>(k)], p);
    Tri(id[0], id[1], id[2], inside, p);
    Tri(id[0], id[2], id[3], inside, p);
  }
  /// Hexahedron with corners c[i], i = bit0 (x+) | bit1 (y+) | bit2 (z+); parts per face
  /// in the order −x, +x, −y, +y, −z, +z.
  void Hexa(const std::array<Eigen::Vector3d, 8>& c, const std::array<Part, 6>& parts) {
    Eigen::Vector3d inside = Eigen::Vector3d::Zero();
    for (const auto& x : c) inside += x / 8;
    for (int axis = 0; axis < 3; ++axis) {
      for (int side = 0; side < 2; ++side) {
        const int a = (axis + 1) % 3, b = (axis + 2) % 3;
        const auto corner = [&](int ia, int ib) {
          return c[static_cast<std::size_t>((side << axis) | (ia << a) | (ib << b))];
        };
        Quad({corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)}, inside,
             parts[static_cast<std::size_t>(2 * axis + side)]);
      }
    }
  }
  void Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const std::array<Part, 6>& parts) {
    std::array<Eigen::Vector3d, 8> c;
    for (int i = 0; i < 8; ++i)
      c[static_cast<std::size_t>(i)] = {(i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                                        (i & 4) ? hi.z() : lo.z()};
    Hexa(c, parts);
  }
  void Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Part p) { Box(lo, hi, {p, p, p, p, p, p}); }

  /// The mesh (N×3 vertices, F×3 faces) and N×3 colours built so far.
  void Finish(TriangleMesh<double>& mesh, Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& colours) const {
    const auto nv = static_cast<Eigen::Index>(v.size()), nf = static_cast<Eigen::Index>(f.size());
    mesh.vertices.resize(nv, 3);
    colours.resize(nv, 3);
    for (Eigen::Index i = 0; i < nv; ++i) {
      mesh.vertices.row(i) = v[static_cast<std::size_t>(i)].transpose();
      colours.row(i) = col[static_cast<std::size_t>(i)].transpose();
    }
    mesh.faces.resize(nf, 3);
    for (Eigen::Index k = 0; k < nf; ++k)
      for (int j = 0; j < 3; ++j) mesh.faces(k, j) = f[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)];
  }
};

/// A procedural instance (a CarModel, a ChairModel: `mesh` and N×3 linear `colours`) as a
/// TexturedMesh: its mesh and vertex colours, no material or texture.
template <typename Model>
  requires requires(const Model& m) {
    { m.mesh } -> std::convertible_to<TriangleMesh<double>>;
    { m.colours } -> std::convertible_to<TexturedMesh::RowMatrixXf>;
  }
[[nodiscard]] TexturedMesh ToTexturedMesh(const Model& model) {
  TexturedMesh out;
  out.mesh = model.mesh;
  out.vertex_colours = model.colours;
  return out;
}

/// Paints a part-labelled mesh with a random colour per part kind (`num_parts` kinds) and, on
/// the kinds `striped` marks, a stripe texture in object coordinates (random direction,
/// frequency and contrast). Deterministic in `rng`. `face_part` gives each face's kind.
template <typename Part>
void RecolourParts(const TriangleMesh<double>& mesh, const std::vector<Part>& face_part, int num_parts,
                   const std::function<bool(Part)>& striped,
                   Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& colours, Rng& rng) {
  std::vector<Eigen::Vector3f> colour(static_cast<std::size_t>(num_parts));
  for (auto& c : colour)
    c = Eigen::Vector3f(static_cast<float>(rng.Uniform(0.05, 0.95)), static_cast<float>(rng.Uniform(0.05, 0.95)),
                        static_cast<float>(rng.Uniform(0.05, 0.95)));
  const double theta = rng.Uniform(0, std::numbers::pi), phi = rng.Uniform(0, std::numbers::pi);
  const Eigen::Vector3d dir(std::sin(phi) * std::cos(theta), std::sin(phi) * std::sin(theta), std::cos(phi));
  const double freq = rng.Uniform(2.0, 12.0), phase = rng.Uniform(0, 2 * std::numbers::pi);
  const double contrast = rng.Uniform(0.0, 0.6);
  std::vector<Part> vertex_part(static_cast<std::size_t>(mesh.NumVertices()), Part{});
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f)
    for (int k = 0; k < 3; ++k)
      vertex_part[static_cast<std::size_t>(mesh.faces(f, k))] = face_part[static_cast<std::size_t>(f)];
  colours.resize(mesh.NumVertices(), 3);
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Part p = vertex_part[static_cast<std::size_t>(i)];
    Eigen::Vector3f c = colour[static_cast<std::size_t>(p)];
    if (striped(p)) {
      const double stripe = 0.5 + 0.5 * std::sin(2 * std::numbers::pi * freq * dir.dot(mesh.Vertex(i)) + phase);
      c *= static_cast<float>(1.0 - contrast * stripe);
    }
    colours.row(i) = c.transpose();
  }
}

}  // namespace dinemo::synth
