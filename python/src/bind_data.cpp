// Datasets in the interchange layout (records, their inputs at feature resolution), predictions
// files, pose evaluation, semantic correspondence and pose overlays.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <cstring>
#include <map>
#include <optional>

#include "common.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/correspond/semantic_correspondence.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/eval/draw.hpp"
#include "dinemo/eval/pose_evaluation.hpp"
#include "dinemo/features/mask.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/predictions_io.hpp"
#include "dinemo/io/record_input.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo::python {
namespace {

// A record's input at feature resolution, as LoadRecordInput gives it to every CLI command.
struct RecordInput {
  py::array features;  // (h, w, D) float32, owning the map's values
  int stride = 0;      // the map's stride (0: read from a .npy, unknown)
  PinholeCamerad camera;
  py::object mask;   // (h, w) uint8 0/1 or None
  py::object image;  // (H, W, 3) uint8 or None
};

const char* ConfusionName(PoseConfusion c) {
  switch (c) {
    case PoseConfusion::kCorrect: return "correct";
    case PoseConfusion::kFrontBack: return "front_back";
    case PoseConfusion::kLeftRight: return "left_right";
    case PoseConfusion::kFrontBackLeftRight: return "front_back_left_right";
    case PoseConfusion::kOther: return "other";
  }
  return "other";
}

py::dict AccuracyDict(const PoseAccuracy& a, const ConfusionShares& c) {
  py::dict d;
  d["count"] = a.count;
  d["failed"] = a.failed;
  d["acc_pi_6"] = a.acc_pi_6;
  d["acc_pi_18"] = a.acc_pi_18;
  d["median_deg"] = a.median_deg;
  d["front_back"] = c.front_back;
  d["left_right"] = c.left_right;
  d["front_back_left_right"] = c.front_back_left_right;
  d["other"] = c.other;
  return d;
}

// Predictions as PoseRecords: io.PosePrediction objects, or (id, Estimate) / (id, Viewpoint) pairs.
std::vector<PoseRecord> PoseRecords(const py::iterable& items, const std::string& what) {
  std::vector<PoseRecord> out;
  for (const auto& it : items) {
    if (py::isinstance<io::PosePrediction>(it)) {
      out.push_back(it.cast<const io::PosePrediction&>().ToPoseRecord());
    } else if (py::isinstance<PoseRecord>(it)) {
      out.push_back(it.cast<PoseRecord>());
    } else if (py::isinstance<py::tuple>(it) && py::len(it) == 2) {
      const auto t = it.cast<py::tuple>();
      PoseRecord r;
      r.id = t[0].cast<std::string>();
      if (py::isinstance<PoseEstimate>(t[1])) r.viewpoint = t[1].cast<const PoseEstimate&>().viewpoint;
      else r.viewpoint = t[1].cast<Pascal3DViewpointd>();
      out.push_back(std::move(r));
    } else {
      throw py::type_error(what + ": expected Prediction, PoseRecord or (id, Estimate | Viewpoint) items");
    }
  }
  return out;
}

py::array Points(const std::vector<Eigen::Vector2d>& p) {
  py::array_t<double> a({static_cast<py::ssize_t>(p.size()), py::ssize_t{2}});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t k = 0; k < p.size(); ++k) {
    v(k, 0) = p[k].x();
    v(k, 1) = p[k].y();
  }
  return a;
}

std::vector<Eigen::Vector2d> PointsFrom(const py::handle& obj, const std::string& what) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(1) != 2) throw py::value_error(what + ": expected an (K, 2) array of points");
  std::vector<Eigen::Vector2d> out;
  const auto v = a.unchecked<2>();
  for (py::ssize_t k = 0; k < a.shape(0); ++k) out.emplace_back(v(k, 0), v(k, 1));
  return out;
}

}  // namespace

