// Feature extractors: any Python callable image -> (h, w, D) float32 as a FeatureExtractor, the
// built-in classical extractor, masks at feature resolution, images from and to files.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <utility>

#include "common.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/features/mask.hpp"
#include "dinemo/io/image_io.hpp"

namespace dinemo::python {

void CheckFinite(const FeatureMap<float>& map, const std::string& what) {
  const Eigen::Map<const Eigen::ArrayXf> values(map.data(), static_cast<Eigen::Index>(map.values().size()));
  if (!values.allFinite()) map.Check(what);
}

bool CopyAllFinite(const float* src, float* dst, std::size_t n) {
  std::uint32_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, src + i, sizeof bits);
    std::memcpy(dst + i, &bits, sizeof bits);
    bad |= static_cast<std::uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
  }
  return bad == 0;
}

py::array FeatureMapArray(FeatureMap<float>&& map) {
  auto* owned = new FeatureMap<float>(std::move(map));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<FeatureMap<float>*>(p); });
  return py::array_t<float>({owned->height(), owned->width(), owned->dim()}, owned->data(), free_when_done);
}

FeatureMap<float> FeatureMapFromArray(const py::handle& obj, const std::string& what, int stride) {
  const auto f = CheckedArray<float>(obj, what, {-1, -1, -1});
  if (f.shape(0) == 0 || f.shape(1) == 0 || f.shape(2) == 0)
    throw py::value_error(what + ": the feature map is empty, shape " + std::string(py::str(f.attr("shape"))));
  FeatureMap<float> map(static_cast<int>(f.shape(0)), static_cast<int>(f.shape(1)), static_cast<int>(f.shape(2)),
                        stride);
  if (!CopyAllFinite(f.data(), map.data(), static_cast<std::size_t>(f.size()))) map.Check(what);
  return map;
}

std::vector<std::uint8_t> MaskFromArray(const py::handle& obj, const std::string& what, int height, int width) {
  const auto a = CheckedArray<std::uint8_t>(obj, what, {height, width});
  std::vector<std::uint8_t> m(a.data(), a.data() + a.size());
  for (auto& v : m) v = v != 0;
  return m;
}

py::array_t<std::uint8_t> CheckedImage(const py::handle& obj, const std::string& what) {
  auto a = CheckedArray<std::uint8_t>(obj, what, {-1, -1, 3});
  if (a.shape(0) == 0 || a.shape(1) == 0) throw py::value_error(what + ": the image is empty");
  return a;
}

ImageViewU8 ImageFromArray(const py::array_t<std::uint8_t>& arr) {
  return {std::span<const std::uint8_t>(arr.data(), static_cast<std::size_t>(arr.size())),
          static_cast<int>(arr.shape(0)), static_cast<int>(arr.shape(1))};
}

namespace {

// A Python callable image -> features as a FeatureExtractor. Extract is called without the GIL
// (the library's heavy calls release it) and takes it for the call into Python only; the
// callable's result is checked and copied once into the FeatureMap.
class CallbackExtractor {
 public:
  CallbackExtractor(py::object fn, int stride, int dim) : fn_(std::move(fn)), stride_(stride), dim_(dim) {}
  CallbackExtractor(const CallbackExtractor&) = delete;
  CallbackExtractor& operator=(const CallbackExtractor&) = delete;
  ~CallbackExtractor() {
    py::gil_scoped_acquire gil;
    fn_ = py::object();
  }

