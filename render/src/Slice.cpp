#include <voxlens/render/Slice.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace voxlens {

using openvdb::Vec3d;

SliceAxis parseSliceAxis(const std::string& name) {
  if (name == "axial") return SliceAxis::Axial;
  if (name == "coronal") return SliceAxis::Coronal;
  if (name == "sagittal") return SliceAxis::Sagittal;
  throw Error("--axis " + name + ": use axial, coronal or sagittal");
}

namespace {

Rgba grey(float value, const WindowLevel& wl) {
  const float g = std::clamp((value - (wl.level - wl.window / 2.0f)) / std::max(wl.window, 1e-6f), 0.0f, 1.0f);
  return {g, g, g, 1.0f};
}

/// Trilinear interpolation of the stored voxels at an index-space position, every voxel that is
/// not stored (inactive in a leaf, or in no leaf at all) counting as the background: air looks
/// the same whether or not its block was kept, as in the 3D view.
float storedSample(const openvdb::FloatGrid::ConstAccessor& acc, const Vec3d& p, float background) {
  const Vec3d base(std::floor(p.x()), std::floor(p.y()), std::floor(p.z()));
  const Vec3d t = p - base;
  const openvdb::Coord origin(int(base.x()), int(base.y()), int(base.z()));
  double sum = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
    float value;
    if (!acc.probeValue(origin.offsetBy(dx, dy, dz), value)) value = background;
    sum += double(value) * (dx ? t.x() : 1.0 - t.x()) * (dy ? t.y() : 1.0 - t.y()) * (dz ? t.z() : 1.0 - t.z());
  }
  return float(sum);
}

/// Fills an image from index-space positions: position(x, y) -> ijk.
template <typename Position>
Image sampleImage(const Volume& volume, int width, int height, const WindowLevel& wl, const Position& position) {
  Image image(width, height);
  const float background = volume.grid->background();
  tbb::parallel_for(0, height, [&](int y) {
    auto acc = volume.grid->getConstAccessor();
    for (int x = 0; x < width; ++x) image.at(x, y) = grey(storedSample(acc, position(x, y), background), wl);
  });
  return image;
}

}  // namespace

WindowLevel defaultWindowLevel(const VolumeInfo& info) {
  if (info.units == "HU" || info.histogram.counts.empty()) return {};
  const double lo = info.histogram.quantile(0.01), hi = info.histogram.quantile(0.99);
  if (!(hi > lo)) return {std::max(1.0f, info.valueMax - info.valueMin), 0.5f * (info.valueMin + info.valueMax)};
  return {float(hi - lo), float(0.5 * (lo + hi))};
}

Image axisSlice(const Volume& volume, SliceAxis axis, int index, const WindowLevel& wl) {
  const openvdb::Coord d = volume.info.dims;
  const int a = axis == SliceAxis::Axial ? 2 : axis == SliceAxis::Coronal ? 1 : 0;
  if (index < 0 || index >= d[a])
    throw Error("--index " + std::to_string(index) + ": outside 0.." + std::to_string(d[a] - 1));
  // Radiological layout: axial shows i across and j down; coronal i across, k up; sagittal j across, k up.
  const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
  // Square pixels in mm, the finer in-plane spacing each (a 0.5 x 2.5 mm sagittal plane is not
  // squashed), at most kMaxSide pixels a side.
  constexpr double kMaxSide = 8192.0;
  const Vec3d& spacing = volume.info.spacing;
  const double extentU = d[u] * spacing[u], extentV = d[v] * spacing[v];
  const double pixel = std::max(std::min(spacing[u], spacing[v]), std::max(extentU, extentV) / kMaxSide);
  const int width = std::max(1, int(std::lround(extentU / pixel))), height = std::max(1, int(std::lround(extentV / pixel)));
  const double stepU = extentU / width / spacing[u], stepV = extentV / height / spacing[v];  // voxels per pixel
  return sampleImage(volume, width, height, wl, [&](int x, int y) {
    Vec3d p;
    p[a] = index;
    p[u] = (x + 0.5) * stepU - 0.5;  // pixel centres over voxel centres: one pixel a voxel reads each voxel
    const double down = (y + 0.5) * stepV - 0.5;
    p[v] = a == 2 ? down : d[v] - 1 - down;
    return p;
  });
}

Image obliqueSlice(const Volume& volume, const Vec3d& point, const Vec3d& normal, const WindowLevel& wl, int size) {
  if (normal.length() < 1e-9) throw Error("--normal: must not be the zero vector");
  const Vec3d n = normal.unitSafe();
  const Vec3d helper = std::abs(n.z()) < 0.9 ? Vec3d(0, 0, 1) : Vec3d(0, 1, 0);
  const Vec3d u = helper.cross(n).unitSafe(), v = n.cross(u);
  const Vec3d extent = volume.info.spacing * Vec3d(volume.info.dims.asVec3d());
  const double span = extent.length(), pixel = span / size;
  const auto& xform = volume.grid->transform();
  return sampleImage(volume, size, size, wl, [&](int x, int y) {
    const Vec3d world = point + u * ((x + 0.5 - size / 2.0) * pixel) - v * ((y + 0.5 - size / 2.0) * pixel);
    return xform.worldToIndex(world);
  });
}

Image sliceOf(const Volume& volume, const SliceRequest& request) {
  if (request.window && !(*request.window > 0.0f && std::isfinite(*request.window)))
    throw Error("window " + std::to_string(*request.window) + ": the window must be positive");
  if (request.level && !std::isfinite(*request.level)) throw Error("the level must be a finite value");
  WindowLevel wl = defaultWindowLevel(volume.info);  // a constant scan's may be 0 wide: a threshold
  if (request.window) wl.window = *request.window;
  if (request.level) wl.level = *request.level;
  if (request.plane) return obliqueSlice(volume, request.plane->point, request.plane->normal, wl, request.plane->size);
  const int a = request.axis == SliceAxis::Axial ? 2 : request.axis == SliceAxis::Coronal ? 1 : 0;
  return axisSlice(volume, request.axis, request.index ? *request.index : volume.info.dims[a] / 2, wl);
}

}  // namespace voxlens
