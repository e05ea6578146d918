#include <voxlens/render/Raycaster.h>

#include "TransferTable.h"

#include <openvdb/tools/RayIntersector.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>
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

/// A ray in the volume's index space, and where it enters and leaves the sampled box [0, dims-1]^3.
struct RayFrame {
  Vec3d origin, direction;  // index space, unit direction
  Vec3d inverseDirection;   // 1 / direction per axis (infinite along axes the ray does not move)
  double worldPerIndex = 1.0;
  double tEnter = 0.0, tExit = -1.0;
};

/// The world-to-index map as one matrix, applied inline (the Transform's virtual maps cost more
/// per ray than the rest of the ray setup).
struct IndexMap {
  openvdb::Mat4d worldToIndex;
  explicit IndexMap(const openvdb::math::Transform& xform)
      : worldToIndex(xform.baseMap()->getAffineMap()->getMat4().inverse()) {}
};

RayFrame toIndexSpace(const Ray& world, const IndexMap& map, const Coord& dims) {
  RayFrame f;
  f.origin = map.worldToIndex.transform(world.origin);
  const Vec3d ahead = map.worldToIndex.transform3x3(world.direction);
  const double length = ahead.length();
  f.direction = ahead / length;
  for (int a = 0; a < 3; ++a) f.inverseDirection[a] = 1.0 / f.direction[a];
  f.worldPerIndex = 1.0 / length;
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double lo = 0.0, hi = double(dims[a] - 1);
    if (std::abs(f.direction[a]) < 1e-12) {
      if (f.origin[a] < lo || f.origin[a] > hi) return f;
      continue;
    }
    double ta = (lo - f.origin[a]) * f.inverseDirection[a], tb = (hi - f.origin[a]) * f.inverseDirection[a];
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

/// The 8 corner values of a trilinear cell (bit 0: +x, 1: +y, 2: +z) and a position in it.
struct Cell {
  float v[8];
  float ux = 0, uy = 0, uz = 0;

  static float lerp(float a, float b, float t) { return a + (b - a) * t; }
  float value() const {
    const float c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
    const float c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
    return lerp(lerp(c00, c10, uy), lerp(c01, c11, uy), uz);
  }
  /// The exact gradient of the trilinear interpolant (index space): it comes with the corners the
  /// value used, where central differences would need six more samples.
  Vec3d gradient() const {
    const float c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
    const float c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
    return Vec3d(lerp(lerp(v[1] - v[0], v[3] - v[2], uy), lerp(v[5] - v[4], v[7] - v[6], uy), uz),
                 lerp(c10 - c00, c11 - c01, uz), lerp(c01, c11, uy) - lerp(c00, c10, uy));
  }
  void setPosition(const Vec3d& p, int i, int j, int k) {
    ux = float(p.x() - i);
    uy = float(p.y() - j);
    uz = float(p.z() - k);
  }
};

/// What rays need of a visible 8^3 block, built on first use: which of its 512 cells can be
/// visible (bit y*8 + z of word x), and a copy of the 9^3 values its cells interpolate (the
/// block and the first layer of its upper neighbours), so samples need no tree lookups.
struct VisibleBlock {
  static constexpr int kSide = 9;
  std::atomic<int> state{0};  // 0 empty, 1 being filled, 2 ready
  std::uint64_t bits[8] = {};
  std::unique_ptr<float[]> values;  // index (x * 9 + y) * 9 + z
  bool visible(int x, int y, int z) const { return (bits[x] >> ((y << 3) | z)) & 1u; }
  std::uint8_t groups = 0;  // bit (x/4)*4 + (y/4)*2 + z/4: some cell of that 4^3 group is visible
  bool groupEmpty(int x, int y, int z) const { return !((groups >> (((x >> 2) << 2) | ((y >> 2) << 1) | (z >> 2))) & 1u); }
  bool empty() const {
    std::uint64_t any = 0;
    for (auto b : bits) any |= b;
    return any == 0;
  }
  const float* at(int x, int y, int z) const { return values.get() + (x * kSide + y) * kSide + z; }
};

/// Ray parameter at which the ray leaves the box [lo, lo + size)^3 it is in.
double exitOfBox(const RayFrame& f, const Coord& lo, int size) {
  double exit = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (f.direction[a] == 0.0) continue;
    const double plane = f.direction[a] > 0.0 ? double(lo[a] + size) : double(lo[a]);
    exit = std::min(exit, (plane - f.origin[a]) * f.inverseDirection[a]);
  }
  return exit;
}

struct ShadingFrame {
  openvdb::Mat3d gradientToWorld;  // index-space gradient -> world-space gradient
  Vec3d light, halfway;            // world, unit
};

