// Cameras, transfer functions, frames and meshes in Python: the same library calls as the CLI's
// render and mesh, with images and meshes as numpy arrays.
#include "Bindings.h"

#include <voxlens/render/Camera.h>
#include <voxlens/render/Image.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/TransferFunction.h>
#include <voxlens/sparse/Error.h>

#include <pybind11/numpy.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>

namespace voxlens::python {

namespace fs = std::filesystem;

namespace {

/// The opening view the CLI renders without --camera: a patient view for scans in a patient
/// frame, else azimuth 30 and elevation 20 (Camera::opening).
Camera openingCamera(PyVolume& self, const std::string& view, std::optional<double> azimuth,
                     std::optional<double> elevation, double zoom) {
  py::gil_scoped_release release;
  std::lock_guard<std::mutex> lock(self.renderLock());
  return Camera::opening(self.raycaster().worldBounds(), self.volume().info.frame, view, azimuth, elevation, zoom);
}

/// The rendered frame as an (h, w, 4) array: premultiplied RGBA, 8-bit (the CLI's PNG is its RGB
/// over black) or float32 in [0, 1]; shown as a PNG in Jupyter (voxlens.Image).
py::object frameArray(const Image& image, const std::string& dtype) {
  const std::vector<py::ssize_t> shape{image.height, image.width, 4};
  py::array array;
  if (dtype == "float32") {
    py::array_t<float> out(shape);
    std::copy(&image.pixels.front().r, &image.pixels.front().r + image.pixels.size() * 4, out.mutable_data());
    array = out;
  } else {
    py::array_t<std::uint8_t> out(shape);
    std::uint8_t* data = out.mutable_data();
    const auto to8 = [](float v) { return std::uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); };
    for (std::size_t n = 0; n < image.pixels.size(); ++n) {
      const Rgba& p = image.pixels[n];
      data[4 * n] = to8(p.r), data[4 * n + 1] = to8(p.g), data[4 * n + 2] = to8(p.b), data[4 * n + 3] = to8(p.a);
    }
    array = out;
  }
  return array.attr("view")(py::module_::import("voxlens").attr("Image"));
}

/// An (h, w, 4) premultiplied RGBA array (uint8 or float) back as an Image.
Image imageOf(const py::array& array) {
  if (array.ndim() != 3 || array.shape(2) != 4)
    throw Error("encode_png: expected an (h, w, 4) RGBA array, as render() returns");
  const bool bytes = array.dtype().kind() == 'u' && array.itemsize() == 1;
  const auto values = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(array);
  Image image(int(array.shape(1)), int(array.shape(0)));
  const float* v = values.data();
  for (std::size_t n = 0; n < image.pixels.size(); ++n) {
    const float scale = bytes ? 1.0f / 255.0f : 1.0f;
    image.pixels[n] = Rgba{v[4 * n] * scale, v[4 * n + 1] * scale, v[4 * n + 2] * scale, v[4 * n + 3] * scale};
  }
  return image;
}

py::object render(PyVolume& self, std::optional<Camera> camera, std::optional<TransferFunction> tf,
                  std::pair<int, int> size, double step, bool shading, bool jitter, const std::vector<fs::path>& hide,
                  const std::vector<fs::path>& only, const std::string& dtype) {
  if (dtype != "uint8" && dtype != "float32") throw Error("render: dtype '" + dtype + "' is not uint8 or float32");
  RenderSettings settings;
  settings.width = size.first;
  settings.height = size.second;
  settings.step = step;
  settings.shading.enabled = shading;
  settings.jitter = jitter;
  validateRenderSettings(settings);
  const TransferFunction transfer = tf ? *tf : namedTransferFunction("baggage", 2.0, 0.0f, 0.0f);  // the CLI's default
  Image image;
  {
    py::gil_scoped_release release;
    const openvdb::MaskGrid::Ptr hidden = readMaskUnion(hide);
    openvdb::MaskGrid::Ptr kept;
    if (!only.empty()) {
      kept = readMaskUnion(only);
      kept->topologyDifference(*hidden);
    }
    settings.view = kept ? VoxelView{kept.get(), true} : VoxelView{hidden.get(), false};
    std::lock_guard<std::mutex> lock(self.renderLock());
    const Raycaster& raycaster = self.raycaster(transfer);
    const Camera eye = camera ? *camera
                              : Camera::opening(raycaster.worldBounds(), self.volume().info.frame, "", std::nullopt, std::nullopt, 1.0);
    image = raycaster.render(eye, settings);
  }
  return frameArray(image, dtype);
}

py::tuple mesh(const PyVolume& self, float iso, const std::optional<fs::path>& mask, bool close, const py::object& progress) {
  IsosurfaceOptions options;
  options.progress = progressFrom(progress);
  Mesh surface;
  {
    py::gil_scoped_release release;
    openvdb::MaskGrid::Ptr object;
    if (mask) {
      object = readMask(*mask);
      options.mask = object.get();
    }
    // The scan's domain, as `voxlens mesh` meshes it unless --close.
    const openvdb::Coord dims = self.volume().info.dims;
    if (!close && dims.x() > 0 && dims.y() > 0 && dims.z() > 0) options.domain = openvdb::CoordBBox(openvdb::Coord(0), dims.offsetBy(-1));
    surface = extractIsosurface(*self.volume().grid, iso, options);
  }
  const auto rows = [](const auto& values, auto scalar) {
    using T = decltype(scalar);
    py::array_t<T> out({py::ssize_t(values.size()), py::ssize_t(3)});
    std::copy(reinterpret_cast<const T*>(values.data()), reinterpret_cast<const T*>(values.data()) + values.size() * 3, out.mutable_data());
    return out;
  };
  return py::make_tuple(rows(surface.points, float()), rows(surface.triangles, std::uint32_t()), rows(surface.normals, float()));
}

}  // namespace

