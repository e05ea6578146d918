#include <voxlens/render/Raycaster.h>

#include "TransferTable.h"

#include <openvdb/tools/RayIntersector.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

namespace voxlens {

using openvdb::Coord;
using render_internal::TransferTable;
using openvdb::Vec3d;

namespace {

constexpr int kBlock = 8;
constexpr int kTile = 16;

struct Range {
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  void add(float v) { lo = std::min(lo, v); hi = std::max(hi, v); }
  void add(const Range& r) { lo = std::min(lo, r.lo); hi = std::max(hi, r.hi); }
};

struct CoordHash {
  size_t operator()(const Coord& c) const {
    return size_t(c.x()) * 73856093u ^ size_t(c.y()) * 19349663u ^ size_t(c.z()) * 83492791u;
  }
};

/// What a ray needs of the volume, in index space: where it enters and leaves the sampled box
/// [0, dims-1]^3, and the linear map taking index-space gradients to world-space normals.
struct RayFrame {
  Vec3d origin, direction;  // index space, unit direction
  double worldPerIndex = 1.0;
  double tEnter = 0.0, tExit = -1.0;
};

RayFrame toIndexSpace(const Ray& world, const openvdb::math::Transform& xform, const Coord& dims) {
  RayFrame f;
  f.origin = xform.worldToIndex(world.origin);
  const Vec3d ahead = xform.worldToIndex(world.origin + world.direction) - f.origin;
  const double length = ahead.length();
  f.direction = ahead / length;
  f.worldPerIndex = 1.0 / length;
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double lo = 0.0, hi = double(dims[a] - 1);
    if (std::abs(f.direction[a]) < 1e-12) {
      if (f.origin[a] < lo || f.origin[a] > hi) return f;
      continue;
    }
    double ta = (lo - f.origin[a]) / f.direction[a], tb = (hi - f.origin[a]) / f.direction[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  f.tEnter = t0;
  f.tExit = t1;
  return f;
}

/// Deterministic per-pixel offset in [0, 1) for jittered first samples.
double pixelJitter(int x, int y) {
  std::uint32_t h = std::uint32_t(x) * 0x9E3779B1u ^ std::uint32_t(y) * 0x85EBCA77u;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  return double(h & 0xffffff) / double(0x1000000);
}

/// Trilinear value and its exact gradient from the 8 corners of a cell (bit 0: +x, 1: +y, 2: +z).
/// The gradient comes with the value at no extra lookup, where central differences need six
/// more samples.
float trilinear(const float v[8], const Vec3d& u, Vec3d& gradient) {
  const float ux = float(u.x()), uy = float(u.y()), uz = float(u.z());
  auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
  const float c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
  const float c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
  const float c0 = lerp(c00, c10, uy), c1 = lerp(c01, c11, uy);
  gradient = Vec3d(lerp(lerp(v[1] - v[0], v[3] - v[2], uy), lerp(v[5] - v[4], v[7] - v[6], uy), uz),
                   lerp(c10 - c00, c11 - c01, uz), c1 - c0);
  return lerp(c0, c1, uz);
}

/// Trilinear samples of the sparse grid: one leaf lookup when the cell lies inside a leaf.
class GridSampler {
 public:
  using LeafT = openvdb::FloatTree::LeafNodeType;
  explicit GridSampler(const openvdb::FloatTree& tree) : acc_(tree) {}
  float operator()(const Vec3d& p, Vec3d& gradient) {
    const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
    if (i != cell_[0] || j != cell_[1] || k != cell_[2]) {  // consecutive samples often share a cell
      cell_[0] = i;
      cell_[1] = j;
      cell_[2] = k;
      const Coord ijk(i, j, k);
      const LeafT* leaf = acc_.probeConstLeaf(ijk);
      if (leaf && (ijk.x() & 7) < 7 && (ijk.y() & 7) < 7 && (ijk.z() & 7) < 7) {
        const float* data = leaf->buffer().data() + LeafT::coordToOffset(ijk);
        static constexpr int kCorner[8] = {0, 64, 8, 72, 1, 65, 9, 73};  // leaf strides: x 64, y 8, z 1
        for (int c = 0; c < 8; ++c) corners_[c] = data[kCorner[c]];
      } else {
        for (int c = 0; c < 8; ++c) corners_[c] = acc_.getValue(ijk.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
      }
    }
    return trilinear(corners_, p - Vec3d(i, j, k), gradient);
  }

 private:
  int cell_[3] = {std::numeric_limits<int>::min(), 0, 0};
  float corners_[8];
  // Unregistered accessor: registering one with the tree per ray costs a lock and an allocation.
  openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc_;
};

struct ShadingFrame {
  openvdb::Mat3d gradientToWorld;  // index-space gradient -> world-space gradient
  Vec3d light, halfway;            // world, unit
};

/// Front-to-back compositing of one ray over the samples k whose positions lie in the
/// intervals produced by nextInterval(t0, t1); sampler(p) is the value at index position p.
template <typename Sampler, typename Intervals>
Rgba marchRay(const RayFrame& f, double tStart, const TransferTable& tf, const RenderSettings& s,
              const ShadingFrame& light, Sampler& sampler, Intervals&& nextInterval, float& depth,
              std::uint64_t& samples) {
  Rgba out;
  long kDone = -1;
  double t0, t1;
  while (nextInterval(t0, t1)) {
    t0 = std::max(t0, f.tEnter);
    t1 = std::min(t1, f.tExit);
    if (t1 < t0) continue;
    // Interval ends are widened by a hair: an extra sample is exact, a lost one is not.
    const long kBegin = std::max(kDone + 1, long(std::ceil((t0 - tStart) / s.step - 1e-6)));
    const long kEnd = long(std::floor((t1 - tStart) / s.step + 1e-6));
    for (long k = std::max(0L, kBegin); k <= kEnd; ++k) {
      kDone = k;
      const double t = tStart + double(k) * s.step;
      if (t > f.tExit + 1e-9) return out;
      const Vec3d p = f.origin + f.direction * t;
      Vec3d g;
      const float value = sampler(p, g);
      ++samples;
      Rgba c = tf(value);
      if (c.a <= 0.0f) continue;
      const float alpha = c.a;
      if (std::isinf(depth)) depth = float(t * f.worldPerIndex);
      if (s.shading.enabled) {
        const Vec3d n = light.gradientToWorld * g;
        const double length = n.length();
        if (length > 1e-6) {
          const Vec3d unit = n / length;
          const float diffuse = float(std::abs(unit.dot(light.light)));
          const float spec = s.shading.specular * float(std::pow(std::abs(unit.dot(light.halfway)), s.shading.shininess));
          const float shade = s.shading.ambient + s.shading.diffuse * diffuse;
          c.r = c.r * shade + spec;
          c.g = c.g * shade + spec;
          c.b = c.b * shade + spec;
        }
      }
      const float w = (1.0f - out.a) * alpha;
      out.r += w * c.r;
      out.g += w * c.g;
      out.b += w * c.b;
      out.a += w;
      if (out.a >= s.earlyTermination) return out;
    }
  }
  return out;
}

/// World gradient = (index-to-world Jacobian)^-T * index gradient.
openvdb::Mat3d gradientToWorld(const openvdb::math::Transform& xform) {
  const openvdb::Mat4d m = xform.baseMap()->getAffineMap()->getMat4();
  return m.getMat3().inverse();  // OpenVDB's row-vector convention: this is J^-T
}

ShadingFrame shadingFrame(const openvdb::Mat3d& toWorld, const Vec3d& rayDirection, const Shading& shading) {
  ShadingFrame frame;
  frame.gradientToWorld = toWorld;
  const Vec3d view = -rayDirection;
  frame.light = shading.lightDirection ? shading.lightDirection->unitSafe() : view;
  frame.halfway = (frame.light + view).unitSafe();
  return frame;
}

/// Renders every pixel by calling shadePixel(x, y, image) over screen tiles in parallel.
template <typename ShadePixel>
bool forEachTile(int width, int height, const std::atomic<bool>* cancel, const ShadePixel& shadePixel) {
  const int tilesX = (width + kTile - 1) / kTile, tilesY = (height + kTile - 1) / kTile;
  std::atomic<bool> stopped{false};
  tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      stopped = true;
      return;
    }
    const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
    for (int y = y0; y < std::min(y0 + kTile, height); ++y)
      for (int x = x0; x < std::min(x0 + kTile, width); ++x) shadePixel(x, y);
  });
  return !stopped;
}

int scaled(int size, double scale) { return std::max(1, int(std::lround(size * scale))); }

}  // namespace

