// The rasteriser: face ids, depth and barycentrics as read-only numpy views of the C++ buffers,
// and per-vertex visibility.
#include <memory>

#include "common.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo::python {
namespace {

// One rasterised frame: the buffers, and the mesh (held, immutable), pose and camera it came
// from, so that visibility is computed against the same geometry.
struct Raster {
  RasterBuffers buffers;
  py::object mesh;  // a dinemo.Mesh
  Rigid3d pose;
  PinholeCamerad camera;
};

Rigid3d PoseArg(const py::handle& pose) {
  if (py::isinstance<Pascal3DViewpointd>(pose)) return ViewpointToPose(pose.cast<Pascal3DViewpointd>());
  return PoseFromMatrix(pose, "rasterize: pose");
}

}  // namespace

void BindRaster(py::module_& m) {
  py::class_<Raster>(m, "Raster",
                     "A rasterised frame. face_id (H, W) int32 (-1 empty), depth (H, W) float32 camera z "
                     "(+inf empty), bary (H, W, 3) float32 (0 empty; None without barycentrics): read-only "
                     "views of the C++ buffers (no copy).")
      .def_property_readonly("face_id",
                             [](py::object self) {
                               const auto& r = self.cast<const Raster&>();
                               return ReadOnlyView(r.buffers.face_id.data(), {r.buffers.height, r.buffers.width}, self);
                             })
      .def_property_readonly("depth",
                             [](py::object self) {
                               const auto& r = self.cast<const Raster&>();
                               return ReadOnlyView(r.buffers.depth.data(), {r.buffers.height, r.buffers.width}, self);
                             })
      .def_property_readonly("bary",
                             [](py::object self) -> py::object {
                               const auto& r = self.cast<const Raster&>();
                               if (r.buffers.bary.empty()) return py::none();
                               return ReadOnlyView(r.buffers.bary.data(), {r.buffers.height, r.buffers.width, 3}, self);
                             })
      .def_property_readonly("mask",
                             [](const Raster& r) {
                               py::array_t<std::uint8_t> out({r.buffers.height, r.buffers.width});
                               auto* o = out.mutable_data();
                               for (std::size_t p = 0; p < r.buffers.face_id.size(); ++p) o[p] = r.buffers.face_id[p] >= 0;
                               return out;
                             },
                             "(H, W) uint8 silhouette, 1 where a face covers the pixel (a new array)")
      .def_property_readonly("pose", [](const Raster& r) { return PoseMatrix(r.pose); })
      .def_readonly("camera", &Raster::camera)
      .def_readonly("mesh", &Raster::mesh)
      .def("visible_vertices",
           [](const Raster& r, const std::string& rule, double rel_tol, double near) {
             if (rule != "faces" && rule != "depth")
               throw py::value_error("Raster.visible_vertices: rule must be 'faces' or 'depth', got '" + rule + "'");
             const auto& mesh = r.mesh.cast<const Mesh&>();
             std::vector<std::uint8_t> vis;
             {
               py::gil_scoped_release nogil;
               if (rule == "faces") VisibleVerticesByFaces(r.buffers, mesh, vis);
               else VisibleVerticesByDepth(r.buffers, mesh, r.pose, r.camera, rel_tol, vis, near);
             }
             py::array_t<std::uint8_t> out(static_cast<py::ssize_t>(vis.size()));
             std::copy(vis.begin(), vis.end(), out.mutable_data());
             return out;
           },
           py::arg("rule") = "faces", py::arg("rel_tol") = 1e-2, py::arg("near") = 1e-3,
           "(N,) uint8, 1 per visible vertex: 'faces' (a face of the vertex wins a pixel) or 'depth' (its depth "
           "is within rel_tol of the buffer's).");

  m.def("rasterize",
        [](py::object mesh, const PinholeCamerad& camera, const py::handle& pose, bool cull_backfaces, double near,
           int num_threads, bool barycentrics) {
          if (!py::isinstance<Mesh>(mesh)) throw py::type_error("rasterize: mesh must be a dinemo.Mesh");
          camera.Check("rasterize: camera");
          if (static_cast<long long>(camera.width) * camera.height > (1LL << 26))
            throw py::value_error("rasterize: camera: more than 2^26 pixels");
          auto r = std::make_unique<Raster>();
          r->mesh = mesh;
          r->pose = PoseArg(pose);
          r->camera = camera;
          RasterOptions opt;
          opt.cull_backfaces = cull_backfaces;
          opt.near = near;
          opt.num_threads = num_threads;
          opt.barycentrics = barycentrics;
          opt.Check();
          const auto& me = mesh.cast<const Mesh&>();
          {
            py::gil_scoped_release nogil;
            Rasterize(me, r->pose, camera, opt, r->buffers);
          }
          return r;
        },
        py::arg("mesh"), py::arg("camera"), py::arg("pose"), py::kw_only(), py::arg("cull_backfaces") = false,
        py::arg("near") = 1e-3, py::arg("num_threads") = 1, py::arg("barycentrics") = true,
        "Rasterises `mesh` (dinemo.Mesh) seen by `camera` at `pose` (a dinemo.Viewpoint, or a 4x4 T_cam_obj).");
}

}  // namespace dinemo::python
