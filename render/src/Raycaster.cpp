#include <voxlens/render/Raycaster.h>

#include "FrameTracer.h"

#include <openvdb/tree/LeafManager.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <chrono>
#include <functional>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec3d;
using namespace render_internal;

/// The volume's blocks and skip structures (SkipMap.h).
struct Raycaster::Impl : VolumeBlocks {
  using VolumeBlocks::VolumeBlocks;
};

namespace {

/// The order of a tile's rays: a full tile's in Z order, so that the rays a packet marches
/// together cover a compact block of pixels (4x2 on AVX2, 4x4 on AVX-512) and meet the same
/// cells (2 to 4% of a frame here, against rows of 8 or 16); a partial tile's at the image's edges row
/// by row from (x0, y0).
struct TileOrder {
  int x0, y0, width, height;
  /// The image pixel of ray i.
  std::pair<int, int> pixel(int i) const {
    if (width != kTile || height != kTile) return {x0 + i % width, y0 + i / width};
    int x = 0, y = 0;
    for (int bit = 0; (1 << bit) < kTile; ++bit) {
      x |= ((i >> (2 * bit)) & 1) << bit;
      y |= ((i >> (2 * bit + 1)) & 1) << bit;
    }
    return {x0 + x, y0 + y};
  }
  int rays() const { return width * height; }
  /// Where ray i goes, through its pixel's centre.
  auto rayAt(bool jitter) const {
    return [this, jitter](int i) {
      const auto [x, y] = pixel(i);
      return FrameTracer::RayAt{x + 0.5, y + 0.5, jitter ? pixelJitter(x, y) : 0.0};
    };
  }
};

}  // namespace

void validateRenderSettings(const RenderSettings& s) {
  if (s.width <= 0 || s.height <= 0 || s.width > 16384 || s.height > 16384)
    throw Error("--size " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                ": image sides must be 1..16384 pixels");
  if (!(s.step > 0.0) || s.step > 16.0) throw Error("--step must be in (0, 16] voxels");
  if (!(s.resolutionScale > 0.0) || s.resolutionScale > 1.0) throw Error("resolution scale must be in (0, 1]");
  if (!(s.earlyTermination > 0.0f) || s.earlyTermination > 1.0f) throw Error("early termination must be in (0, 1]");
}

SampledValues SampledValues::with(const SampledValues& other) const {
  return {std::min(lo, other.lo), std::max(hi, other.hi), integral && other.integral};
}

SampledValues SampledValues::of(float value) { return {value, value, value == std::nearbyint(value)}; }

SampledValues sampledValues(const openvdb::FloatGrid& grid) {
  SampledValues values = SampledValues::of(grid.background());
  forEachTileBlock(grid.tree(), [&](const Coord&, float value) { values = values.with(SampledValues::of(value)); });
  const openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(grid.tree());
  return tbb::parallel_reduce(
      leaves.leafRange(), values,
      [&](const auto& range, SampledValues part) {
        for (auto leaf = range.begin(); leaf; ++leaf)
          for (auto v = leaf->cbeginValueAll(); v; ++v) part = part.with(SampledValues::of(*v));
        return part;
      },
      [](const SampledValues& a, const SampledValues& b) { return a.with(b); });
}

Raycaster::Raycaster(const Volume& volume) : impl_(std::make_unique<Impl>(volume, std::nullopt)) {
  setTransferFunction(tf_);  // none: nothing is visible until the application picks one
}

Raycaster::Raycaster(const Volume& volume, const SampledValues& values) : impl_(std::make_unique<Impl>(volume, values)) {
  setTransferFunction(tf_);
}

Raycaster::~Raycaster() = default;

void Raycaster::setTransferFunction(const TransferFunction& tf) {
  const auto start = std::chrono::steady_clock::now();
  tf_ = tf;
  impl_->setVisibility(std::make_unique<TransferTable>(tf, impl_->valueLo, impl_->valueHi, 1.0));
  maskBuildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::size_t Raycaster::visibleBlocks() const { return impl_->skip.slots; }

openvdb::BBoxd Raycaster::worldBounds() const {
  // The active voxels (what can be seen), or the whole volume when none is active.
  openvdb::CoordBBox active = impl_->grid->evalActiveVoxelBoundingBox();
  if (active.empty()) active = openvdb::CoordBBox(Coord(0), impl_->dims - Coord(1));
  return worldBoxOf(*impl_->grid, active);
}

openvdb::BBoxd worldBoxOf(const openvdb::GridBase& grid, const openvdb::CoordBBox& voxels) {
  openvdb::BBoxd box;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3d ijk(corner & 1 ? voxels.max().x() : voxels.min().x(), corner & 2 ? voxels.max().y() : voxels.min().y(),
                    corner & 4 ? voxels.max().z() : voxels.min().z());
    box.expand(grid.indexToWorld(ijk));
  }
  return box;
}

namespace {

/// The settings with a view that hides nothing (an empty mask, not "only") taken as no view: a
/// frame with a view mask marches every cell when cut-away voxels could show, and tests each
/// sample's voxel, which a frame with nothing erased need not pay for.
RenderSettings withoutEmptyView(const RenderSettings& settings) {
  RenderSettings used = settings;
  if (used.view.mask && !used.view.only && used.view.mask->empty()) used.view.mask = nullptr;
  return used;
}

}  // namespace

Image Raycaster::render(const Camera& camera, const RenderSettings& settings, const std::atomic<bool>* cancel,
                        RenderStats* stats) const {
  Image image;
  render(camera, settings, image, cancel, stats);
  return image;
}

