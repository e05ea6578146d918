// Cameras, transfer functions, frames and meshes in Python: the same library calls as the CLI's
// render and mesh, with images and meshes as numpy arrays.
#include "Bindings.h"

#include <voxlens/ingest/Nifti.h>
#include <voxlens/render/Camera.h>
#include <voxlens/render/Editing.h>
#include <voxlens/render/Image.h>
#include <voxlens/render/Lens.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/RenderJob.h>
#include <voxlens/render/Slice.h>
#include <voxlens/render/TransferFunction.h>
#include <voxlens/sparse/Error.h>

#include <pybind11/numpy.h>
#include <tbb/parallel_for.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <array>
#include <cmath>
#include <limits>
#include <sstream>

namespace voxlens::python {

namespace fs = std::filesystem;

namespace {

/// The opening view the CLI renders without --camera: a patient view for scans in a patient
/// frame, else azimuth 30 and elevation 20 (Camera::opening).
Camera openingCamera(PyVolume& self, const std::string& view, std::optional<double> azimuth,
                     std::optional<double> elevation, double zoom) {
  py::gil_scoped_release release;
  std::lock_guard<std::mutex> lock(self.renderLock());
  return Camera::opening(self.worldBounds(), self.volume().info.frame, view, azimuth, elevation, zoom);
}

/// The rendered frame as an (h, w, 4) array: premultiplied RGBA, 8-bit (the CLI's PNG is its RGB
/// over black) or float32 in [0, 1], which is the frame's own memory (no copy); shown as a PNG
/// in Jupyter (voxlens.Image).
py::object frameArray(Image image, const std::string& dtype) {
  const std::vector<py::ssize_t> shape{image.height, image.width, 4};
  py::array array;
  if (dtype == "float32") {
    auto* owned = new Image(std::move(image));
    const py::capsule free(owned, [](void* frame) { delete static_cast<Image*>(frame); });
    array = py::array_t<float>(shape, &owned->pixels.front().r, free);
  } else {
    py::array_t<std::uint8_t> out(shape);
    std::uint8_t* data = out.mutable_data();
    const std::vector<Rgba>& pixels = image.pixels;
    py::gil_scoped_release release;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels.size(), 1 << 14), [&](const tbb::blocked_range<std::size_t>& range) {
      for (std::size_t n = range.begin(); n < range.end(); ++n) {
        const Rgba& p = pixels[n];
        data[4 * n] = toByte(p.r), data[4 * n + 1] = toByte(p.g), data[4 * n + 2] = toByte(p.b), data[4 * n + 3] = toByte(p.a);
      }
    });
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

/// What the view's settings are for render and select: size, sampling, and the voxels hidden or
/// kept alone (the masks live as long as the settings are used).
struct ViewSettings {
  RenderSettings settings;
  ViewedVoxels voxels;
  ViewSettings(std::pair<int, int> size, double step, bool shading, bool jitter, const std::vector<fs::path>& hide,
               const std::vector<fs::path>& only)
      : voxels(readViewedVoxels(hide, only)) {
    settings.width = size.first;
    settings.height = size.second;
    settings.step = step;
    settings.shading.enabled = shading;
    settings.jitter = jitter;
    validateRenderSettings(settings);
    settings.view = voxels.view();
  }
};

/// The CLI's transfer function without --tf, what tf=None gives: the volume's modality's presets
/// where the viewer opens them.
TransferFunction clisDefaultTransferFunction(const PyVolume& volume) { return namedTransferFunction("auto", std::nullopt, volume.volume().info); }

/// The CLI's view of a volume: --camera, or the opening view.
Camera cameraOr(const std::optional<Camera>& camera, PyVolume& volume) {
  return camera ? *camera : Camera::opening(volume.worldBounds(), volume.volume().info.frame, "", std::nullopt, std::nullopt, 1.0);
}

/// A selection in Python: the object a pixel showed, its facts, and the volume it was made of
/// (kept alive with it).
struct PySelection {
  std::shared_ptr<PyVolume> volume;
  PickedObject picked;
};

PySelection select(const std::shared_ptr<PyVolume>& self, std::pair<double, double> pixel, std::optional<Camera> camera,
                   std::optional<TransferFunction> tf, std::pair<int, int> size, double step, const std::vector<fs::path>& hide,
                   const std::vector<fs::path>& only, std::optional<float> tolerance, std::optional<float> maxGradient, int separate) {
  if (separate < 0) throw Error("select: separate must be 0 or more");
  const TransferFunction transfer = tf ? *tf : clisDefaultTransferFunction(*self);
  const VolumeInfo& info = self->volume().info;
  GrowOptions options = GrowOptions::forValueRange(info.valueMin, info.valueMax);
  if (maxGradient) options.maxGradient = *maxGradient;
  if (tolerance) options.valueTolerance = *tolerance;
  options.erosionSteps = separate;
  py::gil_scoped_release release;
  const ViewSettings view(size, step, true, false, hide, only);
  std::lock_guard<std::mutex> lock(self->renderLock());
  const Raycaster& raycaster = self->raycaster(transfer);
  return PySelection{self, selectObject(raycaster, cameraOr(camera, *self), view.settings, pixel.first, pixel.second, options)};
}

/// A brush stroke as Python gives it: a .json file, or a dict in its format.
struct BrushSource {
  std::optional<fs::path> file;
  std::string json;
  BrushStroke load() const { return file ? BrushStroke::load(*file) : BrushStroke::fromJson(json, "brush stroke"); }
};

std::vector<BrushSource> brushSources(const py::list& brushes) {
  std::vector<BrushSource> sources;
  const py::object dumps = py::module_::import("json").attr("dumps");
  for (const py::handle item : brushes) {
    if (py::isinstance<py::dict>(item)) sources.push_back({std::nullopt, dumps(item).cast<std::string>()});
    else sources.push_back({item.cast<fs::path>(), ""});
  }
  return sources;
}

/// What a frame was rendered with, kept on the image: its camera (the best view's, when asked
/// for; a turntable frame's own), its lens (with the parameters chosen automatically), and what
/// the brushes changed.
void describe(py::object& image, const RenderView& view, const FrameView& seen) {
  image.attr("camera") = py::cast(seen.camera);
  image.attr("lens") = seen.openedLens ? py::cast(*seen.openedLens) : py::none();
  py::list brushed;
  for (const BrushResult& b : view.brushResults()) {
    py::dict result;
    result["mode"] = b.mode == BrushMode::Restore ? "restore" : "remove";
    result["voxels"] = b.voxels;
    brushed.append(result);
  }
  image.attr("brushed") = brushed;
  if (const auto& best = view.bestView()) {
    py::dict result;
    result["direction"] = py::make_tuple(best->best.direction.x(), best->best.direction.y(), best->best.direction.z());
    result["visible_pixels"] = best->best.visiblePixels;
    result["pixels"] = best->resolution * best->resolution;
    result["visible_pixels_from_given_view"] = best->pixelsFromGivenView;
    image.attr("best_view") = result;
  } else {
    image.attr("best_view") = py::none();
  }
}

py::object render(PyVolume& self, std::optional<Camera> camera, std::optional<TransferFunction> tf,
                  std::pair<int, int> size, double step, bool shading, bool jitter, const std::vector<fs::path>& hide,
                  const std::vector<fs::path>& only, std::optional<LensRequest> lens, bool stereo, double eyeSeparation,
                  std::optional<float> surface, bool surfaceOnly, const py::list& brushes, const py::object& bestView,
                  std::optional<int> turntable, const std::string& dtype) {
  if (dtype != "uint8" && dtype != "float32") throw Error("render: dtype '" + dtype + "' is not uint8 or float32");
  if (turntable && (*turntable < 1 || *turntable > 3600)) throw Error("render: turntable takes 1 to 3600 frames");
  if (surfaceOnly && !surface) throw Error("render: surface_only needs surface=ISO");
  if (eyeSeparation < 0.0) throw Error("render: eye_separation must not be negative");
  const TransferFunction transfer = tf ? *tf : clisDefaultTransferFunction(self);
  const std::vector<BrushSource> strokes = brushSources(brushes);
  openvdb::MaskGrid::ConstPtr bestViewMask;
  std::optional<fs::path> bestViewFile;
  if (py::isinstance<PySelection>(bestView)) bestViewMask = bestView.cast<const PySelection&>().picked.mask;
  else if (!bestView.is_none()) bestViewFile = bestView.cast<fs::path>();
  std::vector<Image> frames;
  std::vector<FrameView> seen;
  std::unique_ptr<RenderView> view;
  {
    py::gil_scoped_release release;
    const ViewSettings viewSettings(size, step, shading, jitter, hide, only);
    RenderJob job;
    job.settings = viewSettings.settings;
    job.voxels = viewSettings.voxels;
    for (const BrushSource& stroke : strokes) job.brushes.push_back(stroke.load());
    job.bestViewOf = bestViewFile ? readMask(*bestViewFile) : bestViewMask;
    job.lens = lens;
    if (stereo) job.stereo = StereoPair{eyeSeparation};
    job.surfaceIso = surface;
    job.surfaceAlone = surfaceOnly;
    std::lock_guard<std::mutex> lock(self.renderLock());
    const Raycaster& raycaster = self.raycaster(transfer);
    job.camera = cameraOr(camera, self);
    view = std::make_unique<RenderView>(self.volume(), raycaster, std::move(job));
    if (!turntable) {
      frames.push_back(view->frame());
      seen.push_back(FrameView{view->camera(), view->openedLens()});
    }
    for (int k = 0; turntable && k < *turntable; ++k) {
      seen.emplace_back();
      frames.push_back(view->turntableFrame(k, *turntable, &seen.back()));
    }
  }
  py::list images;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    py::object image = frameArray(std::move(frames[k]), dtype);
    describe(image, *view, seen[k]);
    images.append(image);
  }
  return turntable ? py::object(images) : images[0];
}

py::object slice(const PyVolume& self, const std::string& axis, std::optional<int> index,
                 std::optional<std::array<double, 3>> point, std::optional<std::array<double, 3>> normal,
                 std::optional<float> window, std::optional<float> level, const std::string& dtype) {
  if (dtype != "uint8" && dtype != "float32") throw Error("slice: dtype '" + dtype + "' is not uint8 or float32");
  if (point.has_value() != normal.has_value()) throw Error("slice: an oblique slice needs both point and normal");
  SliceRequest request;
  request.axis = parseSliceAxis(axis);
  request.index = index;
  if (point) request.plane = SliceRequest::Plane{openvdb::Vec3d((*point)[0], (*point)[1], (*point)[2]),
                                                 openvdb::Vec3d((*normal)[0], (*normal)[1], (*normal)[2])};
  request.window = window;
  request.level = level;
  Image image;
  {
    py::gil_scoped_release release;
    image = sliceOf(self.volume(), request);
  }
  return frameArray(std::move(image), dtype);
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
    if (!close) options.domain = scanDomain(self.volume().info);  // as `voxlens mesh` meshes it unless --close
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
      .def_static("named", [](const std::string& name, std::optional<double> position, const std::shared_ptr<PyVolume>& volume) {
        if (!volume && (name == "auto" || name == "density")) throw Error("TransferFunction.named('" + name + "') needs the volume it is for");
        return namedTransferFunction(name, position, volume ? volume->volume().info : VolumeInfo{});
      }, py::arg("name"), py::arg("position") = std::nullopt, py::arg("volume") = nullptr,
                  "As the CLI's --tf and --preset: auto (the volume's modality's presets), baggage, ct:bone, ct:soft-tissue, "
                  "ct:lung, density, or a .json file")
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
  py::class_<LensParams>(m, "LensParams", "The parameters a frame's lens was rendered with")
      .def_property_readonly("center", [](const LensParams& l) { return py::make_tuple(l.center.x(), l.center.y()); })
      .def_readonly("radius", &LensParams::radius)
      .def_readonly("alpha", &LensParams::alpha)
      .def_readonly("beta", &LensParams::beta)
      .def_readonly("t_min", &LensParams::tMin)
      .def_readonly("blend", &LensParams::blendPower)
      .def_property_readonly("gap", [](const LensParams& l) -> py::object {
        return l.gap ? py::object(py::make_tuple(l.gap->x(), l.gap->y())) : py::object(py::none());
      })
      .def_property_readonly("pulse", [](const LensParams& l) -> py::object {
        return l.pulse ? py::object(py::make_tuple(l.pulse->mean, l.pulse->sigma)) : py::object(py::none());
      })
      .def_property_readonly("rotation", [](const LensParams& l) {
        const openvdb::math::Quatd& q = l.axisRotation;
        return py::make_tuple(q.x(), q.y(), q.z(), q.w());
      })
      .def("__repr__", [](const LensParams& l) {
        std::ostringstream out;
        out << "LensParams(center=(" << l.center.x() << ", " << l.center.y() << "), radius=" << l.radius << ", alpha=" << l.alpha
            << ", beta=" << l.beta << ", t_min=" << l.tMin << ", blend=" << l.blendPower;
        if (l.gap) out << ", gap=(" << l.gap->x() << ", " << l.gap->y() << ")";
        if (l.pulse) out << ", pulse=(" << l.pulse->mean << ", " << l.pulse->sigma << ")";
        const openvdb::math::Quatd& q = l.axisRotation;
        out << ", rotation=(" << q.x() << ", " << q.y() << ", " << q.z() << ", " << q.w() << "))";
        return out.str();
      });
  py::class_<LensRequest>(m, "Lens", "The obstruction-free lens, as `voxlens render --lens` takes it")
      .def(py::init([](std::pair<double, double> center, double radius, double alpha, std::optional<double> beta,
                       std::optional<double> tMin, bool automatic, std::pair<double, double> axis, std::pair<double, double> light,
                       bool localLight, bool localOpacity, std::optional<double> animationSeconds, double animationDuration,
                       std::optional<std::pair<double, double>> gap, std::optional<std::pair<double, double>> pulse,
                       std::optional<std::array<double, 4>> rotation, std::optional<double> blend) {
             if (automatic && (beta || tMin)) throw Error("Lens: auto=True chooses t_min and beta; give them or auto, not both");
             if (automatic && (gap || pulse || rotation || blend))
               throw Error("Lens: auto=True chooses the gap, pulse, rotation and blend; give them or auto, not both");
             if (rotation && (axis.first != 0.0 || axis.second != 0.0))
               throw Error("Lens: rotation turns the fan as axis does; give one of them");
             if (!automatic && !tMin) throw Error("Lens: give t_min (mm from the eye along the lens axis), or auto=True to choose it from the data");
             LensRequest lens;
             lens.params.center = openvdb::Vec2d(center.first, center.second);
             lens.params.radius = radius;
             lens.params.alpha = alpha;
             if (beta) lens.params.beta = *beta;
             if (tMin) lens.params.tMin = *tMin;
             lens.params.localLighting = localLight;
             lens.params.localOpacity = localOpacity;
             if (gap) lens.params.gap = openvdb::Vec2d(gap->first, gap->second);
             if (pulse) lens.params.pulse = ValuePulse{float(pulse->first), float(pulse->second)};
             if (blend) lens.params.blendPower = *blend;
             validateLens(lens.params, std::numeric_limits<int>::max(), std::numeric_limits<int>::max());
             lens.automatic = automatic;
             lens.axisTurn = openvdb::Vec2d(axis.first, axis.second);
             lens.lightTurn = openvdb::Vec2d(light.first, light.second);
             lens.animationSeconds = animationSeconds;
             lens.animationDuration = animationDuration;
             if (rotation)
               lens.axisRotation = savedRotation(openvdb::math::Quatd((*rotation)[0], (*rotation)[1], (*rotation)[2], (*rotation)[3]),
                                                 "Lens: rotation");
             return lens;
           }),
           py::kw_only(), py::arg("center"), py::arg("radius") = 60.0, py::arg("alpha") = 0.0, py::arg("beta") = std::nullopt,
           py::arg("t_min") = std::nullopt, py::arg("auto") = false, py::arg("axis") = std::pair<double, double>(0.0, 0.0),
           py::arg("light") = std::pair<double, double>(0.0, 0.0), py::arg("local_light") = true, py::arg("local_opacity") = true,
           py::arg("animation_seconds") = std::nullopt, py::arg("animation_duration") = 0.8, py::arg("gap") = std::nullopt,
           py::arg("pulse") = std::nullopt, py::arg("rotation") = std::nullopt, py::arg("blend") = std::nullopt,
           "center (x, y) px, radius px, alpha (gathering), beta (scattering) and t_min (mm), or auto=True; axis and light "
           "turn the fan and the local light (azimuth, elevation degrees); animation_seconds renders the opening animation. "
           "gap (x, y) px, pulse (mean, sigma), rotation (x, y, z, w) and blend (the border blend's power, 2 by default) "
           "give what auto chose (an image's lens has them), as `voxlens render --lens-gap --lens-pulse --lens-rotation "
           "--lens-blend` takes them");

  volume.def("render", &render, py::kw_only(), py::arg("camera") = std::nullopt, py::arg("tf") = std::nullopt,
             py::arg("size") = std::pair<int, int>(1280, 720), py::arg("step") = 0.5, py::arg("shading") = true,
             py::arg("jitter") = false, py::arg("hide") = std::vector<fs::path>{}, py::arg("only") = std::vector<fs::path>{},
             py::arg("lens") = std::nullopt, py::arg("stereo") = false, py::arg("eye_separation") = 0.0,
             py::arg("surface") = std::nullopt, py::arg("surface_only") = false, py::arg("brushes") = py::list(),
             py::arg("best_view") = py::none(), py::arg("turntable") = std::nullopt, py::arg("dtype") = "uint8",
             "A direct volume rendering as `voxlens render` makes it: (h, w, 4) premultiplied RGBA (the CLI's PNG is its RGB), "
             "or a list of turntable frames. hide and only take selection .vdb files, brushes stroke .json files or dicts, "
             "best_view a Selection or .vdb. The image keeps camera, lens, brushed and best_view.");
  volume.def("slice", &slice, py::kw_only(), py::arg("axis") = "axial", py::arg("index") = std::nullopt,
             py::arg("point") = std::nullopt, py::arg("normal") = std::nullopt, py::arg("window") = std::nullopt,
             py::arg("level") = std::nullopt, py::arg("dtype") = "uint8",
             "A slice with window/level as `voxlens slice` makes it: axis (axial, coronal, sagittal) and index (the middle "
             "one by default), or an oblique plane through point with normal (mm); window and level each replace the "
             "scan's default");
  volume.def("mesh", &mesh, py::arg("iso"), py::kw_only(), py::arg("mask") = std::nullopt, py::arg("close") = false,
             py::arg("progress") = py::none(),
             "The isosurface as `voxlens mesh` makes it: (points (n, 3) mm, triangles (m, 3), normals (n, 3))");

  const auto vec = [](const openvdb::Vec3d& v) { return py::make_tuple(v.x(), v.y(), v.z()); };
  const auto coord = [](const openvdb::Coord& c) { return py::make_tuple(c.x(), c.y(), c.z()); };
  py::class_<PySelection>(m, "Selection", "An object picked in a view and grown, as `voxlens select` makes it")
      .def_property_readonly("voxels", [](const PySelection& s) { return s.picked.facts.voxels; })
      .def_property_readonly("volume_mm3", [](const PySelection& s) { return s.picked.facts.volumeMm3; })
      .def_property_readonly("volume_ml", [](const PySelection& s) { return s.picked.facts.volumeMl(); })
      .def_property_readonly("min", [](const PySelection& s) { return s.picked.facts.min; })
      .def_property_readonly("mean", [](const PySelection& s) { return s.picked.facts.mean; })
      .def_property_readonly("max", [](const PySelection& s) { return s.picked.facts.max; })
      .def_property_readonly("std", [](const PySelection& s) { return s.picked.facts.standardDeviation; })
      .def_property_readonly("bounds_voxels", [coord](const PySelection& s) {
        return py::make_tuple(coord(s.picked.facts.boundsVoxels.min()), coord(s.picked.facts.boundsVoxels.max()));
      }, "inclusive index box ((x0, y0, z0), (x1, y1, z1))")
      .def_property_readonly("bounds_mm", [vec](const PySelection& s) {
        return py::make_tuple(vec(s.picked.facts.boundsMm.min()), vec(s.picked.facts.boundsMm.max()));
      })
      .def_property_readonly("centroid_mm", [vec](const PySelection& s) { return vec(s.picked.facts.centroidMm); })
      .def_property_readonly("pick", [coord](const PySelection& s) {
        py::dict pick;
        pick["voxel"] = coord(s.picked.hit.voxel);
        pick["value"] = s.picked.hit.value;
        pick["depth_mm"] = s.picked.hit.depth;
        return pick;
      }, "the pixel's first visible sample: its voxel, value and depth")
      .def("coordinates", [](const PySelection& s) {
        py::array_t<std::int32_t> out({py::ssize_t(s.picked.mask->activeVoxelCount()), py::ssize_t(3)});
        std::int32_t* row = out.mutable_data();
        for (auto voxel = s.picked.mask->cbeginValueOn(); voxel; ++voxel) {
          const openvdb::Coord c = voxel.getCoord();
          *row++ = c.x();
          *row++ = c.y();
          *row++ = c.z();
        }
        return out;
      }, "the selected voxels' (x, y, z) indices, (n, 3)")
      .def("to_numpy", [](const PySelection& s) {
        const openvdb::Coord dims = s.volume->volume().info.dims;
        py::array_t<bool> out({py::ssize_t(dims.z()), py::ssize_t(dims.y()), py::ssize_t(dims.x())});
        bool* data = out.mutable_data();
        std::fill(data, data + out.size(), false);
        for (auto voxel = s.picked.mask->cbeginValueOn(); voxel; ++voxel) {
          const openvdb::Coord c = voxel.getCoord();
          if (c.x() >= 0 && c.y() >= 0 && c.z() >= 0 && c.x() < dims.x() && c.y() < dims.y() && c.z() < dims.z())
            data[(std::size_t(c.z()) * std::size_t(dims.y()) + std::size_t(c.y())) * std::size_t(dims.x()) + std::size_t(c.x())] = true;
        }
        return out;
      }, "the selection as a (z, y, x) boolean array over the volume")
      .def("save", [](const PySelection& s, const fs::path& path) {
        py::gil_scoped_release release;
        writeSelection(s.volume->volume(), s.picked.mask, path);
      }, py::arg("path"), "as `voxlens select -o`: a .vdb of the values under it, or a .nii/.nii.gz label map");

  volume.def("select", &select, py::kw_only(), py::arg("pixel"), py::arg("camera") = std::nullopt, py::arg("tf") = std::nullopt,
             py::arg("size") = std::pair<int, int>(1280, 720), py::arg("step") = 0.5, py::arg("hide") = std::vector<fs::path>{},
             py::arg("only") = std::vector<fs::path>{}, py::arg("tolerance") = std::nullopt, py::arg("max_gradient") = std::nullopt,
             py::arg("separate") = 1, "Picks the object pixel (x, y) of the view shows and grows it, as `voxlens select`");

  m.def(
      "write_mesh", [](const fs::path& path, const py::array& points, const py::array& triangles, const py::array& normals) {
        // The arrays as mesh() gives them, checked, then written as `voxlens mesh -o` writes.
        const auto rowsOf = [](const py::array& array, const char* name, auto scalar) {
          using T = decltype(scalar);
          const auto rows = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(array);
          if (!rows || rows.ndim() != 2 || rows.shape(1) != 3) throw Error(std::string("write_mesh: ") + name + " must be an (n, 3) array");
          return rows;
        };
        const auto p = rowsOf(points, "points", float()), n = rowsOf(normals, "normals", float());
        const auto t = rowsOf(triangles, "triangles", std::int64_t());
        if (n.shape(0) != p.shape(0)) throw Error("write_mesh: normals must be as many as points");
        Mesh surface;
        surface.points.resize(std::size_t(p.shape(0)));
        surface.normals.resize(std::size_t(p.shape(0)));
        std::copy(p.data(), p.data() + p.size(), &surface.points.front()[0]);
        std::copy(n.data(), n.data() + n.size(), &surface.normals.front()[0]);
        surface.triangles.resize(std::size_t(t.shape(0)));
        for (py::ssize_t k = 0; k < t.size(); ++k) {
          if (t.data()[k] < 0 || t.data()[k] >= p.shape(0)) throw Error("write_mesh: triangle corner " + std::to_string(t.data()[k]) + " is not a point");
          surface.triangles[std::size_t(k / 3)][int(k % 3)] = std::uint32_t(t.data()[k]);
        }
        py::gil_scoped_release release;
        writeMesh(surface, path);
      },
      py::arg("path"), py::arg("points"), py::arg("triangles"), py::arg("normals"),
      "Writes a mesh as `voxlens mesh -o` does: .ply, .obj, .stl or .vtp by the extension, atomically");
  m.def(
      "encode_png", [](const py::array& array) {
        const std::vector<unsigned char> bytes = encodePng(imageOf(array));
        return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
      },
      py::arg("image"), "An (h, w, 4) frame as the bytes of the PNG the CLI writes of it (its RGB over black)");
}

}  // namespace voxlens::python
