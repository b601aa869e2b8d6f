// The exact loss on its own: PoseLoss bound to one neural mesh and one feature map (the
// likelihood the estimator's dense stages and polish minimise), with its SE(3) gradient.
#include <pybind11/stl.h>

#include <cstring>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "common.hpp"
#include "dinemo/likelihood/options.hpp"
#include "dinemo/likelihood/pose_loss.hpp"
#include "dinemo/likelihood/vmf.hpp"

namespace dinemo::python {
namespace {

// The loss and everything it references: the feature map and mask (copied), the prepared image,
// and the Python neural mesh (kept alive by `owner`; PoseLoss holds a pointer to it).
struct PyLikelihood {
  py::object owner;
  FeatureMap<float> features;
  std::optional<std::vector<std::uint8_t>> mask;
  LikelihoodImage image;
  std::unique_ptr<PoseLoss<Eigen::Dynamic>> loss;
  std::mutex busy;
};

std::unique_lock<std::mutex> Claim(PyLikelihood& l, const char* what) {
  std::unique_lock lock(l.busy, std::try_to_lock);
  if (!lock.owns_lock())
    throw std::runtime_error(std::string(what) + ": this Likelihood is running in another thread; use one per thread");
  return lock;
}

}  // namespace

void BindLikelihood(py::module_& m) {
  py::class_<PyLikelihood>(m, "Likelihood",
                           "The exact loss L(T) of a neural mesh on one feature map (PoseLoss): the vMF "
                           "likelihood the estimator's dense refinement and polish minimise; lower is better.")
      .def(py::init([](py::object neural_mesh, const py::handle& features, PinholeCamerad camera,
                       const py::handle& mask, const std::string& likelihood, double kappa) {
             const NMesh& nm = neural_mesh.cast<const NMesh&>();
             auto l = std::make_unique<PyLikelihood>();
             l->owner = neural_mesh;
             l->features = FeatureMapFromArray(features, "Likelihood: features", 0);
             const int H = l->features.height(), W = l->features.width();
             if (l->features.dim() != nm.FeatureDim())
               throw py::value_error("Likelihood: features have D = " + std::to_string(l->features.dim()) +
                                     " but the neural mesh has " + std::to_string(nm.FeatureDim()));
             if (camera.width == 0 && camera.height == 0) {
               camera.width = W;
               camera.height = H;
             } else if (camera.width != W || camera.height != H) {
               throw py::value_error("Likelihood: camera: size is not the feature map's");
             }
             if (!mask.is_none()) l->mask = MaskFromArray(mask, "Likelihood: mask", H, W);
             LikelihoodOptions o;
             if (likelihood == "dinemo") o.variant = LikelihoodVariant::kDinemo;
             else if (likelihood == "nemo") o.variant = LikelihoodVariant::kNemo;
             else throw py::value_error("Likelihood: likelihood must be one of dinemo, nemo, got '" + likelihood + "'");
             o.kappa = kappa;
             {
               py::gil_scoped_release nogil;
               l->image.Prepare<Eigen::Dynamic>(l->features.View(), nm.background_features, o,
                                                l->mask ? &*l->mask : nullptr);
               l->loss = std::make_unique<PoseLoss<Eigen::Dynamic>>(nm, l->image, camera);
             }
             return l;
           }),
           py::arg("neural_mesh"), py::arg("features"), py::arg("camera"), py::arg("mask") = py::none(),
           py::arg("likelihood") = "dinemo", py::arg("kappa") = 1.0,
           "features: float32 (H, W, D) C-contiguous (copied); camera in feature pixels (0 x 0: the map's size); "
           "mask: optional (H, W) uint8, nonzero = object; likelihood and kappa as PoseEstimator's options.")
      .def(
          "loss",
          [](PyLikelihood& l, const py::handle& pose) {
            const Rigid3d T = PoseFromMatrix(pose, "Likelihood.loss: pose");
            const auto lock = Claim(l, "Likelihood.loss");
            py::gil_scoped_release nogil;
            return l.loss->Loss(T);
          },
          py::arg("pose"), "L at a 4x4 T_cam_obj.")
      .def(
          "loss_and_gradient",
          [](PyLikelihood& l, const py::handle& pose) {
            const Rigid3d T = PoseFromMatrix(pose, "Likelihood.loss_and_gradient: pose");
            const auto lock = Claim(l, "Likelihood.loss_and_gradient");
            Eigen::Matrix<double, 6, 1> g;
            double L = 0;
            {
              py::gil_scoped_release nogil;
              L = l.loss->LossAndGradient(T, &g);
            }
            py::array_t<double> grad(6);
            std::memcpy(grad.mutable_data(), g.data(), 6 * sizeof(double));
            return py::make_tuple(L, grad);
          },
          py::arg("pose"),
          "(L, dL/dxi) at a 4x4 T_cam_obj: xi = (rho, phi) is the left twist, the pose perturbed as "
          "T <- Exp(xi) T (core/se3.hpp), at the faces of T.");
}

}  // namespace dinemo::python