void validateRenderSettings(const RenderSettings& s) {
  if (s.width <= 0 || s.height <= 0 || s.width > 16384 || s.height > 16384)
    throw Error("--size " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                ": image sides must be 1..16384 pixels");
  if (!(s.step > 0.0) || s.step > 16.0) throw Error("--step must be in (0, 16] voxels");
  if (!(s.resolutionScale > 0.0) || s.resolutionScale > 1.0) throw Error("resolution scale must be in (0, 1]");
  if (!(s.earlyTermination > 0.0f) || s.earlyTermination > 1.0f) throw Error("early termination must be in (0, 1]");
}

struct Raycaster::Impl {
  openvdb::FloatGrid::ConstPtr grid;
  Coord dims;
  float background;
  float valueLo, valueHi;  // range of every value a sample can interpolate
  /// Every block whose samples can see a stored value, with the range of values they interpolate.
  std::vector<std::pair<Coord, Range>> candidates;
  openvdb::MaskGrid::Ptr mask;  // blocks visible under the current transfer function
  using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::MaskGrid>;
  std::unique_ptr<Intersector> intersector;  // built once per mask; threads use copies
  bool skipAll = false;         // nothing visible at all
  bool skipNone = false;        // the background itself is visible: march everything
};

Raycaster::Raycaster(const Volume& volume) : impl_(std::make_unique<Impl>()) {
  impl_->grid = volume.grid;
  impl_->dims = volume.info.dims;
  impl_->background = volume.grid->background();
  // Value range of every stored 8^3 block (leaves and tiles).
  std::unordered_map<Coord, Range, CoordHash> blocks;
  const auto& tree = volume.grid->tree();
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
    Range r;
    for (auto v = leaf->cbeginValueAll(); v; ++v) r.add(*v);
    blocks[leaf->origin()] = r;
  }
  for (auto tile = tree.cbeginValueOn(); tile; ++tile) {
    if (tile.isVoxelValue()) continue;
    const openvdb::CoordBBox box = tile.getBoundingBox();
    for (int z = box.min().z(); z <= box.max().z(); z += kBlock)
      for (int y = box.min().y(); y <= box.max().y(); y += kBlock)
        for (int x = box.min().x(); x <= box.max().x(); x += kBlock) blocks[Coord(x, y, z)].add(*tile);
  }
  // A sample in block B interpolates voxels of B and of its upper neighbours; so every block
  // whose upper neighbourhood holds a stored block is a candidate, with the union of ranges.
  std::unordered_map<Coord, Range, CoordHash> hulls;
  for (const auto& [origin, range] : blocks)
    for (int dz = 0; dz <= 1; ++dz)
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) hulls[origin - Coord(dx * kBlock, dy * kBlock, dz * kBlock)];
  for (auto& [origin, hull] : hulls)
    for (int dz = 0; dz <= 1; ++dz)
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) {
          const auto it = blocks.find(origin + Coord(dx * kBlock, dy * kBlock, dz * kBlock));
          if (it != blocks.end()) hull.add(it->second);
          else hull.add(impl_->background);
        }
  Range all;
  all.add(impl_->background);
  for (const auto& [origin, range] : blocks) all.add(range);
  impl_->valueLo = all.lo;
  impl_->valueHi = all.hi;
  impl_->candidates.assign(hulls.begin(), hulls.end());
  std::sort(impl_->candidates.begin(), impl_->candidates.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  setTransferFunction(baggagePreset(0.0));
}