void Raycaster::render(const Camera& camera, const RenderSettings& settings, Image& image,
                       const std::atomic<bool>* cancel, RenderStats* stats) const {
  validateRenderSettings(settings);
  const RenderSettings used = withoutEmptyView(settings);
  FrameTracer tracer(*impl_, tf_, camera, used);
  image.resize(tracer.width, tracer.height);
  if (tracer.blank()) {
    std::fill(image.pixels.begin(), image.pixels.end(), Rgba{});
    std::fill(image.depth.begin(), image.depth.end(), std::numeric_limits<float>::infinity());
    if (stats) *stats = RenderStats{};
    return;
  }
  tbb::enumerable_thread_specific<std::uint64_t> samples(0);
  const auto makeState = [&]() -> std::uint64_t& { return samples.local(); };
  const bool done = forEachTile(image.width, image.height, cancel, makeState, [&](std::uint64_t& tileSamples, int x0, int y0, int x1, int y1) {
    const TileOrder tile{x0, y0, x1 - x0, y1 - y0};
    NoSampleObserver none;
    tracer.traceRays(tile.rays(), tile.rayAt(settings.jitter), none,
                     [&](int i, const Composite& acc) {
                       const auto [x, y] = tile.pixel(i);
                       image.at(x, y) = acc.out;
                       image.depth[size_t(y) * size_t(image.width) + size_t(x)] = acc.depth;
                       tileSamples += acc.samples;
                     });
  });
  if (stats) {
    stats->samples = samples.combine(std::plus<std::uint64_t>());
    stats->cancelled = !done;
    stats->blocksLeftOut = tracer.blocksLeftOut();
  }
}

std::vector<RaySample> Raycaster::probe(const Camera& camera, const RenderSettings& settings, double x, double y) const {
  validateRenderSettings(settings);
  const RenderSettings used = withoutEmptyView(settings);
  FrameTracer tracer(*impl_, tf_, camera, used);
  std::vector<RaySample> samples;
  if (tracer.blank()) return samples;
  const double scale = double(tracer.width) / double(settings.width);
  const openvdb::math::Transform& xform = impl_->grid->transform();
  auto record = [&](int, const Vec3d& p, double depth, float value, float alpha, float weight) {
    samples.push_back({xform.indexToWorld(p), depth, value, alpha, weight});
    return SampleUse::Composite;
  };
  const FrameTracer::RayAt ray{x * scale, y * scale, settings.jitter ? pixelJitter(int(x * scale), int(y * scale)) : 0.0};
  tracer.traceRays(1, [&](int) { return ray; }, record, [](int, const Composite&) {});
  return samples;
}

std::vector<float> Raycaster::maskShare(const Camera& camera, const RenderSettings& settings,
                                        const openvdb::MaskGrid& mask) const {
  validateRenderSettings(settings);
  const RenderSettings used = withoutEmptyView(settings);
  FrameTracer tracer(*impl_, tf_, camera, used);
  std::vector<float> share(size_t(tracer.width) * size_t(tracer.height), 0.0f);
  if (tracer.blank()) return share;
  const auto makeState = [&] { return mask.getConstAccessor(); };
  forEachTile(tracer.width, tracer.height, nullptr, makeState, [&](openvdb::MaskGrid::ConstAccessor& inMask, int x0, int y0, int x1, int y1) {
    const TileOrder tile{x0, y0, x1 - x0, y1 - y0};
    float inside[kTile * kTile] = {};  // per ray of the tile
    auto count = [&](int i, const Vec3d& p, double, float, float, float weight) {
      if (inMask.isValueOn(Coord::round(p))) inside[i] += weight;
      return SampleUse::Composite;
    };
    tracer.traceRays(tile.rays(), tile.rayAt(settings.jitter), count, [&](int i, const Composite& acc) {
      const auto [x, y] = tile.pixel(i);
      if (acc.out.a > 0.0f) share[size_t(y) * size_t(tracer.width) + size_t(x)] = inside[i] / acc.out.a;
    });
  });
  return share;
}

void Raycaster::traceRays(const Camera& camera, const RenderSettings& settings, const std::vector<openvdb::Vec2d>& pixels,
                          const SampleVisitor& visit) const {
  validateRenderSettings(settings);
  const RenderSettings used = withoutEmptyView(settings);
  FrameTracer tracer(*impl_, tf_, camera, used);
  if (tracer.blank()) return;
  const double scale = double(tracer.width) / double(settings.width);
  // One matrix instead of the transform's virtual map: it runs for every visible sample.
  const openvdb::Mat4d indexToWorld = impl_->grid->transform().baseMap()->getAffineMap()->getMat4();
  tbb::parallel_for(tbb::blocked_range<size_t>(0, pixels.size(), 64), [&](const tbb::blocked_range<size_t>& range) {
    const size_t first = range.begin();
    const auto rayAt = [&](int i) {
      const double x = pixels[first + size_t(i)].x() * scale, y = pixels[first + size_t(i)].y() * scale;
      return FrameTracer::RayAt{x, y, settings.jitter ? pixelJitter(int(x), int(y)) : 0.0};
    };
    auto observe = [&](int i, const Vec3d& p, double depth, float value, float alpha, float weight) {
      return visit(first + size_t(i), RaySample{indexToWorld.transform(p), depth, value, alpha, weight}, Coord::round(p));
    };
    tracer.traceRays(int(range.size()), rayAt, observe, [](int, const Composite&) {});
  });
}

const openvdb::FloatGrid& Raycaster::grid() const { return *impl_->grid; }

}  // namespace voxlens