void BindData(py::module_& m) {
  py::class_<DatasetRecord>(m, "Record", "One record of a dataset's annotations.jsonl (docs/formats.md).")
      .def_readonly("id", &DatasetRecord::id)
      .def_readonly("features", &DatasetRecord::features, "relative path of the .npy, or ''")
      .def_readonly("image", &DatasetRecord::image, "relative path of the image, or ''")
      .def_readonly("mask", &DatasetRecord::mask, "relative path of the mask, or ''")
      .def_readonly("has_pose", &DatasetRecord::has_pose)
      .def_property_readonly("viewpoint",
                             [](const DatasetRecord& r) -> py::object {
                               return r.has_pose ? py::cast(r.viewpoint) : py::none();
                             })
      .def_property_readonly("pose",
                             [](const DatasetRecord& r) -> py::object {
                               return r.has_pose ? py::object(PoseMatrix(r.T_cam_obj())) : py::none();
                             })
      .def_property_readonly("camera", &DatasetRecord::Camera,
                             "in the pixels of the record's feature map (or of its image when it has no map)")
      .def_readonly("level", &DatasetRecord::level)
      .def_property_readonly("bbox", [](const DatasetRecord& r) { return r.bbox; })
      .def("__repr__", [](const DatasetRecord& r) { return "Record(id='" + r.id + "')"; });

  py::class_<Dataset>(m, "Dataset", "A dataset folder in the interchange layout and its records.")
      .def_property_readonly("folder", [](const Dataset& d) { return d.folder.string(); })
      .def_readonly("records", &Dataset::records)
      .def("resolve", [](const Dataset& d, const std::string& rel) { return d.Resolve(rel).string(); })
      .def("__len__", [](const Dataset& d) { return d.records.size(); });

  m.def(
      "read_dataset",
      [](const std::filesystem::path& folder) {
        py::gil_scoped_release nogil;
        return io::ReadDataset(folder);
      },
      py::arg("folder"), "Reads DIR/annotations.jsonl (dinemo.Error names the line and field).");

  py::class_<RecordInput>(m, "RecordInput", "A record's input at feature resolution (load_record_input).")
      .def_readonly("features", &RecordInput::features, "(h, w, D) float32")
      .def_readonly("stride", &RecordInput::stride, "image pixels per feature pixel (0: a .npy's, unknown)")
      .def_readonly("camera", &RecordInput::camera, "the camera of the feature map, in feature pixels")
      .def_readonly("mask", &RecordInput::mask, "(h, w) uint8, 1 = object, or None")
      .def_readonly("image", &RecordInput::image, "(H, W, 3) uint8 with keep_image, else None");

  m.def(
      "load_record_input",
      [](const Dataset& ds, const DatasetRecord& r, PyExtractor* extractor, bool use_mask, bool require_image,
         bool keep_image) {
        io::FeatureInputOptions o;
        std::optional<ExtractorRef> ref;
        if (extractor) {
          ref.emplace(ExtractorRef{extractor});
          o.extract = [&ref](const ImageViewU8& image) { return ref->Extract(image); };
        }
        o.mask_to_features = &MaskToFeatureMap;
        o.use_mask = use_mask;
        o.require_image = require_image;
        o.keep_image = keep_image;
        io::FeatureInput in;
        {
          py::gil_scoped_release nogil;
          in = io::LoadRecordInput(ds, r, o);
        }
        RecordInput out;
        out.stride = in.features.stride();
        out.camera = in.feature_camera;
        const int h = in.features.height(), w = in.features.width();
        out.features = FeatureMapArray(std::move(in.features));
        out.mask = py::none();
        if (in.mask) {
          py::array_t<std::uint8_t> a({h, w});
          std::memcpy(a.mutable_data(), in.mask->data(), in.mask->size());
          out.mask = a;
        }
        out.image = py::none();
        if (in.image) {
          py::array_t<std::uint8_t> a({in.image->height, in.image->width, 3});
          std::memcpy(a.mutable_data(), in.image->pixels.data(), in.image->pixels.size());
          out.image = a;
        }
        return out;
      },
      py::arg("dataset"), py::arg("record"), py::arg("extractor") = py::none(), py::arg("use_mask") = true,
      py::arg("require_image") = false, py::arg("keep_image") = false,
      "The record's features (its .npy, or its image through `extractor`), the camera of the map and the mask "
      "brought to it: the input every CLI command reads for a record.");

  // --- predictions and evaluation -------------------------------------------------------------
  py::class_<PoseRecord>(m, "PoseRecord", "An image's pose: id, viewpoint (radians) and occlusion level.")
      .def(py::init([](std::string id, Pascal3DViewpointd vp, int level) { return PoseRecord{std::move(id), vp, level}; }),
           py::arg("id"), py::arg("viewpoint"), py::arg("level") = 0)
      .def_readonly("id", &PoseRecord::id)
      .def_readonly("viewpoint", &PoseRecord::viewpoint)
      .def_readonly("level", &PoseRecord::level);

  py::class_<io::PosePrediction>(m, "Prediction",
                                 "One line of a predictions .jsonl: id, viewpoint (radians), score, std_deg, "
                                 "iterations, time_ms, status.")
      .def(py::init([](std::string id, const PoseEstimate& e) {
             return io::PosePrediction{std::move(id), e.viewpoint, e.score,
                                       {e.covariance[0], e.covariance[1], e.covariance[2]}, e.iterations,
                                       e.milliseconds, std::string(ToString(e.status))};
           }),
           py::arg("id"), py::arg("estimate"), "The prediction `dinemo estimate` writes for an estimate.")
      .def_readonly("id", &io::PosePrediction::id)
      .def_readonly("viewpoint", &io::PosePrediction::viewpoint)
      .def_readonly("score", &io::PosePrediction::score)
      .def_readonly("std_deg", &io::PosePrediction::std_deg)
      .def_readonly("iterations", &io::PosePrediction::iterations)
      .def_readonly("time_ms", &io::PosePrediction::time_ms)
      .def_readonly("status", &io::PosePrediction::status)
      .def("to_json", [](const io::PosePrediction& p) { return io::SerializePrediction(p); });

  m.def(
      "read_predictions",
      [](const std::filesystem::path& path) {
        py::gil_scoped_release nogil;
        return io::ReadPredictions(path);
      },
      py::arg("path"));
  m.def(
      "write_predictions",
      [](const std::filesystem::path& path, const std::vector<io::PosePrediction>& p) {
        py::gil_scoped_release nogil;
        io::WritePredictions(path, p);
      },
      py::arg("path"), py::arg("predictions"), "Writes the .jsonl `dinemo estimate` writes, atomically.");
  m.def(
      "read_ground_truth",
      [](const std::filesystem::path& path, int level) {
        py::gil_scoped_release nogil;
        return io::ReadGroundTruth(path, level);
      },
      py::arg("path"), py::arg("level") = 0,
      "Ground-truth poses: annotations.jsonl, a dataset folder, or a folder of PASCAL3D+ .mat / NeMo .npz / "
      ".json files (`level` for those).");

  m.def(
      "evaluate_poses",
      [](const py::iterable& ground_truth, const py::iterable& predictions, bool allow_missing, double failed_error) {
        const auto gt = PoseRecords(ground_truth, "evaluate_poses: ground_truth");
        const auto pr = PoseRecords(predictions, "evaluate_poses: predictions");
        PoseEvaluationOptions o;
        o.allow_missing = allow_missing;
        o.accuracy.failed_error = failed_error;
        PoseEvaluation ev;
        {
          py::gil_scoped_release nogil;
          ev = EvaluatePoses(gt, pr, o);
        }
        py::dict d, levels;
        for (const auto& [level, acc] : ev.per_level) levels[py::int_(level)] = AccuracyDict(acc, ev.confusion_per_level.at(level));
        d["per_level"] = levels;
        d["overall"] = AccuracyDict(ev.overall, ev.confusion_overall);
        d["errors"] = py::array_t<double>(static_cast<py::ssize_t>(ev.errors.size()), ev.errors.data());
        d["levels"] = py::array_t<int>(static_cast<py::ssize_t>(ev.levels.size()), ev.levels.data());
        py::list conf;
        for (const auto c : ev.confusions) conf.append(ConfusionName(c));
        d["confusions"] = conf;
        d["missing"] = ev.missing;
        return d;
      },
      py::arg("ground_truth"), py::arg("predictions"), py::arg("allow_missing") = true,
      py::arg("failed_error") = PoseAccuracyOptions{}.failed_error,
      "Acc@pi/6, Acc@pi/18, MedErr and the flip shares per occlusion level and overall (what `dinemo evaluate` "
      "reports); errors in radians in ground-truth order (NaN = missing).");

  m.def(
      "accuracy_curve",
      [](const py::handle& errors, const std::vector<double>& thresholds_deg, double failed_error) {
        const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(errors);
        if (!a || a.ndim() != 1) throw py::value_error("accuracy_curve: errors must be a 1-D array of radians");
        PoseAccuracyOptions o;
        o.failed_error = failed_error;
        return AccuracyCurve(std::span<const double>(a.data(), static_cast<std::size_t>(a.size())), thresholds_deg, o);
      },
      py::arg("errors"), py::arg("thresholds_deg"), py::arg("failed_error") = PoseAccuracyOptions{}.failed_error,
      "The fraction of errors below each threshold (degrees).");

  // --- semantic correspondence ----------------------------------------------------------------
  py::class_<KeypointPair>(m, "KeypointPair", "An SPair-style pair file (pairs/*.json of an image dataset).")
      .def_readonly("id", &KeypointPair::id)
      .def_readonly("src_id", &KeypointPair::src_id)
      .def_readonly("trg_id", &KeypointPair::trg_id)
      .def_readonly("src_image", &KeypointPair::src_image)
      .def_readonly("trg_image", &KeypointPair::trg_image)
      .def_readonly("kps_names", &KeypointPair::kps_names)
      .def_property_readonly("src_kps", [](const KeypointPair& p) {
        std::vector<Eigen::Vector2d> v;
        for (const auto& k : p.src_kps) v.emplace_back(k[0], k[1]);
        return Points(v);
      })
      .def_property_readonly("trg_kps", [](const KeypointPair& p) {
        std::vector<Eigen::Vector2d> v;
        for (const auto& k : p.trg_kps) v.emplace_back(k[0], k[1]);
        return Points(v);
      })
      .def_readonly("src_bndbox", &KeypointPair::src_bndbox)
      .def_readonly("trg_bndbox", &KeypointPair::trg_bndbox);
  m.def(
      "read_keypoint_pair",
      [](const std::filesystem::path& path) {
        py::gil_scoped_release nogil;
        return io::ReadKeypointPair(path);
      },
      py::arg("path"));

  m.def(
      "transfer_points",
      [](const Mesh& mesh, const py::handle& src_pose, const PinholeCamerad& src_camera, const py::handle& trg_pose,
         const PinholeCamerad& trg_camera, const py::handle& points, int search_radius_px, double depth_rel_tol) {
        const Rigid3d Ts = PoseFromMatrix(src_pose, "transfer_points: src_pose");
        const Rigid3d Tt = PoseFromMatrix(trg_pose, "transfer_points: trg_pose");
        src_camera.Check("transfer_points: src_camera");
        trg_camera.Check("transfer_points: trg_camera");
        const auto pts = PointsFrom(points, "transfer_points: points");
        TransferOptions o;
        o.search_radius_px = search_radius_px;
        o.depth_rel_tol = depth_rel_tol;
        std::vector<Eigen::Vector2d> target;
        std::vector<std::uint8_t> on_mesh, visible;
        {
          py::gil_scoped_release nogil;
          const MeshTransfer t(mesh, Ts, src_camera, Tt, trg_camera, o);
          for (const auto& p : pts) {
            const auto r = t.Transfer(p);
            target.push_back(r.target);
            on_mesh.push_back(r.on_mesh);
            visible.push_back(r.visible_in_target);
          }
        }
        const auto n = static_cast<py::ssize_t>(pts.size());
        py::array_t<bool> a(n), b(n);
        for (py::ssize_t k = 0; k < n; ++k) {
          a.mutable_at(k) = on_mesh[static_cast<std::size_t>(k)];
          b.mutable_at(k) = visible[static_cast<std::size_t>(k)];
        }
        return py::make_tuple(Points(target), a, b);
      },
      py::arg("mesh"), py::arg("src_pose"), py::arg("src_camera"), py::arg("trg_pose"), py::arg("trg_camera"),
      py::arg("points"), py::arg("search_radius_px") = TransferOptions{}.search_radius_px,
      py::arg("depth_rel_tol") = TransferOptions{}.depth_rel_tol,
      "Semantic correspondence through the mesh (MeshTransfer): source points (K, 2) in source image pixels, "
      "lifted onto the mesh at src_pose and projected at trg_pose. Returns (targets (K, 2), on_mesh (K,), "
      "visible_in_target (K,)); a point off the mesh has NaN targets.");

  m.def(
      "nearest_feature_match",
      [](const py::handle& src, const py::handle& trg, const py::handle& points, int stride) {
        if (stride < 1) throw py::value_error("nearest_feature_match: stride must be >= 1");
        const auto s = FeatureMapFromArray(src, "nearest_feature_match: src", stride);
        const auto t = FeatureMapFromArray(trg, "nearest_feature_match: trg", stride);
        const auto pts = PointsFrom(points, "nearest_feature_match: points");
        std::vector<Eigen::Vector2d> out;
        {
          py::gil_scoped_release nogil;
          for (const auto& p : pts) out.push_back(NearestFeatureMatch(s, t, p, stride));
        }
        return Points(out);
      },
      py::arg("src_features"), py::arg("trg_features"), py::arg("points"), py::arg("stride"),
      "The raw-feature baseline: for each source point (image pixels) the centre of the most similar target "
      "feature pixel (cosine), in image pixels.");

  m.def(
      "pck",
      [](const py::handle& pred, const py::handle& truth, const std::array<double, 4>& bbox, double alpha) {
        PckCounter c{alpha};
        c.AddPair(PointsFrom(pred, "pck: pred"), PointsFrom(truth, "pck: truth"), bbox);
        return py::make_tuple(c.correct, c.points);
      },
      py::arg("pred"), py::arg("truth"), py::arg("bbox"), py::arg("alpha") = 0.1,
      "(correct, points) of one pair: a prediction is correct within alpha * max(box height, width) of the "
      "truth (bbox x1, y1, x2, y2 of the target); a NaN prediction never is.");

  // --- drawing --------------------------------------------------------------------------------
  m.def(
      "draw_pose",
      [](const py::handle& image, const Mesh& mesh, const py::handle& pose, const PinholeCamerad& camera,
         const py::handle& true_pose) {
        const auto img = CheckedImage(image, "draw_pose: image");
        const Rigid3d T = PoseFromMatrix(pose, "draw_pose: pose");
        std::optional<Rigid3d> T_true;
        if (!true_pose.is_none()) T_true = PoseFromMatrix(true_pose, "draw_pose: true_pose");
        PinholeCamerad cam = camera;
        const int H = static_cast<int>(img.shape(0)), W = static_cast<int>(img.shape(1));
        if (cam.width == 0 && cam.height == 0) {
          cam.width = W;
          cam.height = H;
        }
        if (cam.width != W || cam.height != H) throw py::value_error("draw_pose: camera: size is not the image's");
        cam.Check("draw_pose: camera");
        Canvas canvas(W, H, std::vector<std::uint8_t>(img.data(), img.data() + img.size()));
        {
          py::gil_scoped_release nogil;
          // The faces the pose sees as a wireframe, then the axes: truth dimmed, estimate bright.
          RasterBuffers raster;
          Rasterize(mesh, T, cam, RasterOptions{.barycentrics = false}, raster);
          std::vector<std::uint8_t> face_visible(static_cast<std::size_t>(mesh.NumFaces()), 0);
          for (const std::int32_t f : raster.face_id)
            if (f >= 0) face_visible[static_cast<std::size_t>(f)] = 1;
          DrawWireframe(canvas, mesh, T, cam, {80, 255, 255}, 0.45f, &face_visible);
          if (T_true) DrawAxes(canvas, *T_true, cam, 0.3, 0.45);
          DrawAxes(canvas, T, cam, 0.3, 1.0);
        }
        py::array_t<std::uint8_t> out({H, W, 3});
        std::memcpy(out.mutable_data(), canvas.rgb.data(), canvas.rgb.size());
        return out;
      },
      py::arg("image"), py::arg("mesh"), py::arg("pose"), py::arg("camera"), py::arg("true_pose") = py::none(),
      "A copy of the image with the mesh's visible wireframe at `pose` and its axes (and the true pose's "
      "axes, dimmed): the picture `dinemo overlay` draws.");
}

}  // namespace dinemo::python