  FeatureMap<float> Extract(const ImageViewU8& image) {
    const int H = image.height, W = image.width;
    py::gil_scoped_acquire gil;
    // A fresh array per call: the callable may keep it.
    py::array_t<std::uint8_t> arr({H, W, 3});
    std::memcpy(arr.mutable_data(), image.data.data(), static_cast<std::size_t>(H) * W * 3);
    const py::object out = fn_(arr);
    const std::string what = "extractor: the callable's result";
    if (!py::isinstance<py::array>(out))
      throw py::type_error(what + ": expected a numpy.ndarray (a torch tensor: .detach().cpu().numpy()), got " +
                           std::string(py::str(py::type::handle_of(out).attr("__name__"))));
    const auto a = py::reinterpret_borrow<py::array>(out);
    if (!a.dtype().is(py::dtype::of<float>()) &&
        !(a.dtype().kind() == 'f' && a.dtype().itemsize() == 4 && a.dtype().attr("isnative").cast<bool>()))
      throw py::type_error(what + ": expected dtype float32, got " + a.dtype().attr("name").cast<std::string>());
    if (a.ndim() != 3)
      throw py::value_error(what + ": expected 3 dimensions (h, w, D), got " + std::to_string(a.ndim()));
    const int h = static_cast<int>(a.shape(0)), w = static_cast<int>(a.shape(1)), D = static_cast<int>(a.shape(2));
    if (h != H / stride_ || w != W / stride_)
      throw py::value_error(what + ": a " + std::to_string(H) + "x" + std::to_string(W) + " image at stride " +
                            std::to_string(stride_) + " needs a map of " + std::to_string(H / stride_) + "x" +
                            std::to_string(W / stride_) + " (floor of the size / stride), got " +
                            std::to_string(h) + "x" + std::to_string(w));
    if (D < 1) throw py::value_error(what + ": the feature dimension is 0");
    if (dim_ == 0) dim_ = D;
    if (D != dim_)
      throw py::value_error(what + ": D = " + std::to_string(D) + ", but the extractor's dim is " +
                            std::to_string(dim_));
    // Any strides: the one copy makes it C-contiguous (e.g. a permuted torch tensor's numpy view).
    const auto c = py::array_t<float, py::array::c_style>::ensure(a);
    if (!c) throw py::value_error(what + ": the array could not be made C-contiguous");
    std::vector<float> values(c.data(), c.data() + c.size());
    return FeatureMap<float>(h, w, D, std::move(values), stride_);
  }
  [[nodiscard]] int Stride() const { return stride_; }
  [[nodiscard]] int Dim() const { return dim_; }

 private:
  py::object fn_;
  int stride_;
  int dim_;  // 0 until the first call when not given
};

std::string DefaultIdentity(const py::handle& fn) {
  py::object name = py::getattr(fn, "__qualname__", py::none());
  if (name.is_none()) name = py::type::handle_of(fn).attr("__qualname__");
  return "python:" + name.cast<std::string>();
}

std::shared_ptr<PyExtractor> MakeClassical() {
  auto e = std::make_shared<ClassicalExtractor>();
  auto x = std::make_shared<PyExtractor>();
  // The CLI's identity of --backbone classical (a mesh trained by either is accepted by both).
  x->any = std::make_shared<AnyExtractor>(
      e, "classical:stride=" + std::to_string(e->Stride()) + ":dim=" + std::to_string(e->Dim()));
  x->serial = true;
  return x;
}

}  // namespace