/// Front-to-back compositing of one ray over the samples k whose positions lie in the
/// intervals produced by nextInterval(t0, t1). sampler.at(p, value) gives the value at index
/// position p, or false for a cell known to be invisible; sampler.gradient() its gradient.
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
      float value;
      if (!sampler.at(f.origin + f.direction * t, value)) {
        // Empty blocks and empty 4^3 groups are left in one leap: every sample before the first
        // one past the region's exit lies inside it.
        const double exit = sampler.emptyRegionExit(f);
        if (exit > t) k = std::max(k, long(std::ceil((exit - tStart) / s.step - 1e-9)) - 1);
        continue;
      }
      ++samples;
      Rgba c = tf(value);
      if (c.a <= 0.0f) continue;
      if (std::isinf(depth)) depth = float(t * f.worldPerIndex);
      if (s.shading.enabled) {
        const Vec3d n = light.gradientToWorld * sampler.gradient();
        const double length = n.length();
        if (length > 1e-6) {
          const Vec3d unit = n / length;
          const float diffuse = float(std::abs(unit.dot(light.light)));
          const float spec = s.shading.specular * std::pow(float(std::abs(unit.dot(light.halfway))), s.shading.shininess);
          const float shade = s.shading.ambient + s.shading.diffuse * diffuse;
          c.r = c.r * shade + spec;
          c.g = c.g * shade + spec;
          c.b = c.b * shade + spec;
        }
      }
      const float w = (1.0f - out.a) * c.a;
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

/// Renders every pixel over 16x16 screen tiles in parallel: each tile makes its own state once
/// (samplers, accessors, counters) and calls shadePixel(state, x, y) for its pixels, so that
/// neighbouring rays share warm accessor caches.
template <typename MakeState, typename ShadePixel>
bool forEachTile(int width, int height, const std::atomic<bool>* cancel, const MakeState& makeState,
                 const ShadePixel& shadePixel) {
  const int tilesX = (width + kTile - 1) / kTile, tilesY = (height + kTile - 1) / kTile;
  std::atomic<bool> stopped{false};
  tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      stopped = true;
      return;
    }
    auto state = makeState();
    const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
    for (int y = y0; y < std::min(y0 + kTile, height); ++y)
      for (int x = x0; x < std::min(x0 + kTile, width); ++x) shadePixel(state, x, y);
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

  // Built for each transfer function:
  std::unique_ptr<TransferTable> visibility;  // step 1: whether an opacity is zero does not depend on the step
  openvdb::Int32Grid::Ptr blocks;             // visible 8^3 blocks, as tiles holding their slot
  std::unique_ptr<VisibleBlock[]> visibleBlocks;  // per slot, filled when a ray first needs it
  using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::Int32Grid>;
  std::unique_ptr<Intersector> intersector;   // built once per transfer function; threads use copies
  bool skipAll = false;                       // nothing visible at all
  bool skipNone = false;                      // the background itself is visible: march everything

  /// A visible block's cells and values: a cell is visible iff the table gives some opacity to
  /// the range of its 8 corners, which holds every value interpolated in it.
  const VisibleBlock& visibleBlock(int slot, const Coord& origin) const {
    VisibleBlock& block = visibleBlocks[size_t(slot)];
    if (block.state.load(std::memory_order_acquire) == 2) return block;
    int expected = 0;
    if (!block.state.compare_exchange_strong(expected, 1)) {
      while (block.state.load(std::memory_order_acquire) != 2) std::this_thread::yield();
      return block;
    }
    constexpr int n = VisibleBlock::kSide;
    block.values = std::make_unique<float[]>(n * n * n);
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(grid->tree());
    float* v = block.values.get();
    for (int x = 0; x < n; ++x)
      for (int y = 0; y < n; ++y)
        for (int z = 0; z < n; ++z) v[(x * n + y) * n + z] = acc.getValue(origin.offsetBy(x, y, z));
    for (int x = 0; x < 8; ++x)
      for (int y = 0; y < 8; ++y)
        for (int z = 0; z < 8; ++z) {
          Range r;
          const float* corner = block.at(x, y, z);
          for (int c = 0; c < 8; ++c) r.add(corner[kBrickCorner[c]]);
          if (visibility->maxOpacity(r.lo, r.hi) > 0.0f) {
            block.bits[x] |= std::uint64_t(1) << ((y << 3) | z);
            block.groups |= std::uint8_t(1u << (((x >> 2) << 2) | ((y >> 2) << 1) | (z >> 2)));
          }
        }
    block.state.store(2, std::memory_order_release);
    return block;
  }
  /// Offsets of a cell's corners (bit 0: +x, 1: +y, 2: +z) in a block's 9^3 values.
  static constexpr int kBrickCorner[8] = {0, 81, 9, 90, 1, 82, 10, 91};
};

