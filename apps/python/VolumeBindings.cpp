// Volumes in Python: reading, ingesting, synthetic cases, numpy in and out, facts, saving.
#include "Bindings.h"

#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Warnings.h>

#include <openvdb/tools/Dense.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <limits>

namespace voxlens::python {

namespace fs = std::filesystem;
using openvdb::Coord;

const Raycaster& PyVolume::raycaster() {
  if (!raycaster_) raycaster_ = std::make_unique<Raycaster>(volume_);
  return *raycaster_;
}

const openvdb::BBoxd& PyVolume::worldBounds() {
  if (!worldBounds_) worldBounds_ = raycaster().worldBounds();
  return *worldBounds_;
}

const Raycaster& PyVolume::raycaster(const TransferFunction& tf) {
  const std::string json = tf.toJson();
  raycaster();
  if (json != tfJson_) {
    raycaster_->setTransferFunction(tf);
    tfJson_ = json;
  }
  return *raycaster_;
}

namespace {

using Vec3 = std::array<double, 3>;

py::tuple tupleOf(const openvdb::Vec3d& v) { return py::make_tuple(v.x(), v.y(), v.z()); }

/// A (z, y, x) array as a volume whose voxel (i, j, k) is array[k, j, i], so that a C-ordered
/// array is the x-fastest layout voxlens builds from, as SimpleITK's GetArrayFromImage gives it.
std::shared_ptr<PyVolume> fromNumpy(const py::array& array, const Vec3& spacing, const Vec3& origin,
                                    const std::optional<py::array_t<double>>& axes, const std::string& units,
                                    const std::string& modality, std::optional<float> threshold) {
  const char kind = array.dtype().kind();
  if (kind != 'b' && kind != 'i' && kind != 'u' && kind != 'f')
    throw Error("Volume.from_numpy: the array's dtype " + std::string(py::str(array.dtype())) +
                " is not a real number type (bool, int, uint or float)");
  if (array.ndim() != 3)
    throw Error("Volume.from_numpy: the array has " + std::to_string(array.ndim()) + " dimensions; a volume needs 3 (z, y, x)");
  for (int a = 0; a < 3; ++a)
    if (array.shape(a) < 1 || array.shape(a) > (1 << 20))
      throw Error("Volume.from_numpy: shape " + std::string(py::str(py::tuple(py::cast(std::vector<py::ssize_t>(array.shape(), array.shape() + 3))))) +
                  " has an empty or absurd side");
  // One float copy, in C order (whatever the array's strides and type).
  const auto values = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(array);
  VolumeInfo info;
  info.dims = Coord(int(array.shape(2)), int(array.shape(1)), int(array.shape(0)));
  info.spacing = openvdb::Vec3d(spacing[0], spacing[1], spacing[2]);
  info.origin = openvdb::Vec3d(origin[0], origin[1], origin[2]);
  if (axes) {
    if (axes->ndim() != 2 || axes->shape(0) != 3 || axes->shape(1) != 3)
      throw Error("Volume.from_numpy: axes must be a 3x3 matrix whose columns are the world directions of x, y and z");
    const auto a = axes->unchecked<2>();
    for (int row = 0; row < 3; ++row)
      for (int column = 0; column < 3; ++column) info.orientation[row][column] = a(row, column);
  }
  info.units = units;
  info.modality = modality;
  info.source = "numpy array";
  makeTransform(info);  // spacing, origin and axes checked before any voxel is copied
  const float* data = values.data();
  const std::size_t slab = std::size_t(info.dims.x()) * std::size_t(info.dims.y());
  const DenseSource source{info.dims, [data, slab](int z0, int z1, float* out) {
                             std::copy(data + slab * std::size_t(z0), data + slab * std::size_t(z1), out);
                           }};
  py::gil_scoped_release release;
  return std::make_shared<PyVolume>(makeVolume(source, info, threshold ? &*threshold : nullptr));
}

/// The voxels of the index box [lo, hi] (inclusive; the whole scan without one) as a (z, y, x)
/// float32 array: stored values, and the background where blocks were left out as air.
py::array_t<float> toNumpy(const PyVolume& self, const std::optional<std::pair<std::array<int, 3>, std::array<int, 3>>>& region) {
  const VolumeInfo& info = self.volume().info;
  openvdb::CoordBBox box(Coord(0), info.dims.offsetBy(-1));
  if (region) {
    box = openvdb::CoordBBox(Coord(region->first[0], region->first[1], region->first[2]),
                             Coord(region->second[0], region->second[1], region->second[2]));
    if (box.empty()) throw Error("to_numpy: region " + std::string(py::str(py::cast(*region))) + " is empty");
  }
  if (box.empty()) throw Error("to_numpy: the volume has no voxels");
  const Coord size = box.dim();
  const std::uint64_t count = std::uint64_t(size.x()) * std::uint64_t(size.y()) * std::uint64_t(size.z());
  if (count > (std::uint64_t(1) << 34)) throw Error("to_numpy: a region of " + std::to_string(count) + " voxels is too large for one array");
  py::array_t<float> out({py::ssize_t(size.z()), py::ssize_t(size.y()), py::ssize_t(size.x())});
  float* data = out.mutable_data();
  {
    py::gil_scoped_release release;
    // OpenVDB's LayoutXYZ (x fastest) is numpy's C order for (z, y, x).
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, data);
    openvdb::tools::copyToDense(*self.volume().grid, dense);
  }
  return out;
}

/// One path or a list of them.
std::vector<fs::path> pathsOf(const py::object& paths) {
  if (py::isinstance<py::str>(paths) || py::hasattr(paths, "__fspath__")) return {paths.cast<fs::path>()};
  return paths.cast<std::vector<fs::path>>();
}

/// A polyline file (read as `voxlens ingest --kde` reads it), or a list of (n, 3) arrays of
/// points in mm.
PolylineSet polylinesOf(const py::object& polylines) {
  if (py::isinstance<py::str>(polylines) || py::hasattr(polylines, "__fspath__")) {
    const fs::path path = polylines.cast<fs::path>();
    py::gil_scoped_release release;
    return readPolylines(path);
  }
  PolylineSet set;
  set.source = "numpy arrays";
  for (const py::handle& item : polylines) {
    const auto line = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(item);
    if (!line || line.ndim() != 2 || line.shape(1) != 3)
      throw Error("kde: each polyline must be an (n, 3) array of points");
    const float* p = line.data();
    std::vector<openvdb::Vec3f> points;
    for (py::ssize_t n = 0; n < line.shape(0); ++n)
      if (std::isfinite(p[3 * n]) && std::isfinite(p[3 * n + 1]) && std::isfinite(p[3 * n + 2])) points.emplace_back(p[3 * n], p[3 * n + 1], p[3 * n + 2]);
      else throw Error("kde: polyline " + std::to_string(set.count()) + " has a point that is not finite");
    set.add(points);
  }
  if (set.count() == 0) throw Error("kde: no polyline given");
  return set;
}

py::dict labelsOf(const Volume& volume) {
  py::dict labels;
  for (const auto& [id, name] : volume.labelNames) labels[py::int_(id)] = name;
  return labels;
}

}  // namespace