Raycaster::~Raycaster() = default;

void Raycaster::setTransferFunction(const TransferFunction& tf) {
  const auto start = std::chrono::steady_clock::now();
  tf_ = tf;
  const TransferTable table(tf, impl_->valueLo, impl_->valueHi, 1.0);  // zero opacity does not depend on the step
  impl_->skipNone = table(impl_->background).a > 0.0f;
  // The mask keeps the default unit transform: rays reach it in index space, and OpenVDB's
  // intersector refuses non-uniform voxels (CT slices are often thicker than their pixels).
  impl_->mask = openvdb::MaskGrid::create(false);
  auto& tree = impl_->mask->tree();
  openvdb::MaskGrid::Accessor acc = impl_->mask->getAccessor();
  for (const auto& [origin, range] : impl_->candidates)
    if (table.maxOpacity(range.lo, range.hi) > 0.0f) acc.addTile(1, origin, true, true);
  impl_->skipAll = !impl_->skipNone && tree.activeTileCount() == 0 && tree.leafCount() == 0;
  impl_->intersector = impl_->skipAll ? nullptr : std::make_unique<Impl::Intersector>(*impl_->mask);
  maskBuildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::size_t Raycaster::visibleBlocks() const { return std::size_t(impl_->mask->tree().activeTileCount()); }

openvdb::BBoxd Raycaster::worldBounds() const {
  // The active voxels (what can be seen), or the whole volume when none is active.
  openvdb::CoordBBox active = impl_->grid->evalActiveVoxelBoundingBox();
  if (active.empty()) active = openvdb::CoordBBox(Coord(0), impl_->dims - Coord(1));
  openvdb::BBoxd box;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3d ijk(corner & 1 ? active.max().x() : active.min().x(), corner & 2 ? active.max().y() : active.min().y(),
                    corner & 4 ? active.max().z() : active.min().z());
    box.expand(impl_->grid->indexToWorld(ijk));
  }
  return box;
}