namespace {

/// Trilinear samples of the sparse grid. With masks, cells the visible blocks rule out are
/// skipped and corners come from the blocks' copies; without, from one leaf lookup when the cell
/// lies inside a leaf. Corners are kept while samples stay in the same cell.
class GridSampler {
 public:
  using LeafT = openvdb::FloatTree::LeafNodeType;
  GridSampler(const Raycaster::Impl& impl, bool useMasks)
      : impl_(impl), useMasks_(useMasks), values_(impl.grid->tree()), blocks_(impl.blocks->tree()) {}

  [[gnu::always_inline]] bool at(const Vec3d& p, float& value) {
    const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
    if (i != cellIjk_[0] || j != cellIjk_[1] || k != cellIjk_[2]) {
      cellIjk_[0] = i;
      cellIjk_[1] = j;
      cellIjk_[2] = k;
      if (useMasks_) {
        visible_ = maskOf(i, j, k);
        if (visible_) {
          const float* corner = block_->at(i & 7, j & 7, k & 7);
          for (int c = 0; c < 8; ++c) cell_.v[c] = corner[Raycaster::Impl::kBrickCorner[c]];
        }
      } else {
        visible_ = true;
        fetchCorners(Coord(i, j, k));
      }
    }
    if (!visible_) return false;
    cell_.setPosition(p, i, j, k);
    value = cell_.value();
    return true;
  }
  Vec3d gradient() const { return cell_.gradient(); }
  /// After at() returned false: whether the whole block around that cell is empty, and where
  /// the ray leaves it.
  double emptyRegionExit(const RayFrame& f) const {
    if (!useMasks_) return -1.0;
    if (!block_ || block_->empty()) return exitOfBox(f, blockOrigin_, 8);
    const int x = cellIjk_[0] & 7, y = cellIjk_[1] & 7, z = cellIjk_[2] & 7;
    if (block_->groupEmpty(x, y, z))
      return exitOfBox(f, Coord(cellIjk_[0] & ~3, cellIjk_[1] & ~3, cellIjk_[2] & ~3), 4);
    return -1.0;  // a lone empty cell: stepping over it is cheaper than computing its exit
  }

