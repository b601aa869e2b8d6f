// PoseEstimator<float>: options as keyword arguments, features from a float32 (H, W, D) array,
// the estimate as an object with a to_dict().
#include <pybind11/stl.h>

#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>

#include "common.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/features/mask.hpp"

namespace dinemo::python {
namespace {

using Estimator = PoseEstimator<float, Eigen::Dynamic>;
using Options = PoseEstimatorOptions;

// An estimator and the lock that refuses a second thread while one estimates (an estimator's
// workspaces serve one call at a time).
struct PyEstimator {
  Estimator estimator;
  std::mutex busy;
  explicit PyEstimator(const Options& o) : estimator(o) {}
};

template <typename E>
using Names = std::vector<std::pair<const char*, E>>;

const Names<LikelihoodVariant> kLikelihoods{{"dinemo", LikelihoodVariant::kDinemo}, {"nemo", LikelihoodVariant::kNemo}};
const Names<Optimizer> kOptimizers{{"ceres", Optimizer::kCeres}, {"adam", Optimizer::kAdam}};
const Names<RefinementCost> kCosts{{"vertex-score", RefinementCost::kVertexScore},
                                   {"dense", RefinementCost::kDense},
                                   {"vertex-feature", RefinementCost::kVertexFeature}};
const Names<InitScoring> kInits{{"vertex-score", InitScoring::kVertexScore}, {"dense", InitScoring::kDense}};
const Names<VertexScoreMinimizer> kMinimizers{{"bfgs", VertexScoreMinimizer::kBfgs},
                                              {"lm", VertexScoreMinimizer::kLevenbergMarquardt}};
const Names<PoseParameterization> kParams{{"pascal3d", PoseParameterization::kPascal3D},
                                          {"se3", PoseParameterization::kSe3}};
const Names<RobustLoss> kLosses{{"none", RobustLoss::kNone}, {"huber", RobustLoss::kHuber}, {"cauchy", RobustLoss::kCauchy}};

template <typename E>
E ParseEnum(const py::handle& v, const Names<E>& names, const std::string& field) {
  if (!py::isinstance<py::str>(v)) throw py::type_error("PoseEstimator: " + field + " must be a str");
  const auto s = v.cast<std::string>();
  std::string all;
  for (const auto& [n, e] : names) {
    if (s == n) return e;
    all += (all.empty() ? "" : ", ") + std::string(n);
  }
  throw py::value_error("PoseEstimator: " + field + " must be one of " + all + ", got '" + s + "'");
}
template <typename E>
std::string EnumName(E e, const Names<E>& names) {
  for (const auto& [n, x] : names)
    if (x == e) return n;
  return "unknown";
}

// Strict scalar conversions: a bool is not an int, an int is a float.
int AsInt(const py::handle& v, const std::string& field) {
  if (!py::isinstance<py::int_>(v) || py::isinstance<py::bool_>(v))
    throw py::type_error("PoseEstimator: " + field + " must be an int");
  return v.cast<int>();
}
double AsFloat(const py::handle& v, const std::string& field) {
  if (py::isinstance<py::bool_>(v) || !(py::isinstance<py::float_>(v) || py::isinstance<py::int_>(v)))
    throw py::type_error("PoseEstimator: " + field + " must be a float");
  return v.cast<double>();
}
bool AsBool(const py::handle& v, const std::string& field) {
  if (!py::isinstance<py::bool_>(v)) throw py::type_error("PoseEstimator: " + field + " must be a bool");
  return v.cast<bool>();
}
std::vector<double> AsFloats(const py::handle& v, const std::string& field) {
  if (!py::isinstance<py::sequence>(v) || py::isinstance<py::str>(v))
    throw py::type_error("PoseEstimator: " + field + " must be a sequence of floats");
  std::vector<double> out;
  for (const auto& x : v.cast<py::sequence>()) out.push_back(AsFloat(x, field));
  return out;
}

// Each keyword: how it sets the options, and how it reads back (for PoseEstimator.options).
struct Field {
  std::function<void(Options&, const py::handle&)> set;
  std::function<py::object(const Options&)> get;
};

#define DINEMO_INT(name, member) \
  {name, {[](Options& o, const py::handle& v) { o.member = AsInt(v, name); }, [](const Options& o) { return py::cast(o.member); }}}
#define DINEMO_FLOAT(name, member) \
  {name, {[](Options& o, const py::handle& v) { o.member = AsFloat(v, name); }, [](const Options& o) { return py::cast(o.member); }}}
#define DINEMO_BOOL(name, member) \
  {name, {[](Options& o, const py::handle& v) { o.member = AsBool(v, name); }, [](const Options& o) { return py::cast(o.member); }}}
#define DINEMO_ENUM(name, member, names)                                                   \
  {name,                                                                                   \
   {[](Options& o, const py::handle& v) { o.member = ParseEnum(v, names, name); },         \
    [](const Options& o) { return py::cast(EnumName(o.member, names)); }}}

const std::map<std::string, Field>& Fields() {
  static const std::map<std::string, Field> fields{
      DINEMO_ENUM("likelihood", likelihood.variant, kLikelihoods),
      DINEMO_FLOAT("kappa", likelihood.kappa),
      DINEMO_INT("num_azimuths", grid.num_azimuths),
      {"elevations_deg", {[](Options& o, const py::handle& v) { o.grid.elevations_deg = AsFloats(v, "elevations_deg"); },
                          [](const Options& o) { return py::cast(o.grid.elevations_deg); }}},
      {"thetas_deg", {[](Options& o, const py::handle& v) { o.grid.thetas_deg = AsFloats(v, "thetas_deg"); },
                      [](const Options& o) { return py::cast(o.grid.thetas_deg); }}},
      DINEMO_FLOAT("grid_distance", grid.distance),
      DINEMO_INT("num_refine", num_refine),
      DINEMO_ENUM("optimizer", optimizer, kOptimizers),
      DINEMO_ENUM("cost", cost, kCosts),
      DINEMO_ENUM("init_scoring", init_scoring, kInits),
      DINEMO_INT("pyramid_levels", pyramid_levels),
      DINEMO_INT("min_level_size", min_level_size),
      DINEMO_INT("init_level", init_level),
      DINEMO_INT("init_vertex_stride", init_vertex_stride),
      DINEMO_INT("level_iterations", level_iterations),
      DINEMO_BOOL("clamp_unmasked_gain", clamp_unmasked_gain),
      DINEMO_ENUM("vertex_score_minimizer", vertex_score_minimizer, kMinimizers),
      DINEMO_INT("dense_polish_iterations", dense_polish_iterations),
      DINEMO_BOOL("silhouette_polish", silhouette_polish),
      DINEMO_INT("polished_hypotheses", polished_hypotheses),
      DINEMO_INT("runner_up_stall_limit", runner_up_stall_limit),
      DINEMO_FLOAT("viewpoint_probe_degrees", viewpoint_probe_degrees),
      DINEMO_INT("viewpoint_probe_rounds", viewpoint_probe_rounds),
      DINEMO_FLOAT("distance_reset_factor", distance_reset_factor),
      DINEMO_INT("coarse_descent_steps", coarse_descent_steps),
      DINEMO_FLOAT("coarse_descent_degrees", coarse_descent_degrees),
      DINEMO_BOOL("refine_confusions", refine_confusions),
      DINEMO_ENUM("parameterization", parameterization, kParams),
      DINEMO_ENUM("robust_loss", robust_loss, kLosses),
      DINEMO_FLOAT("robust_scale", robust_scale),
      DINEMO_INT("max_iterations", max_iterations),
      DINEMO_BOOL("compute_covariance", compute_covariance),
      DINEMO_INT("num_threads", num_threads),
      DINEMO_FLOAT("visibility_rel_tol", visibility_rel_tol),
      DINEMO_FLOAT("adam_lr", adam.lr),
      DINEMO_FLOAT("adam_beta1", adam.beta1),
      DINEMO_FLOAT("adam_beta2", adam.beta2),
      DINEMO_FLOAT("adam_epsilon", adam.epsilon),
      DINEMO_INT("adam_steps", adam.steps),
      DINEMO_INT("adam_decay_every", adam.decay_every),
      DINEMO_FLOAT("adam_decay", adam.decay),
  };
  return fields;
}
#undef DINEMO_INT
#undef DINEMO_FLOAT
#undef DINEMO_BOOL
#undef DINEMO_ENUM

// The options from keyword arguments over the C++ defaults; unknown names raise TypeError, and
// values out of range raise dinemo.Error from Options::Check, naming the field.
Options MakeOptions(const py::kwargs& kw) {
  Options o;
  for (const auto& [k, v] : kw) {
    const auto name = k.cast<std::string>();
    const auto it = Fields().find(name);
    if (it == Fields().end()) throw py::type_error("PoseEstimator: unknown option '" + name + "'");
    it->second.set(o, v);
  }
  o.Check();
  return o;
}

py::dict OptionsDict(const Options& o) {
  py::dict d;
  for (const auto& [name, f] : Fields()) d[py::str(name)] = f.get(o);
  return d;
}

}  // namespace

void BindEstimate(py::module_& m) {
  py::class_<PoseEstimate>(m, "Estimate",
                           "A pose estimate: viewpoint angles in radians, distance in CAD units, score = -loss, "
                           "covariance = standard deviations of (azimuth, elevation, theta) in degrees (NaN when "
                           "not computed), status 'ok' or why the inputs did not determine the pose.")
      .def_property_readonly("azimuth", [](const PoseEstimate& e) { return e.viewpoint.azimuth; })
      .def_property_readonly("elevation", [](const PoseEstimate& e) { return e.viewpoint.elevation; })
      .def_property_readonly("theta", [](const PoseEstimate& e) { return e.viewpoint.theta; })
      .def_property_readonly("distance", [](const PoseEstimate& e) { return e.viewpoint.distance; })
      .def_readonly("viewpoint", &PoseEstimate::viewpoint)
      .def_readonly("score", &PoseEstimate::score)
      .def_readonly("loss", &PoseEstimate::loss)
      .def_property_readonly("covariance",
                             [](const PoseEstimate& e) {
                               return py::make_tuple(e.covariance[0], e.covariance[1], e.covariance[2]);
                             })
      .def_readonly("iterations", &PoseEstimate::iterations)
      .def_readonly("milliseconds", &PoseEstimate::milliseconds)
      .def_property_readonly("status", [](const PoseEstimate& e) { return std::string(ToString(e.status)); })
      .def_property_readonly("pose", [](const PoseEstimate& e) { return PoseMatrix(e.T_cam_obj); },
                             "T_cam_obj, 4x4 float64")
      .def("to_dict",
           [](const PoseEstimate& e) {
             py::dict d;
             d["azimuth"] = e.viewpoint.azimuth;
             d["elevation"] = e.viewpoint.elevation;
             d["theta"] = e.viewpoint.theta;
             d["distance"] = e.viewpoint.distance;
             d["score"] = e.score;
             d["loss"] = e.loss;
             d["covariance"] = py::make_tuple(e.covariance[0], e.covariance[1], e.covariance[2]);
             d["iterations"] = e.iterations;
             d["milliseconds"] = e.milliseconds;
             d["status"] = std::string(ToString(e.status));
             d["pose"] = PoseMatrix(e.T_cam_obj);
             return d;
           })
      .def("__repr__", [](const PoseEstimate& e) {
        return "Estimate(azimuth=" + std::to_string(e.viewpoint.azimuth) + ", elevation=" +
               std::to_string(e.viewpoint.elevation) + ", theta=" + std::to_string(e.viewpoint.theta) +
               ", distance=" + std::to_string(e.viewpoint.distance) + ", score=" + std::to_string(e.score) +
               ", status='" + std::string(ToString(e.status)) + "')";
      });

  py::class_<PyEstimator>(m, "PoseEstimator",
                          "Render-and-compare pose estimation of a neural mesh on a feature map. Options are keyword "
                          "arguments (PoseEstimator.option_names()); one call at a time per estimator (a second "
                          "thread is refused: use one estimator per thread).")
      .def(py::init([](const py::kwargs& kw) { return std::make_unique<PyEstimator>(MakeOptions(kw)); }))
      .def_property_readonly("options", [](const PyEstimator& e) { return OptionsDict(e.estimator.options()); })
      .def_static("option_names",
                  [] {
                    std::vector<std::string> names;
                    for (const auto& [n, f] : Fields()) names.push_back(n);
                    return names;
                  })
      .def(
          "estimate",
          [](PyEstimator& self, const NMesh& nmesh, const py::handle& features, PinholeCamerad camera,
             const py::handle& mask) {
            const auto f = CheckedArray<float>(features, "estimate: features", {-1, -1, -1});
            const int H = static_cast<int>(f.shape(0)), W = static_cast<int>(f.shape(1)), D = static_cast<int>(f.shape(2));
            if (D != nmesh.FeatureDim())
              throw py::value_error("estimate: features have D = " + std::to_string(D) + " but the neural mesh has " +
                                    std::to_string(nmesh.FeatureDim()));
            if (camera.width == 0 && camera.height == 0) {
              camera.width = W;
              camera.height = H;
            } else if (camera.width != W || camera.height != H) {
              throw py::value_error("estimate: camera: size " + std::to_string(camera.width) + "x" +
                                    std::to_string(camera.height) + " is not the feature map's " + std::to_string(W) +
                                    "x" + std::to_string(H));
            }
            camera.Check("estimate: camera");
            std::optional<std::vector<std::uint8_t>> m;
            if (!mask.is_none()) {
              const auto a = CheckedArray<std::uint8_t>(mask, "estimate: mask", {H, W});
              m.emplace(a.data(), a.data() + a.size());
            }
            std::unique_lock lock(self.busy, std::try_to_lock);
            if (!lock.owns_lock())
              throw std::runtime_error("estimate: this PoseEstimator is running in another thread; use one per thread");
            // The one copy of the call: FeatureMap owns its values (docs/python.md). The copy
            // checks that they are finite on the way.
            FeatureMap<float> map(H, W, D);
            if (!CopyAllFinite(f.data(), map.data(), static_cast<std::size_t>(f.size()))) map.Check("estimate: features");
            py::gil_scoped_release nogil;
            return self.estimator.Estimate(nmesh, map, camera, m ? &*m : nullptr);
          },
          py::arg("neural_mesh"), py::arg("features"), py::arg("camera"), py::arg("mask") = py::none(),
          "The pose of `neural_mesh` in a float32 C-contiguous (H, W, D) feature map seen by `camera` (in feature "
          "pixels; width = height = 0 takes the map's size). `mask`: optional (H, W) uint8, nonzero = object. "
          "The features are copied once into the C++ map; the GIL is released while estimating.")
      .def(
          "estimate_image",
          [](PyEstimator& self, const NMesh& nmesh, const py::handle& image, PinholeCamerad camera,
             PyExtractor& extractor, const py::handle& mask, bool allow_backbone_mismatch) {
            const auto img = CheckedImage(image, "estimate_image: image");
            const int H = static_cast<int>(img.shape(0)), W = static_cast<int>(img.shape(1));
            if (camera.width == 0 && camera.height == 0) {
              camera.width = W;
              camera.height = H;
            } else if (camera.width != W || camera.height != H) {
              throw py::value_error("estimate_image: camera: size " + std::to_string(camera.width) + "x" +
                                    std::to_string(camera.height) + " is not the image's " + std::to_string(W) + "x" +
                                    std::to_string(H));
            }
            camera.Check("estimate_image: camera");
            // A mesh that records no backbone (files older than identities) passes, as in the CLI.
            const std::string& current = extractor.any->Identity();
            if (!allow_backbone_mismatch && !nmesh.backbone.empty() && nmesh.backbone != current)
              Fail("estimate_image: the neural mesh was trained on backbone '", nmesh.backbone,
                   "' but the extractor is '", current, "'; pass allow_backbone_mismatch=True to compare them anyway");
            std::optional<py::array_t<std::uint8_t>> m;
            if (!mask.is_none()) m = CheckedArray<std::uint8_t>(mask, "estimate_image: mask", {H, W});
            std::unique_lock lock(self.busy, std::try_to_lock);
            if (!lock.owns_lock())
              throw std::runtime_error("estimate_image: this PoseEstimator is running in another thread; use one per thread");
            py::gil_scoped_release nogil;
            // What LoadFeatureInput does with an image: its features, the camera at their stride,
            // the mask brought to the map.
            const FeatureMap<float> map = extractor.Extract(ImageFromArray(img));
            CheckFinite(map, "estimate_image: the extractor's features");
            if (map.dim() != nmesh.FeatureDim())
              Fail("estimate_image: the extractor gives D = ", map.dim(), " but the neural mesh has ",
                   nmesh.FeatureDim());
            const PinholeCamerad fcam = camera.FeatureMap(map.stride());
            std::optional<std::vector<std::uint8_t>> fmask;
            if (m)
              fmask = MaskToFeatureMap(std::span<const std::uint8_t>(m->data(), static_cast<std::size_t>(m->size())),
                                       W, H, map.width(), map.height());
            return self.estimator.Estimate(nmesh, map, fcam, fmask ? &*fmask : nullptr);
          },
          py::arg("neural_mesh"), py::arg("image"), py::arg("camera"), py::arg("extractor"),
          py::arg("mask") = py::none(), py::arg("allow_backbone_mismatch") = false,
          "The pose of `neural_mesh` in an (H, W, 3) uint8 image through `extractor` (a dinemo.Extractor); "
          "`camera` in image pixels, `mask` an optional (H, W) uint8 image mask (nonzero = object). A mesh that "
          "records another backbone is refused unless allow_backbone_mismatch. The GIL is released except while "
          "a Python extractor runs.");
}

}  // namespace dinemo::python