void bindRendering(py::module_& m) {
  py::class_<TransferFunction>(m, "TransferFunction", "Colour and opacity by value")
      .def_static("named", &namedTransferFunction, py::arg("name"), py::arg("baggage_position") = 2.0, py::arg("value_min") = 0.0f,
                  py::arg("value_max") = 1.0f, "As the CLI's --tf: baggage, ct:bone, ct:soft-tissue, ct:lung, density, or a .json file")
      .def_static("baggage", &baggagePreset, py::arg("position") = 2.0, "The baggage preset at position 0 (every density) .. 5 (metal only)")
      .def_static("ct", &ctPreset, py::arg("name"), "bone, soft-tissue or lung, in HU")
      .def_static("density", &densityPreset, py::arg("lo"), py::arg("hi"), "A perceptual map over lo .. hi")
      .def_static("from_json", [](const std::string& json) { return TransferFunction::fromJson(json, "transfer function JSON"); }, py::arg("json"))
      .def_static("load", &TransferFunction::load, py::arg("path"))
      .def("to_json", &TransferFunction::toJson);

  py::class_<Camera>(m, "Camera", "A camera orbiting a target, as the viewer and the CLI's --camera JSON hold it")
      .def_static("opening", &openingCamera, py::arg("volume"), py::arg("view") = "", py::arg("azimuth") = std::nullopt,
                  py::arg("elevation") = std::nullopt, py::arg("zoom") = 1.0,
                  "The CLI's first view of a volume: --view (anterior, left, ...), --azimuth, --elevation, --zoom")
      .def_static("from_json", [](const std::string& json) { return Camera::fromJson(json, "camera JSON"); }, py::arg("json"))
      .def_static("load", &Camera::load, py::arg("path"))
      .def("to_json", &Camera::toJson)
      .def("save", &Camera::save, py::arg("path"))
      .def("orbit", &Camera::orbit, py::arg("azimuth"), py::arg("elevation"), "Turns the view by these degrees about the target")
      .def_readwrite("distance", &Camera::distance)
      .def_readwrite("fov_y_degrees", &Camera::fovYDegrees);

  py::class_<PyVolume, std::shared_ptr<PyVolume>> volume = py::reinterpret_borrow<py::class_<PyVolume, std::shared_ptr<PyVolume>>>(m.attr("Volume"));
  volume.def("render", &render, py::kw_only(), py::arg("camera") = std::nullopt, py::arg("tf") = std::nullopt,
             py::arg("size") = std::pair<int, int>(1280, 720), py::arg("step") = 0.5, py::arg("shading") = true,
             py::arg("jitter") = false, py::arg("hide") = std::vector<fs::path>{}, py::arg("only") = std::vector<fs::path>{},
             py::arg("dtype") = "uint8",
             "A direct volume rendering as `voxlens render` makes it: (h, w, 4) premultiplied RGBA (the CLI's PNG is its RGB). "
             "hide and only take selection .vdb files.");
  volume.def("mesh", &mesh, py::arg("iso"), py::kw_only(), py::arg("mask") = std::nullopt, py::arg("close") = false,
             py::arg("progress") = py::none(),
             "The isosurface as `voxlens mesh` makes it: (points (n, 3) mm, triangles (m, 3), normals (n, 3))");

  m.def(
      "encode_png", [](const py::array& array) {
        const std::vector<unsigned char> bytes = encodePng(imageOf(array));
        return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
      },
      py::arg("image"), "An (h, w, 4) frame as the bytes of the PNG the CLI writes of it (its RGB over black)");
}

}  // namespace voxlens::python