 private:
  bool maskOf(int i, int j, int k) {
    const Coord origin(i & ~7, j & ~7, k & ~7);
    if (origin != blockOrigin_) {
      blockOrigin_ = origin;
      const int slot = blocks_.getValue(origin);
      block_ = slot >= 0 ? &impl_.visibleBlock(slot, origin) : nullptr;
    }
    return block_ && block_->visible(i & 7, j & 7, k & 7);
  }
  void fetchCorners(const Coord& ijk) {
    const LeafT* leaf = values_.probeConstLeaf(ijk);
    if (leaf && (ijk.x() & 7) < 7 && (ijk.y() & 7) < 7 && (ijk.z() & 7) < 7) {
      const float* data = leaf->buffer().data() + LeafT::coordToOffset(ijk);
      static constexpr int kCorner[8] = {0, 64, 8, 72, 1, 65, 9, 73};  // leaf strides: x 64, y 8, z 1
      for (int c = 0; c < 8; ++c) cell_.v[c] = data[kCorner[c]];
    } else {
      for (int c = 0; c < 8; ++c) cell_.v[c] = values_.getValue(ijk.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
    }
  }

  const Raycaster::Impl& impl_;
  bool useMasks_;
  // Unregistered accessors: registering one with the tree per ray costs a lock and an allocation.
  openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> values_;
  openvdb::tree::ValueAccessor<const openvdb::Int32Tree, false> blocks_;
  int cellIjk_[3] = {std::numeric_limits<int>::min(), 0, 0};
  bool visible_ = false;
  Cell cell_;
  Coord blockOrigin_{std::numeric_limits<int>::min()};
  const VisibleBlock* block_ = nullptr;
};

/// Trilinear samples of a dense array (x fastest), the brute-force reference.
class DenseSampler {
 public:
  DenseSampler(const std::vector<float>& dense, const Coord& dims, float background)
      : dense_(dense), dims_(dims), background_(background) {}
  bool at(const Vec3d& p, float& value) {
    const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
    for (int c = 0; c < 8; ++c) cell_.v[c] = voxel(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
    cell_.setPosition(p, i, j, k);
    value = cell_.value();
    return true;
  }
  Vec3d gradient() const { return cell_.gradient(); }
  double emptyRegionExit(const RayFrame&) const { return -1.0; }  // the reference never skips

 private:
  float voxel(int i, int j, int k) const {
    if (i < 0 || j < 0 || k < 0 || i >= dims_.x() || j >= dims_.y() || k >= dims_.z()) return background_;
    return dense_[size_t(i) + size_t(dims_.x()) * (size_t(j) + size_t(dims_.y()) * size_t(k))];
  }
  const std::vector<float>& dense_;
  Coord dims_;
  float background_;
  Cell cell_;
};

/// One interval covering the whole ray inside the volume: marching without skipping.
struct WholeRay {
  const RayFrame& f;
  bool done = false;
  bool operator()(double& t0, double& t1) {
    t0 = f.tEnter;
    t1 = f.tExit;
    return !std::exchange(done, true);
  }
};

}  // namespace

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
  impl_->visibility = std::make_unique<TransferTable>(tf, impl_->valueLo, impl_->valueHi, 1.0);
  impl_->skipNone = (*impl_->visibility)(impl_->background).a > 0.0f;
  // The block grid keeps the default unit transform: rays reach it in index space, and OpenVDB's
  // intersector refuses non-uniform voxels (CT slices are often thicker than their pixels).
  impl_->blocks = openvdb::Int32Grid::create(-1);
  auto acc = impl_->blocks->getAccessor();
  int slots = 0;
  for (const auto& [origin, range] : impl_->candidates)
    if (impl_->visibility->maxOpacity(range.lo, range.hi) > 0.0f) acc.addTile(1, origin, slots++, true);
  impl_->visibleBlocks = std::make_unique<VisibleBlock[]>(size_t(slots));
  impl_->skipAll = !impl_->skipNone && slots == 0;
  impl_->intersector = impl_->skipAll ? nullptr : std::make_unique<Impl::Intersector>(*impl_->blocks);
  maskBuildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::size_t Raycaster::visibleBlocks() const { return std::size_t(impl_->blocks->tree().activeTileCount()); }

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
  if (impl_->skipAll) {
    if (stats) *stats = RenderStats{};
    return image;
  }
  const auto& xform = impl_->grid->transform();
  const openvdb::Mat3d toWorld = gradientToWorld(xform);
  const IndexMap indexMap(xform);
  const RayGenerator rays(camera, width, height);
  const TransferTable table(tf_, impl_->valueLo, impl_->valueHi, settings.step);
  const bool skip = settings.skipEmptySpace && !impl_->skipNone;
  tbb::enumerable_thread_specific<Impl::Intersector> intersectors(*impl_->intersector);
  tbb::enumerable_thread_specific<std::uint64_t> samples(0);
  struct TileState {
    GridSampler sampler;
    Impl::Intersector& intersector;
    std::uint64_t& samples;
  };
  const auto makeState = [&] { return TileState{GridSampler(*impl_, skip), intersectors.local(), samples.local()}; };
  const bool done = forEachTile(width, height, cancel, makeState, [&](TileState& tile, int x, int y) {
    const Ray ray = rays(x + 0.5, y + 0.5);
    const RayFrame f = toIndexSpace(ray, indexMap, impl_->dims);
    if (f.tExit < f.tEnter) return;
    const double tStart = f.tEnter + (settings.jitter ? pixelJitter(x, y) * settings.step : 0.0);
    const ShadingFrame light = shadingFrame(toWorld, ray.direction, settings.shading);
    float& depth = image.depth[size_t(y) * size_t(width) + size_t(x)];
    if (!skip) {
      image.at(x, y) = marchRay(f, tStart, table, settings, light, tile.sampler, WholeRay{f}, depth, tile.samples);
      return;
    }
    if (!tile.intersector.setIndexRay(openvdb::math::Ray<double>(f.origin, f.direction))) return;
    image.at(x, y) = marchRay(f, tStart, table, settings, light, tile.sampler,
                              [&](double& t0, double& t1) { return tile.intersector.march(t0, t1); }, depth,
                              tile.samples);
  });
  if (stats) {
    stats->samples = samples.combine(std::plus<std::uint64_t>());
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
  const openvdb::Mat3d toWorld = gradientToWorld(xform);
  const IndexMap indexMap(xform);
  const RayGenerator rays(camera, width, height);
  const auto makeSampler = [&] { return DenseSampler(dense, dims, background); };
  forEachTile(width, height, nullptr, makeSampler, [&](DenseSampler& sampler, int x, int y) {
    const Ray ray = rays(x + 0.5, y + 0.5);
    const RayFrame f = toIndexSpace(ray, indexMap, dims);
    if (f.tExit < f.tEnter) return;
    const double tStart = f.tEnter + (settings.jitter ? pixelJitter(x, y) * settings.step : 0.0);
    const ShadingFrame light = shadingFrame(toWorld, ray.direction, settings.shading);
    std::uint64_t samples = 0;
    image.at(x, y) = marchRay(f, tStart, table, settings, light, sampler, WholeRay{f},
                              image.depth[size_t(y) * size_t(width) + size_t(x)], samples);
  });
  return image;
}

}  // namespace voxlens
