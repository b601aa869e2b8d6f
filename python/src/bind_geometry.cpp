// Meshes, neural meshes and their files, the cuboid template, cameras and PASCAL3D+ viewpoints.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <sstream>

#include "common.hpp"
#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"

namespace dinemo::python {
namespace {

// A mesh from arrays: vertices (N, 3) of any float dtype and faces (F, 3) of any integer dtype,
// copied (the mesh owns its storage) and checked (indices in range, finite coordinates).
Mesh MakeMesh(const py::handle& vertices, const py::handle& faces, const std::string& what) {
  const auto vk = py::isinstance<py::array>(vertices) ? py::reinterpret_borrow<py::array>(vertices).dtype().kind() : 0;
  const auto fk = py::isinstance<py::array>(faces) ? py::reinterpret_borrow<py::array>(faces).dtype().kind() : 0;
  if (vk != 'f') throw py::type_error(what + ": vertices must be a numpy array of floats, shape (N, 3)");
  if (fk != 'i' && fk != 'u') throw py::type_error(what + ": faces must be a numpy array of integers, shape (F, 3)");
  const auto v = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(vertices);
  const auto f = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(faces);
  if (v.ndim() != 2 || v.shape(1) != 3) throw py::value_error(what + ": vertices must have shape (N, 3)");
  if (f.ndim() != 2 || f.shape(1) != 3) throw py::value_error(what + ": faces must have shape (F, 3)");
  Mesh m;
  m.vertices.resize(v.shape(0), 3);
  m.faces.resize(f.shape(0), 3);
  std::copy(v.data(), v.data() + v.size(), m.vertices.data());
  for (py::ssize_t i = 0; i < f.size(); ++i) {
    const std::int64_t x = f.data()[i];
    if (x < 0 || x >= v.shape(0))
      throw py::value_error(what + ": face index " + std::to_string(x) + " (face " + std::to_string(i / 3) +
                            ") is outside [0, " + std::to_string(v.shape(0)) + ")");
    m.faces.data()[i] = static_cast<std::int32_t>(x);
  }
  m.Check(what);
  return m;
}

// Rows × D float32 features, copied from a C-contiguous float32 array (checked by CheckedArray).
NMesh::Features MakeFeatures(const py::handle& obj, const std::string& what, py::ssize_t rows, py::ssize_t dim) {
  const auto a = CheckedArray<float>(obj, what, {rows, dim});
  NMesh::Features out(a.shape(0), a.shape(1));
  std::copy(a.data(), a.data() + a.size(), out.data());
  return out;
}

std::string CameraRepr(const PinholeCamerad& c) {
  std::ostringstream s;
  s.precision(17);
  s << "PinholeCamera(fx=" << c.fx << ", fy=" << c.fy << ", cx=" << c.cx << ", cy=" << c.cy << ", width=" << c.width
    << ", height=" << c.height << ")";
  return s.str();
}

}  // namespace

void BindGeometry(py::module_& m) {
  py::class_<Mesh>(m, "Mesh",
                   "Triangle mesh: vertices (N, 3) float64, faces (F, 3) int32, counter-clockwise seen from "
                   "outside. The arrays are read-only views of the mesh (no copy); build a new Mesh to change it.")
      .def(py::init([](const py::handle& v, const py::handle& f) { return MakeMesh(v, f, "Mesh"); }),
           py::arg("vertices"), py::arg("faces"), "Copies and checks the arrays (indices in range, finite values).")
      .def_property_readonly("vertices",
                             [](py::object self) {
                               const auto& me = self.cast<const Mesh&>();
                               return ReadOnlyView(me.vertices.data(), {me.NumVertices(), 3}, self);
                             })
      .def_property_readonly("faces",
                             [](py::object self) {
                               const auto& me = self.cast<const Mesh&>();
                               return ReadOnlyView(me.faces.data(), {me.NumFaces(), 3}, self);
                             })
      .def_property_readonly("num_vertices", &Mesh::NumVertices)
      .def_property_readonly("num_faces", &Mesh::NumFaces)
      .def("__repr__", [](const Mesh& me) {
        return "Mesh(" + std::to_string(me.NumVertices()) + " vertices, " + std::to_string(me.NumFaces()) + " faces)";
      });

  py::class_<NMesh>(m, "NeuralMesh",
                    "Neural mesh: a template mesh with unit feature rows per vertex (N, D) and a background "
                    "bank (K, D), float32. The arrays are read-only views (no copy).")
      .def(py::init([](const Mesh& mesh, const py::handle& vf, const py::handle& bg, std::string category,
                       std::string backbone, bool normalize) {
             NMesh nm;
             nm.mesh = mesh.Cast<float>();
             nm.vertex_features = MakeFeatures(vf, "NeuralMesh: vertex_features", mesh.NumVertices(), -1);
             const auto dim = nm.vertex_features.cols();
             nm.background_features = bg.is_none() ? NMesh::Features(0, dim)
                                                   : MakeFeatures(bg, "NeuralMesh: background_features", -1, dim);
             nm.category = std::move(category);
             nm.backbone = std::move(backbone);
             if (normalize) nm.Normalize();
             nm.Check("NeuralMesh");
             return nm;
           }),
           py::arg("mesh"), py::arg("vertex_features"), py::arg("background_features") = py::none(),
           py::arg("category") = "", py::arg("backbone") = "", py::arg("normalize") = false,
           "Copies the arrays. Rows must be unit vectors (normalize=True scales them first).")
      .def_property_readonly("vertex_features",
                             [](py::object self) {
                               const auto& nm = self.cast<const NMesh&>();
                               return ReadOnlyView(nm.vertex_features.data(),
                                                   {nm.vertex_features.rows(), nm.vertex_features.cols()}, self);
                             })
      .def_property_readonly("background_features",
                             [](py::object self) {
                               const auto& nm = self.cast<const NMesh&>();
                               return ReadOnlyView(nm.background_features.data(),
                                                   {nm.background_features.rows(), nm.background_features.cols()},
                                                   self);
                             })
      .def_property_readonly("vertices",
                             [](py::object self) {
                               const auto& nm = self.cast<const NMesh&>();
                               return ReadOnlyView(nm.mesh.vertices.data(), {nm.mesh.NumVertices(), 3}, self);
                             },
                             "(N, 3) float32 view of the template's vertices")
      .def_property_readonly("faces",
                             [](py::object self) {
                               const auto& nm = self.cast<const NMesh&>();
                               return ReadOnlyView(nm.mesh.faces.data(), {nm.mesh.NumFaces(), 3}, self);
                             })
      .def_property_readonly("mesh", [](const NMesh& nm) { return nm.mesh.Cast<double>(); },
                             "The template as a float64 Mesh (a copy)")
      .def_property_readonly("feature_dim", &NMesh::FeatureDim)
      .def_property_readonly("num_vertices", &NMesh::NumVertices)
      .def_property_readonly("num_background", &NMesh::NumBackground)
      .def_readonly("category", &NMesh::category)
      .def_readonly("backbone", &NMesh::backbone)
      .def("__repr__", [](const NMesh& nm) {
        return "NeuralMesh(" + std::to_string(nm.NumVertices()) + " vertices, D=" + std::to_string(nm.FeatureDim()) +
               ", K=" + std::to_string(nm.NumBackground()) + ", category='" + nm.category + "')";
      });

  // File I/O: the readers parse untrusted bytes in C++ and raise dinemo.Error naming the file.
  m.def("read_mesh", [](const std::filesystem::path& p) { py::gil_scoped_release nogil; return io::ReadMesh(p); },
        py::arg("path"), "Reads .off, .obj, .gltf or .glb (by extension).");
  m.def("write_mesh",
        [](const std::filesystem::path& p, const Mesh& mesh) {
          py::gil_scoped_release nogil;
          io::WriteMesh(p, mesh);
        },
        py::arg("path"), py::arg("mesh"), "Writes .off, .gltf or .glb (by extension), atomically.");
  m.def("load_neural_mesh",
        [](const std::filesystem::path& p) {
          py::gil_scoped_release nogil;
          return io::LoadNeuralMesh(p);
        },
        py::arg("path"), "Reads a neural mesh glTF (.glb or .gltf).");
  m.def("save_neural_mesh",
        [](const std::filesystem::path& p, const NMesh& nm, bool embed_buffer) {
          py::gil_scoped_release nogil;
          io::SaveNeuralMesh(p, nm, {.embed_buffer = embed_buffer});
        },
        py::arg("path"), py::arg("neural_mesh"), py::arg("embed_buffer") = true,
        "Writes a neural mesh glTF (.glb binary; .gltf JSON with the buffer embedded or beside it), atomically.");

  m.def("car_box", [] {
    const auto b = CarBox();
    return py::make_tuple(std::array<double, 3>{b.min.x(), b.min.y(), b.min.z()},
                          std::array<double, 3>{b.max.x(), b.max.y(), b.max.z()});
  }, "NeMo's car box (min, max) in the CAD frame (x width, y length, z up).");
  m.def("cuboid_template",
        [](std::array<double, 3> lo, std::array<double, 3> hi, int target_vertices) {
          const Box3 box{Eigen::Vector3d(lo[0], lo[1], lo[2]), Eigen::Vector3d(hi[0], hi[1], hi[2])};
          return BuildCuboidTemplate<double>(box, target_vertices);
        },
        py::arg("box_min"), py::arg("box_max"), py::arg("target_vertices") = 1000,
        "NeMo's cuboid template: the box's six faces as regular grids of about target_vertices vertices.");
  m.def("coverage_box",
        [](const std::vector<Mesh>& meshes, double coverage) {
          const Box3 b = CoverageBox(meshes, coverage);
          return py::make_tuple(std::array<double, 3>{b.min.x(), b.min.y(), b.min.z()},
                                std::array<double, 3>{b.max.x(), b.max.y(), b.max.z()});
        },
        py::arg("meshes"), py::arg("coverage") = 0.99,
        "The box (min, max) holding `coverage` of the meshes' vertices per axis (NeMo's 99% box): the "
        "quantiles (1 - c) / 2 and (1 + c) / 2 of each coordinate, pooled over the meshes.");

  py::class_<PinholeCamerad>(m, "PinholeCamera",
                             "Pinhole camera: x right, y down, z forward; pixel (r, c) has centre (c + 0.5, r + 0.5).")
      .def(py::init([](double fx, double fy, double cx, double cy, int width, int height) {
             return PinholeCamerad{fx, fy, cx, cy, width, height};
           }),
           py::arg("fx"), py::arg("fy"), py::arg("cx"), py::arg("cy"), py::arg("width") = 0, py::arg("height") = 0)
      .def_readwrite("fx", &PinholeCamerad::fx)
      .def_readwrite("fy", &PinholeCamerad::fy)
      .def_readwrite("cx", &PinholeCamerad::cx)
      .def_readwrite("cy", &PinholeCamerad::cy)
      .def_readwrite("width", &PinholeCamerad::width)
      .def_readwrite("height", &PinholeCamerad::height)
      .def_property_readonly("K", [](const PinholeCamerad& c) {
        py::array_t<double> k({3, 3});
        const Eigen::Matrix3d K = c.K();
        for (int r = 0; r < 3; ++r)
          for (int j = 0; j < 3; ++j) k.mutable_at(r, j) = K(r, j);
        return k;
      })
      .def("feature_map", &PinholeCamerad::FeatureMap, py::arg("stride"),
           "The camera of a feature map of this stride (size floor(size / stride)).")
      .def("scaled", &PinholeCamerad::Scaled, py::arg("scale"))
      .def("project",
           [](const PinholeCamerad& c, const py::handle& pts) {
             const auto p = CheckedArray<double>(pts, "PinholeCamera.project: points", {-1, 3});
             py::array_t<double> uv({p.shape(0), py::ssize_t{2}});
             for (py::ssize_t i = 0; i < p.shape(0); ++i) {
               const Eigen::Vector2d q = c.Project(Eigen::Vector3d(p.at(i, 0), p.at(i, 1), p.at(i, 2)));
               uv.mutable_at(i, 0) = q.x();
               uv.mutable_at(i, 1) = q.y();
             }
             return uv;
           },
           py::arg("points"), "(N, 2) pixel coordinates of (N, 3) float64 camera-frame points.")
      .def("check", [](const PinholeCamerad& c) { c.Check(); }, "Raises dinemo.Error for an invalid camera.")
      .def("__repr__", &CameraRepr);

  py::class_<Pascal3DViewpointd>(m, "Viewpoint", "PASCAL3D+ viewpoint: radians, distance in CAD units.")
      .def(py::init([](double a, double e, double t, double d) { return Pascal3DViewpointd{a, e, t, d}; }),
           py::arg("azimuth") = 0.0, py::arg("elevation") = 0.0, py::arg("theta") = 0.0, py::arg("distance") = 5.0)
      .def_readwrite("azimuth", &Pascal3DViewpointd::azimuth)
      .def_readwrite("elevation", &Pascal3DViewpointd::elevation)
      .def_readwrite("theta", &Pascal3DViewpointd::theta)
      .def_readwrite("distance", &Pascal3DViewpointd::distance)
      .def("__eq__", [](const Pascal3DViewpointd& a, const Pascal3DViewpointd& b) {
        return a.azimuth == b.azimuth && a.elevation == b.elevation && a.theta == b.theta && a.distance == b.distance;
      })
      .def("__repr__", [](const Pascal3DViewpointd& v) {
        std::ostringstream s;
        s.precision(17);
        s << "Viewpoint(azimuth=" << v.azimuth << ", elevation=" << v.elevation << ", theta=" << v.theta
          << ", distance=" << v.distance << ")";
        return s.str();
      });
  m.attr("Viewpoint").attr("__hash__") = py::none();

  m.def("viewpoint_to_pose", [](const Pascal3DViewpointd& vp) { return PoseMatrix(ViewpointToPose(vp)); },
        py::arg("viewpoint"), "T_cam_obj (4x4 float64) of a viewpoint, in dinemo's camera axes.");
  m.def("pose_to_viewpoint",
        [](const py::handle& T) { return PoseToViewpoint(PoseFromMatrix(T, "pose_to_viewpoint: pose")); },
        py::arg("pose"), "The viewpoint of a 4x4 T_cam_obj (azimuth in [0, 2pi), theta in (-pi, pi]).");
  m.def("pascal3d_camera", &Pascal3DCamera, py::arg("focal"), py::arg("viewport"), py::arg("px"), py::arg("py"),
        py::arg("width"), py::arg("height"), "The camera of a PASCAL3D+ annotation: fx = fy = viewport * focal.");
}

}  // namespace dinemo::python