void BindFeatures(py::module_& m) {
  py::class_<PyExtractor, std::shared_ptr<PyExtractor>>(
      m, "Extractor",
      "A feature extractor: an RGB image (H, W, 3) uint8 -> an (H // stride, W // stride, D) float32 map. "
      "Extractor(fn, stride, dim=0, identity=None) wraps any Python callable (a torch.nn.Module in a function "
      "that returns numpy); classical_extractor() is the built-in one. The identity is what a trained neural "
      "mesh records as its backbone.")
      .def(py::init([](py::object fn, int stride, int dim, std::optional<std::string> identity) {
             if (!PyCallable_Check(fn.ptr())) throw py::type_error("Extractor: fn must be callable");
             if (stride < 1) throw py::value_error("Extractor: stride must be >= 1, got " + std::to_string(stride));
             if (dim < 0) throw py::value_error("Extractor: dim must be >= 0 (0: from the first map), got " +
                                                std::to_string(dim));
             std::string id = identity ? *identity : DefaultIdentity(fn);
             if (id.empty()) throw py::value_error("Extractor: the identity is empty");
             auto x = std::make_shared<PyExtractor>();
             x->any = std::make_shared<AnyExtractor>(std::make_shared<CallbackExtractor>(std::move(fn), stride, dim),
                                                     std::move(id));
             return x;
           }),
           py::arg("fn"), py::arg("stride"), py::arg("dim") = 0, py::arg("identity") = py::none())
      .def_property_readonly("stride", [](const PyExtractor& e) { return e.any->Stride(); })
      .def_property_readonly("dim", [](const PyExtractor& e) { return e.any->Dim(); },
                             "D (0 for a callable without a given dim until its first map)")
      .def_property_readonly("identity", [](const PyExtractor& e) { return e.any->Identity(); })
      .def(
          "extract",
          [](PyExtractor& e, const py::handle& image) {
            const auto img = CheckedImage(image, "extract: image");
            FeatureMap<float> map;
            {
              py::gil_scoped_release nogil;
              map = e.Extract(ImageFromArray(img));
            }
            return FeatureMapArray(std::move(map));
          },
          py::arg("image"),
          "The (h, w, D) float32 map of an (H, W, 3) uint8 C-contiguous image (the GIL is released, a "
          "callable takes it back).")
      .def("__call__",
           [](py::object self, const py::handle& image) { return self.attr("extract")(image); }, py::arg("image"))
      .def("__repr__", [](const PyExtractor& e) {
        return "Extractor(identity='" + e.any->Identity() + "', stride=" + std::to_string(e.any->Stride()) +
               ", dim=" + std::to_string(e.any->Dim()) + ")";
      });

  m.def("classical_extractor", &MakeClassical,
        "The built-in classical extractor (stride 8, D = 128): the CLI's --backbone classical, the same identity.");

  m.def(
      "mask_to_feature_map",
      [](const py::handle& mask, int fw, int fh) {
        const auto a = CheckedArray<std::uint8_t>(mask, "mask_to_feature_map: mask", {-1, -1});
        std::vector<std::uint8_t> out = MaskToFeatureMap(
            std::span<const std::uint8_t>(a.data(), static_cast<std::size_t>(a.size())), static_cast<int>(a.shape(1)),
            static_cast<int>(a.shape(0)), fw, fh);
        py::array_t<std::uint8_t> r({fh, fw});
        std::memcpy(r.mutable_data(), out.data(), out.size());
        return r;
      },
      py::arg("mask"), py::arg("width"), py::arg("height"),
      "An (H, W) uint8 mask (nonzero = object) at a width x height feature map (1 = object): as is when the "
      "sizes agree, else the image of a stride-s map, a feature pixel being object when half of its s x s "
      "pixels are.");

  m.def(
      "read_image",
      [](const std::filesystem::path& path, int channels) {
        if (channels != 1 && channels != 3)
          throw py::value_error("read_image: channels must be 1 or 3, got " + std::to_string(channels));
        io::Image img;
        {
          py::gil_scoped_release nogil;
          img = io::ReadImage(path, channels);
        }
        auto* owned = new std::vector<std::uint8_t>(std::move(img.pixels));
        py::capsule free_when_done(owned, [](void* p) { delete static_cast<std::vector<std::uint8_t>*>(p); });
        if (channels == 1)
          return py::array_t<std::uint8_t>({img.height, img.width}, owned->data(), free_when_done);
        return py::array_t<std::uint8_t>({img.height, img.width, 3}, owned->data(), free_when_done);
      },
      py::arg("path"), py::arg("channels") = 3,
      "A PNG or JPEG file as (H, W, 3) (channels=3, RGB) or (H, W) (channels=1, grey) uint8, as the CLI reads "
      "images and masks.");

  m.def(
      "write_png",
      [](const std::filesystem::path& path, const py::handle& image) {
        const auto a = py::reinterpret_borrow<py::object>(image);
        io::Image img;
        if (py::isinstance<py::array>(a) && py::reinterpret_borrow<py::array>(a).ndim() == 2) {
          const auto g = CheckedArray<std::uint8_t>(a, "write_png: image", {-1, -1});
          img = {static_cast<int>(g.shape(1)), static_cast<int>(g.shape(0)), 1,
                 std::vector<std::uint8_t>(g.data(), g.data() + g.size())};
        } else {
          const auto c = CheckedImage(a, "write_png: image");
          img = {static_cast<int>(c.shape(1)), static_cast<int>(c.shape(0)), 3,
                 std::vector<std::uint8_t>(c.data(), c.data() + c.size())};
        }
        py::gil_scoped_release nogil;
        io::WritePng(path, img);
      },
      py::arg("path"), py::arg("image"), "Writes an (H, W, 3) or (H, W) uint8 array as a PNG, atomically.");
}

}  // namespace dinemo::python