Image Raycaster::render(const Camera& camera, const RenderSettings& settings, const std::atomic<bool>* cancel,
                        RenderStats* stats) const {
  validateRenderSettings(settings);
  const int width = scaled(settings.width, settings.resolutionScale);
  const int height = scaled(settings.height, settings.resolutionScale);
  Image image(width, height);
  const auto& xform = impl_->grid->transform();
  std::atomic<std::uint64_t> samples{0};
  const openvdb::Mat3d toWorld = gradientToWorld(xform);
  const TransferTable table(tf_, impl_->valueLo, impl_->valueHi, settings.step);
  std::unique_ptr<tbb::enumerable_thread_specific<Impl::Intersector>> intersectors;
  if (impl_->intersector) intersectors = std::make_unique<tbb::enumerable_thread_specific<Impl::Intersector>>(*impl_->intersector);
  const bool done = forEachTile(width, height, cancel, [&](int x, int y) {
    const Ray ray = camera.rayThrough(x + 0.5, y + 0.5, width, height);
    const RayFrame f = toIndexSpace(ray, xform, impl_->dims);
    if (f.tExit < f.tEnter || impl_->skipAll) return;
    thread_local std::uint64_t counted = 0;
    counted = 0;
    const double tStart = f.tEnter + (settings.jitter ? pixelJitter(x, y) * settings.step : 0.0);
    const ShadingFrame light = shadingFrame(toWorld, ray.direction, settings.shading);
    GridSampler sampler(impl_->grid->tree());
    float& depth = image.depth[size_t(y) * size_t(width) + size_t(x)];
    Rgba& out = image.at(x, y);
    if (!settings.skipEmptySpace || impl_->skipNone) {
      bool once = true;
      out = marchRay(f, tStart, table, settings, light, sampler, [&](double& t0, double& t1) {
        t0 = f.tEnter; t1 = f.tExit; return std::exchange(once, false);
      }, depth, counted);
    } else {
      auto& intersector = intersectors->local();
      const openvdb::math::Ray<double> iray(f.origin, f.direction);
      if (!intersector.setIndexRay(iray)) return;
      out = marchRay(f, tStart, table, settings, light, sampler,
                     [&](double& t0, double& t1) { return intersector.march(t0, t1); }, depth, counted);
    }
    samples += counted;
  });
  if (stats) {
    stats->samples = samples;
    stats->cancelled = !done;
  }
  return image;
}

Image renderReference(const std::vector<float>& dense, const Coord& dims, float background,
                      const openvdb::math::Transform& xform, const TransferFunction& tf, const Camera& camera,
                      const RenderSettings& settings) {
  validateRenderSettings(settings);
  const int width = scaled(settings.width, settings.resolutionScale);
  const int height = scaled(settings.height, settings.resolutionScale);
  Image image(width, height);
  const auto [lo, hi] = std::minmax_element(dense.begin(), dense.end());
  const TransferTable table(tf, std::min(*lo, background), std::max(*hi, background), settings.step);
  auto voxel = [&](int i, int j, int k) {
    if (i < 0 || j < 0 || k < 0 || i >= dims.x() || j >= dims.y() || k >= dims.z()) return background;
    return dense[size_t(i) + size_t(dims.x()) * (size_t(j) + size_t(dims.y()) * size_t(k))];
  };
  auto sampler = [&](const Vec3d& p, Vec3d& gradient) {
    const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
    float v[8];
    for (int c = 0; c < 8; ++c) v[c] = voxel(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
    return trilinear(v, p - Vec3d(i, j, k), gradient);
  };
  const openvdb::Mat3d toWorld = gradientToWorld(xform);
  forEachTile(width, height, nullptr, [&](int x, int y) {
    const Ray ray = camera.rayThrough(x + 0.5, y + 0.5, width, height);
    const RayFrame f = toIndexSpace(ray, xform, dims);
    if (f.tExit < f.tEnter) return;
    const double tStart = f.tEnter + (settings.jitter ? pixelJitter(x, y) * settings.step : 0.0);
    const ShadingFrame light = shadingFrame(toWorld, ray.direction, settings.shading);
    std::uint64_t samples = 0;
    bool once = true;
    image.at(x, y) = marchRay(f, tStart, table, settings, light, sampler, [&](double& t0, double& t1) {
      t0 = f.tEnter; t1 = f.tExit; return std::exchange(once, false);
    }, image.depth[size_t(y) * size_t(width) + size_t(x)], samples);
  });
  return image;
}

}  // namespace voxlens
