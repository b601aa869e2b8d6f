// Zero-shot training (DINeMo): CAD references, template features through any extractor,
// training images from an extractor or from precomputed maps, pseudo-labels and LearnNeuralMesh.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "common.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/textured_mesh.hpp"
#include "dinemo/features/mask.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/record_input.hpp"
#include "dinemo/render/textured_shading.hpp"
#include "dinemo/train/zero_shot.hpp"

namespace dinemo::python {
namespace {

using train::ZeroShotImage;

// Template features with the identity of the extractor that made them: the trained mesh records it.
struct PyTemplateFeatures {
  train::TemplateFeatures tf;
  std::string backbone;
};

// Strict keyword conversions, as PoseEstimator's options.
template <typename T>
T Kw(const py::kwargs& kw, const char* name, T fallback, std::vector<std::string>& used) {
  if (!kw.contains(name)) return fallback;
  used.emplace_back(name);
  const py::handle v = kw[name];
  if constexpr (std::is_same_v<T, bool>) {
    if (!py::isinstance<py::bool_>(v)) throw py::type_error(std::string(name) + " must be a bool");
  } else if constexpr (std::is_integral_v<T>) {
    if (!py::isinstance<py::int_>(v) || py::isinstance<py::bool_>(v))
      throw py::type_error(std::string(name) + " must be an int");
  } else if constexpr (std::is_floating_point_v<T>) {
    if (py::isinstance<py::bool_>(v) || !(py::isinstance<py::float_>(v) || py::isinstance<py::int_>(v)))
      throw py::type_error(std::string(name) + " must be a float");
  } else {
    if (!py::isinstance<py::str>(v)) throw py::type_error(std::string(name) + " must be a str");
  }
  return v.cast<T>();
}

void RefuseUnknown(const py::kwargs& kw, const std::vector<std::string>& used, const std::string& fn) {
  for (const auto& [k, v] : kw) {
    const auto name = k.cast<std::string>();
    if (std::find(used.begin(), used.end(), name) == used.end())
      throw py::type_error(fn + ": unknown option '" + name + "'");
  }
}

// The pseudo-label options, named as `dinemo train`'s flags.
train::PseudoLabelOptions PseudoOptions(const py::kwargs& kw, std::vector<std::string>& used) {
  train::PseudoLabelOptions o;
  o.num_azimuth_bins = Kw<int>(kw, "bins", o.num_azimuth_bins, used);
  o.invisible_penalty = static_cast<float>(Kw<double>(kw, "penalty", o.invisible_penalty, used));
  o.mirror_complete = Kw<bool>(kw, "mirror", o.mirror_complete, used);
  o.max_opposite_vote = static_cast<float>(Kw<double>(kw, "max_opposite_vote", o.max_opposite_vote, used));
  o.rematch_ambiguous = Kw<bool>(kw, "rematch", o.rematch_ambiguous, used);
  o.min_score = static_cast<float>(Kw<double>(kw, "min_score", o.min_score, used));
  o.max_mirror_mismatch = Kw<double>(kw, "max_mirror_mismatch", o.max_mirror_mismatch, used);
  return o;
}

py::object MaskArray(const std::vector<std::uint8_t>& m, int h, int w) {
  if (m.empty()) return py::none();
  py::array_t<std::uint8_t> a({h, w});
  std::memcpy(a.mutable_data(), m.data(), m.size());
  return a;
}

ZeroShotImage FromFeatures(const py::handle& features, const PinholeCamerad& camera, int stride, const py::handle& mask,
                           const py::handle& pose, std::string id) {
  if (stride < 1) throw py::value_error("TrainingImage: stride must be >= 1, got " + std::to_string(stride));
  ZeroShotImage z;
  z.id = std::move(id);
  z.features = FeatureMapFromArray(features, "TrainingImage: features", stride);
  camera.Check("TrainingImage: camera");
  z.camera = camera;
  const PinholeCamerad fcam = camera.FeatureMap(stride);
  if (fcam.width != z.features.width() || fcam.height != z.features.height())
    throw py::value_error("TrainingImage: a " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                          " camera at stride " + std::to_string(stride) + " has a " + std::to_string(fcam.width) + "x" +
                          std::to_string(fcam.height) + " feature map, the features are " +
                          std::to_string(z.features.width()) + "x" + std::to_string(z.features.height()));
  if (!mask.is_none()) z.mask = MaskFromArray(mask, "TrainingImage: mask", z.features.height(), z.features.width());
  if (!pose.is_none()) z.T_cam_obj = PoseFromMatrix(pose, "TrainingImage: pose");
  return z;
}

py::dict LabelsDict(const train::PseudoLabels& l) {
  py::dict d;
  const auto N = static_cast<py::ssize_t>(l.scores.size());
  py::array_t<float> pos({N, py::ssize_t{2}});
  std::memcpy(pos.mutable_data(), l.positions.data(), l.positions.size() * sizeof(float));
  d["positions"] = pos;
  d["scores"] = py::array_t<float>(N, l.scores.data());
  py::array_t<bool> mirrored(N);
  for (py::ssize_t i = 0; i < N; ++i)
    mirrored.mutable_at(i) = !l.mirrored.empty() && l.mirrored[static_cast<std::size_t>(i)];
  d["mirrored"] = mirrored;
  d["patch_vertex"] = py::array_t<std::int32_t>(static_cast<py::ssize_t>(l.patch_vertex.size()), l.patch_vertex.data());
  d["voted_bin"] = l.voted_bin;
  d["orientation_ambiguous"] = l.orientation_ambiguous;
  d["vote_overruled"] = l.vote_overruled;
  d["bin_votes"] = l.bin_votes;
  d["num_labelled"] = l.NumLabelled();
  return d;
}

}  // namespace

void BindTrain(py::module_& m) {
  py::class_<TexturedMesh, std::shared_ptr<TexturedMesh>>(
      m, "TexturedMesh",
      "A CAD model with its appearance (vertex colours, materials, textures): a reference of the category that "
      "the template views render. TexturedMesh(mesh) has none (renders shaded white).")
      .def(py::init([](const Mesh& mesh) { return std::make_shared<TexturedMesh>(TexturedMesh{mesh, {}, {}, {}, {}, {}}); }),
           py::arg("mesh"))
      .def_property_readonly("mesh", [](const TexturedMesh& t) { return t.mesh; })
      .def_property_readonly("has_appearance", &TexturedMesh::HasAppearance);
  m.def(
      "read_textured_mesh",
      [](const std::filesystem::path& path) {
        py::gil_scoped_release nogil;
        return std::make_shared<TexturedMesh>(io::ReadTexturedMesh(path));
      },
      py::arg("path"), "OFF (vertex colours), OBJ + MTL (Kd, map_Kd), glTF/GLB (base colour, textures, COLOR_0).");

  m.def("default_template_views", &train::DefaultTemplateViews, py::arg("num_azimuths") = 12,
        "The template views: num_azimuths azimuths x elevations {0, 15, 30} degrees, theta 0, distance 5.");

  py::class_<PyTemplateFeatures, std::shared_ptr<PyTemplateFeatures>>(
      m, "TemplateFeatures",
      "Per-view vertex features of the template (build_template_features), with the identity of the extractor.")
      .def_property_readonly("views", [](const PyTemplateFeatures& t) { return t.tf.views; })
      .def_property_readonly("num_views", [](const PyTemplateFeatures& t) { return t.tf.NumViews(); })
      .def_property_readonly("num_vertices", [](const PyTemplateFeatures& t) { return t.tf.num_vertices; })
      .def_property_readonly("dim", [](const PyTemplateFeatures& t) { return t.tf.Dim(); })
      .def_property_readonly("backbone", [](const PyTemplateFeatures& t) { return t.backbone; })
      .def_property_readonly("features",
                             [](py::object self) {
                               const auto& t = self.cast<const PyTemplateFeatures&>().tf;
                               return ReadOnlyView(t.features.data(), {t.features.rows(), t.features.cols()}, self);
                             },
                             "(V * N, D) float32, row v * N + i = vertex i in view v (zero where not visible)")
      .def_property_readonly("visible",
                             [](py::object self) {
                               const auto& t = self.cast<const PyTemplateFeatures&>().tf;
                               return ReadOnlyView(t.visible.data(),
                                                   {static_cast<py::ssize_t>(t.NumViews()), t.num_vertices}, self);
                             })
      .def_property_readonly("mirror", [](const PyTemplateFeatures& t) { return t.tf.mirror; });

  m.def(
      "build_template_features",
      [](const Mesh& templ, const PinholeCamerad& camera, PyExtractor& extractor,
         std::optional<std::vector<std::shared_ptr<TexturedMesh>>> references,
         std::optional<std::vector<Pascal3DViewpointd>> views) {
        camera.Check("build_template_features: camera");
        std::vector<std::shared_ptr<TexturedMesh>> refs;
        if (references) refs = *references;
        // Without references the template itself is rendered, shaded and untextured.
        if (refs.empty()) refs.push_back(std::make_shared<TexturedMesh>(TexturedMesh{templ, {}, {}, {}, {}, {}}));
        for (const auto& r : refs)
          if (!r) throw py::type_error("build_template_features: a reference is None");
        const auto v = views ? *views : train::DefaultTemplateViews(12);
        auto out = std::make_shared<PyTemplateFeatures>();
        out->backbone = extractor.any->Identity();
        py::gil_scoped_release nogil;
        std::vector<TexturedMeshRenderer> renderers;
        for (const auto& r : refs) renderers.emplace_back(*r);
        ExtractorRef e{&extractor};
        out->tf = train::BuildTemplateFeatures(templ, v, camera, e, std::span<TexturedMeshRenderer>(renderers));
        return out;
      },
      py::arg("template"), py::arg("camera"), py::arg("extractor"), py::arg("references") = py::none(),
      py::arg("views") = py::none(),
      "Renders every reference (TexturedMesh; default: the template, shaded) from every view (default "
      "default_template_views(12)) with `camera` (image pixels), extracts the renderings' features and keeps "
      "each visible template vertex's feature: what `dinemo train --reference` builds.");

  py::class_<ZeroShotImage>(m, "TrainingImage",
                            "One unlabeled training image at feature resolution: features, the camera of the image "
                            "(pixels), an optional mask (1 = object) and true pose (for the oracle and for "
                            "measuring labels).")
      .def(py::init(&FromFeatures), py::arg("features"), py::arg("camera"), py::arg("stride"),
           py::arg("mask") = py::none(), py::arg("pose") = py::none(), py::arg("id") = "",
           "From precomputed features: float32 (h, w, D) C-contiguous (copied), `camera` in image pixels whose "
           "FeatureMap(stride) has the map's size, `mask` (h, w) uint8 nonzero = object, `pose` a 4x4 T_cam_obj.")
      .def_static(
          "from_image",
          [](const py::handle& image, PinholeCamerad camera, PyExtractor& extractor, const py::handle& mask,
             const py::handle& pose, std::string id) {
            const auto img = CheckedImage(image, "TrainingImage.from_image: image");
            const int H = static_cast<int>(img.shape(0)), W = static_cast<int>(img.shape(1));
            if (camera.width == 0 && camera.height == 0) {
              camera.width = W;
              camera.height = H;
            } else if (camera.width != W || camera.height != H) {
              throw py::value_error("TrainingImage.from_image: camera: size is not the image's");
            }
            camera.Check("TrainingImage.from_image: camera");
            std::optional<py::array_t<std::uint8_t>> m;
            if (!mask.is_none()) m = CheckedArray<std::uint8_t>(mask, "TrainingImage.from_image: mask", {H, W});
            ZeroShotImage z;
            z.id = std::move(id);
            z.camera = camera;
            if (!pose.is_none()) z.T_cam_obj = PoseFromMatrix(pose, "TrainingImage.from_image: pose");
            py::gil_scoped_release nogil;
            z.features = extractor.Extract(ImageFromArray(img));
            CheckFinite(z.features, "TrainingImage.from_image: the extractor's features");
            if (m)
              z.mask = MaskToFeatureMap(std::span<const std::uint8_t>(m->data(), static_cast<std::size_t>(m->size())),
                                        W, H, z.features.width(), z.features.height());
            return z;
          },
          py::arg("image"), py::arg("camera"), py::arg("extractor"), py::arg("mask") = py::none(),
          py::arg("pose") = py::none(), py::arg("id") = "",
          "From an (H, W, 3) uint8 image through `extractor`; `mask` at image resolution (nonzero = object).")
      .def_static(
          "from_record",
          [](const Dataset& ds, const DatasetRecord& r, PyExtractor& extractor, bool use_mask) {
            io::FeatureInputOptions o;
            ExtractorRef ref{&extractor};
            o.extract = [&ref](const ImageViewU8& image) { return ref.Extract(image); };
            o.mask_to_features = &MaskToFeatureMap;
            o.use_mask = use_mask;
            o.require_image = true;
            py::gil_scoped_release nogil;
            // The image of a record as `dinemo train` reads it (features from its pixels).
            auto in = io::LoadRecordInput(ds, r, o);
            ZeroShotImage z;
            z.id = r.id;
            z.camera = r.Camera();
            z.features = std::move(in.features);
            if (in.mask) z.mask = std::move(*in.mask);
            if (r.has_pose) z.T_cam_obj = r.T_cam_obj();
            return z;
          },
          py::arg("dataset"), py::arg("record"), py::arg("extractor"), py::arg("use_mask") = true,
          "The record's image (and mask, and pose when it has one) through `extractor`.")
      .def_readonly("id", &ZeroShotImage::id)
      .def_readonly("camera", &ZeroShotImage::camera)
      .def_property_readonly("stride", [](const ZeroShotImage& z) { return z.features.stride(); })
      .def_property_readonly("features",
                             [](py::object self) {
                               const auto& f = self.cast<const ZeroShotImage&>().features;
                               return ReadOnlyView(f.data(), {f.height(), f.width(), f.dim()}, self);
                             })
      .def_property_readonly("mask",
                             [](const ZeroShotImage& z) {
                               return MaskArray(z.mask, z.features.height(), z.features.width());
                             })
      .def_property_readonly("pose", [](const ZeroShotImage& z) -> py::object {
        return z.T_cam_obj ? py::object(PoseMatrix(*z.T_cam_obj)) : py::none();
      });

  m.def(
      "pseudo_labels",
      [](const PyTemplateFeatures& tf, const ZeroShotImage& image, bool bidirectional, const py::kwargs& kw) {
        std::vector<std::string> used;
        auto o = PseudoOptions(kw, used);
        RefuseUnknown(kw, used, "pseudo_labels");
        o.bidirectional = bidirectional;
        if (tf.tf.Dim() != image.features.dim())
          throw py::value_error("pseudo_labels: the template features have D = " + std::to_string(tf.tf.Dim()) +
                                ", the image's " + std::to_string(image.features.dim()));
        train::PseudoLabels labels;
        {
          py::gil_scoped_release nogil;
          const train::PseudoLabeller labeller(tf.tf, o);
          train::PseudoLabelWorkspace ws;
          labels = labeller.Label(image.features, image.mask.empty() ? nullptr : &image.mask, ws);
        }
        return LabelsDict(labels);
      },
      py::arg("template_features"), py::arg("image"), py::arg("bidirectional") = true,
      "Per-vertex pseudo-labels of one image: positions (N, 2) image pixels (NaN: unmatched), scores, mirrored, "
      "patch_vertex, voted_bin, orientation_ambiguous, vote_overruled, bin_votes. Options: bins, penalty, mirror, "
      "max_opposite_vote, rematch, min_score, max_mirror_mismatch.");

  m.def(
      "measure_pseudo_labels",
      [](const std::vector<ZeroShotImage>& images, const Mesh& templ, const PyTemplateFeatures& tf,
         double tolerance_px, const py::kwargs& kw) {
        std::vector<std::string> used;
        const auto o = PseudoOptions(kw, used);
        RefuseUnknown(kw, used, "measure_pseudo_labels");
        train::LabelQualityReport q;
        {
          py::gil_scoped_release nogil;
          q = train::MeasurePseudoLabels(images, templ, tf.tf, o, tolerance_px);
        }
        const auto acc = [](const train::PseudoLabelQuality& x) { return x.Accuracy(); };
        py::dict d;
        d["raw"] = acc(q.raw);
        d["bidirectional"] = acc(q.bidirectional);
        d["raw_side_views"] = acc(q.raw_side);
        d["bidirectional_side_views"] = acc(q.bidirectional_side);
        d["images"] = q.images;
        d["side_view_images"] = q.side_images;
        d["vote_correct_bin"] = q.vote_correct;
        d["vote_adjacent_bin"] = q.vote_adjacent;
        d["vote_opposite_bin"] = q.vote_flipped;
        d["vote_ambiguous"] = q.vote_ambiguous;
        d["vote_ambiguous_opposite_bin"] = q.vote_ambiguous_flipped;
        d["vote_overruled"] = q.vote_overruled;
        d["mirrored"] = q.bidirectional.mirrored;
        d["mirrored_close"] = q.bidirectional.mirrored_close;
        return d;
      },
      py::arg("images"), py::arg("template"), py::arg("template_features"), py::arg("tolerance_px") = 8.0,
      "Raw vs bidirectional pseudo-labels against the images' true poses (images without one are skipped): the "
      "fractions within tolerance_px, the orientation vote's bins, as `dinemo train` reports them in train.json.");

  m.def(
      "learn_neural_mesh",
      [](const std::vector<ZeroShotImage>& images, const Mesh& templ, const PyTemplateFeatures& tf,
         const std::string& labels, const std::string& category, const py::object& on_step, const py::kwargs& kw) {
        std::vector<std::string> used;
        train::ZeroShotOptions o;
        o.labels = train::ParseLabelSource(labels);
        o.pseudo = PseudoOptions(kw, used);
        o.training.epochs = Kw<int>(kw, "epochs", o.training.epochs, used);
        o.training.batch_size = Kw<int>(kw, "batch", o.training.batch_size, used);
        o.training.adam.learning_rate = Kw<double>(kw, "lr", o.training.adam.learning_rate, used);
        o.training.loss.num_threads = Kw<int>(kw, "threads", o.training.loss.num_threads, used);
        o.num_background = Kw<int>(kw, "background", o.num_background, used);
        o.background_per_image = Kw<int>(kw, "background_per_image", o.background_per_image, used);
        const auto seed = Kw<long long>(kw, "seed", o.seed, used);
        if (seed < 0 || seed > 0xFFFFFFFFLL) throw py::value_error("learn_neural_mesh: seed must be in 0..2^32-1");
        o.seed = static_cast<std::uint32_t>(seed);
        o.training.seed = o.seed;
        if (images.empty()) throw py::value_error("learn_neural_mesh: no images");
        // NeMo's 48 px exclusion radius at 672 px width, scaled to the images (dinemo train's rule).
        o.training.loss.exclusion_radius_px =
            Kw<double>(kw, "exclusion_radius_px", 48.0 * images.front().camera.width / 672.0, used);
        RefuseUnknown(kw, used, "learn_neural_mesh");
        o.Check();
        if (!on_step.is_none() && !PyCallable_Check(on_step.ptr()))
          throw py::type_error("learn_neural_mesh: on_step must be callable or None");
        for (const auto& im : images)
          if (im.features.dim() != tf.tf.Dim())
            throw py::value_error("learn_neural_mesh: image '" + im.id + "' has D = " +
                                  std::to_string(im.features.dim()) + ", the template features " +
                                  std::to_string(tf.tf.Dim()));
        // Each step goes back to Python only for on_step (and for Ctrl-C); the rest runs without the GIL.
        const auto step = [&on_step](const train::TrainingStep& s) {
          py::gil_scoped_acquire gil;
          if (PyErr_CheckSignals() != 0) throw py::error_already_set();
          if (on_step.is_none()) return true;
          py::dict d;
          d["step"] = s.step;
          d["epoch"] = s.epoch;
          d["loss"] = s.terms.loss;
          d["cross_entropy"] = s.terms.cross_entropy;
          d["clutter_similarity"] = s.terms.clutter_similarity;
          d["num_positives"] = s.terms.num_positives;
          const py::object go = on_step(d);
          const int truth = go.is_none() ? 1 : PyObject_IsTrue(go.ptr());
          if (truth < 0) throw py::error_already_set();
          return truth == 1;
        };
        NMesh nm;
        {
          py::gil_scoped_release nogil;
          nm = train::LearnNeuralMesh(images, templ, tf.tf, o, step, category);
        }
        nm.backbone = tf.backbone;
        return nm;
      },
      py::arg("images"), py::arg("template"), py::arg("template_features"), py::arg("labels") = "bidirectional",
      py::arg("category") = "object", py::arg("on_step") = py::none(),
      "Learns a neural mesh zero-shot: labels from the template features (bidirectional, raw), the true poses "
      "(oracle) or none (baseline), then part-contrastive training. Options as `dinemo train`'s flags: epochs, "
      "batch, lr, background, bins, penalty, mirror, max_opposite_vote, rematch, threads, seed, and background_per_image, "
      "exclusion_radius_px (default 48 * width / 672 of the first image), min_score. on_step(dict) is called "
      "after every optimiser step (False stops). The mesh records the template features' backbone.");
}

}  // namespace dinemo::python