void bindVolumes(py::module_& m) {
  py::class_<PyVolume, std::shared_ptr<PyVolume>>(m, "Volume", "A sparse volume (an OpenVDB grid) with the facts of its scan")
      .def_static("from_numpy", &fromNumpy, py::arg("array"), py::arg("spacing") = Vec3{1, 1, 1},
                  py::arg("origin") = Vec3{0, 0, 0}, py::arg("axes") = std::nullopt, py::arg("units") = "raw",
                  py::arg("modality") = "unknown", py::arg("threshold") = std::nullopt,
                  "A volume from a (z, y, x) array: voxel (i, j, k) is array[k, j, i], at origin + axes @ (spacing * (i, j, k)) mm. "
                  "Voxels above threshold (default: voxlens' air cut) are active; blocks with none are left out as air.")
      .def("to_numpy", &toNumpy, py::arg("region") = std::nullopt,
           "The voxels of the index box ((x0, y0, z0), (x1, y1, z1)), inclusive (default: all), as a (z, y, x) float32 array")
      .def(
          "save", [](const PyVolume& self, const fs::path& path) {
            py::gil_scoped_release release;
            writeVolume(self.volume(), path);
          },
          py::arg("path"), "Writes a Blosc-compressed .vdb (to a temporary file, then renamed)")
      .def_property_readonly("dims", [](const PyVolume& self) {
        const Coord& d = self.volume().info.dims;
        return py::make_tuple(d.x(), d.y(), d.z());
      }, "voxels along x, y, z (i, j, k)")
      .def_property_readonly("shape", [](const PyVolume& self) {
        const Coord& d = self.volume().info.dims;
        return py::make_tuple(d.z(), d.y(), d.x());
      }, "the (z, y, x) shape of to_numpy()")
      .def_property_readonly("spacing", [](const PyVolume& self) { return tupleOf(self.volume().info.spacing); }, "voxel size in mm along x, y, z")
      .def_property_readonly("origin", [](const PyVolume& self) { return tupleOf(self.volume().info.origin); }, "world position (mm) of voxel (0, 0, 0)")
      .def_property_readonly("axes", [](const PyVolume& self) {
        py::array_t<double> axes({3, 3});
        auto a = axes.mutable_unchecked<2>();
        for (int row = 0; row < 3; ++row)
          for (int column = 0; column < 3; ++column) a(row, column) = self.volume().info.orientation[row][column];
        return axes;
      }, "3x3: columns are the world directions of x, y, z")
      .def_property_readonly("frame", [](const PyVolume& self) { return self.volume().info.frame; }, "LPS, RAS, or '' where the scan states no patient frame")
      .def_property_readonly("units", [](const PyVolume& self) { return self.volume().info.units; })
      .def_property_readonly("modality", [](const PyVolume& self) { return self.volume().info.modality; })
      .def_property_readonly("source", [](const PyVolume& self) { return self.volume().info.source; })
      .def_property_readonly("range", [](const PyVolume& self) {
        return py::make_tuple(self.volume().info.valueMin, self.volume().info.valueMax);
      }, "the smallest and largest value of the scan, before the air cut")
      .def_property_readonly("threshold", [](const PyVolume& self) { return self.volume().info.threshold; }, "the air cut: voxels above it are active")
      .def_property_readonly("background", [](const PyVolume& self) { return self.volume().info.background; })
      .def_property_readonly("active_voxels", [](const PyVolume& self) { return self.volume().grid->activeVoxelCount(); })
      .def_property_readonly("histogram", [](const PyVolume& self) {
        const Histogram& h = self.volume().info.histogram;
        return py::make_tuple(py::array_t<std::uint64_t>(py::ssize_t(h.counts.size()), h.counts.data()), h.lo, h.hi);
      }, "(counts, lo, hi): equal bins over lo .. hi of the scan's values")
      .def_property_readonly("labels", [](const PyVolume& self) { return labelsOf(self.volume()); }, "ground-truth label id -> name (synthetic volumes)")
      .def_property_readonly("attributes", [](const PyVolume& self) { return self.volume().info.attributes; }, "other facts of the source")
      .def("__repr__", [](const PyVolume& self) {
        const VolumeInfo& info = self.volume().info;
        return "<voxlens.Volume " + std::to_string(info.dims.x()) + "x" + std::to_string(info.dims.y()) + "x" +
               std::to_string(info.dims.z()) + " " + info.modality + " (" + info.units + ") from " + info.source + ">";
      });

  m.def(
      "open", [](const fs::path& path) {
        py::gil_scoped_release release;
        return std::make_shared<PyVolume>(readVolume(path));
      },
      py::arg("path"), "Reads a .vdb volume (voxlens' own, or any .vdb holding a float grid)");
  m.def(
      "ingest", [](const py::object& paths, std::optional<float> threshold, int frame, bool resample,
                   const std::string& series, bool quiet, const py::object& progress) {
        ScanOptions options;
        options.frame = frame;
        options.dicom.resample = resample;
        options.dicom.series = series;
        options.progress = progressFrom(progress);
        options.warn = stderrWarnings(quiet);
        const std::vector<fs::path> inputs = pathsOf(paths);
        py::gil_scoped_release release;
        return std::make_shared<PyVolume>(ingest(readScan(inputs, options), threshold));
      },
      py::arg("paths"), py::kw_only(), py::arg("threshold") = std::nullopt, py::arg("frame") = 0, py::arg("resample") = false,
      py::arg("series") = "", py::arg("quiet") = false, py::arg("progress") = py::none(),
      "Reads a scan as `voxlens ingest` does (a DICOM folder or files, .mhd/.mha, .nrrd/.nhdr, .vtk/.vti/.slc, .nii/.nii.gz)");
  m.def(
      "kde", [](const py::object& polylines, int resolution, double radius, const std::string& kernel,
                const std::string& normalise, const std::string& weight, double minLength,
                const std::optional<std::pair<Vec3, Vec3>>& bbox, const py::object& progress) {
        if (kernel != "gaussian" && kernel != "epanechnikov") throw Error("kde: kernel '" + kernel + "' is not gaussian or epanechnikov");
        if (normalise != "count" && normalise != "peak") throw Error("kde: normalise '" + normalise + "' is not count or peak");
        if (weight != "length" && weight != "segments") throw Error("kde: weight '" + weight + "' is not length or segments");
        KdeOptions options;
        options.resolution = resolution;
        options.radius = radius;
        options.kernel = kernel == "epanechnikov" ? Kernel::Epanechnikov : Kernel::Gaussian;
        options.normalisation = normalise == "peak" ? Normalisation::Peak : Normalisation::Count;
        options.weightByLength = weight == "length";
        PolylineFilter filter;
        filter.minLength = minLength;
        if (bbox) filter.bounds = openvdb::BBoxd(openvdb::Vec3d(bbox->first[0], bbox->first[1], bbox->first[2]),
                                                 openvdb::Vec3d(bbox->second[0], bbox->second[1], bbox->second[2]));
        const PolylineSet set = polylinesOf(polylines);
        const Progress bar = progressFrom(progress);
        py::gil_scoped_release release;
        return std::make_shared<PyVolume>(densityVolume(set, filter, options, bar));
      },
      py::arg("polylines"), py::kw_only(), py::arg("resolution") = 256, py::arg("radius") = 8.0, py::arg("kernel") = "gaussian",
      py::arg("normalise") = "count", py::arg("weight") = "length", py::arg("min_length") = 0.0, py::arg("bbox") = std::nullopt,
      py::arg("progress") = py::none(),
      "The density of polylines (a .trk/.tck/.trx/.vtk/.csv/.json file, or a list of (n, 3) arrays in mm), as `voxlens ingest --kde`; "
      "min_length (mm) and bbox ((x0, y0, z0), (x1, y1, z1)) keep some, as --min-length and --bbox");
  m.def(
      "synth", [](const std::string& kind, int size, const py::object& progress) {
        const Progress bar = progressFrom(progress);
        py::gil_scoped_release release;
        return std::make_shared<PyVolume>(synthVolume(kind, size, bar));
      },
      py::arg("kind"), py::arg("size") = 256, py::kw_only(), py::arg("progress") = py::none(),
      "A deterministic synthetic volume with ground-truth labels: baggage, chest, flow, flights or fibres");
}

}  // namespace voxlens::python
