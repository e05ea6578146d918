// Kernel density estimation of polylines: samples deposited into sparse per-thread grids, then
// a separable convolution brick by brick over the bricks that deposited voxels can reach.
#include <voxlens/ingest/Density.h>
#include <voxlens/sparse/CoordHash.h>

#include <openvdb/tools/Composite.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_set>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec3d;

namespace {

constexpr int kBrick = kDensityBrick;
constexpr double kMaxRadius = 64.0;
// The convolution's budget in multiply-adds: about a minute on two cores.
constexpr double kMaxKernelOperations = 4e11;
constexpr double kMaxDeposits = 2e9;
using LeafT = openvdb::FloatTree::LeafNodeType;

int kernelHalfWidth(double radius) { return int(std::ceil(radius)); }

/// Adds weight at a continuous index position to the eight voxels around it (trilinear).
template <typename Add>
void depositTrilinear(const Vec3d& p, double weight, Add&& add) {
  const Coord base(int(std::floor(p.x())), int(std::floor(p.y())), int(std::floor(p.z())));
  const Vec3d f = p - base.asVec3d();
  for (int corner = 0; corner < 8; ++corner) {
    const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
    const double w = (dx ? f.x() : 1.0 - f.x()) * (dy ? f.y() : 1.0 - f.y()) * (dz ? f.z() : 1.0 - f.z());
    add(base.offsetBy(dx, dy, dz), weight * w);
  }
}

/// Runs body(first, last) over [0, count) in `batches` serial steps of parallel work, reporting
/// progress between them from the calling thread.
template <typename Body>
void inBatches(std::size_t count, int batches, const Progress& progress, double from, double to, Body&& body) {
  const std::size_t step = std::max<std::size_t>(1, (count + std::size_t(batches) - 1) / std::size_t(batches));
  for (std::size_t first = 0; first < count; first += step) {
    const std::size_t last = std::min(count, first + step);
    body(first, last);
    if (progress) progress(from + (to - from) * double(last) / double(count));
  }
}

}  // namespace

openvdb::FloatGrid::Ptr depositedWeights(const PolylineSet& set, const KdeFrame& frame, const KdeOptions& options,
                                         std::size_t first, std::size_t last, const Progress& progress) {
  // One sparse grid per thread, summed.
  tbb::enumerable_thread_specific<openvdb::FloatGrid::Ptr> partials([] { return openvdb::FloatGrid::create(0.0f); });
  inBatches(last - first, 8, progress, 0.0, 0.3, [&](std::size_t batchFirst, std::size_t batchLast) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(first + batchFirst, first + batchLast, 64), [&](const auto& lines) {
      auto accessor = partials.local()->getAccessor();
      forEachSample(set, frame, options.weightByLength, lines.begin(), lines.end(), [&](const Vec3d& p, double weight) {
        depositTrilinear(p, weight, [&](const Coord& c, double w) {
          accessor.modifyValue(c, [w](float& v) { v += float(w); });
        });
      });
    });
  });
  auto total = openvdb::FloatGrid::create(0.0f);
  for (auto& partial : partials) openvdb::tools::compSum(*total, *partial);
  return total;
}

std::vector<Coord> bricksReachedFrom(const Coord& leafOrigin, const KdeOptions& options) {
  const int halfWidth = kernelHalfWidth(options.radius);
  const Coord lo = leafOrigin.offsetBy(-halfWidth), hi = leafOrigin.offsetBy(LeafT::DIM - 1 + halfWidth);
  auto brickOf = [](int v) { return int(std::floor(double(v) / kDensityBrick)); };
  std::vector<Coord> bricks;
  for (int x = brickOf(lo.x()); x <= brickOf(hi.x()); ++x)
    for (int y = brickOf(lo.y()); y <= brickOf(hi.y()); ++y)
      for (int z = brickOf(lo.z()); z <= brickOf(hi.z()); ++z) bricks.emplace_back(x, y, z);
  return bricks;
}

std::vector<Coord> reachedBricks(const openvdb::FloatTree& deposits, const KdeOptions& options) {
  std::vector<Coord> bricks;
  for (auto leaf = deposits.cbeginLeaf(); leaf; ++leaf) {
    const std::vector<Coord> reached = bricksReachedFrom(leaf->origin(), options);
    bricks.insert(bricks.end(), reached.begin(), reached.end());
  }
  std::sort(bricks.begin(), bricks.end(), [](const Coord& a, const Coord& b) { return a < b; });
  bricks.erase(std::unique(bricks.begin(), bricks.end()), bricks.end());
  return bricks;
}

namespace {

/// What the set's errors name it: its source, or "polylines".
std::string nameOf(const PolylineSet& set) { return set.source.empty() ? "polylines" : set.source; }

}  // namespace

void refuseDensityOverBudget(const PolylineSet& set, const KdeFrame& frame, const KdeOptions& options) {
  const int halfWidth = kernelHalfWidth(options.radius);
  const std::string what = nameOf(set);
  double deposits = 0.0;
  for (std::size_t i = 0; i < set.count(); ++i) deposits += set.length(i) / frame.voxelSize + double(set.size(i));
  const auto refuse = [&](double work, const char* of, double budget, const std::string& why) {
    std::ostringstream s;
    s.precision(2);
    s << "the density would take " << work << " " << of << why << ", over the budget of " << budget
      << "; lower --resolution or --radius";
    throw errorAbout(what, s.str());
  };
  if (deposits > kMaxDeposits) refuse(deposits, "deposits", kMaxDeposits, " (one per voxel along the polylines)");
  const double step = std::clamp(double(halfWidth), 4.0, kBrick / 2.0), reach = halfWidth + step / 2.0 + 1.0;
  std::unordered_set<Coord, CoordHash> bricks;
  const auto brickOf = [](double v) { return int(std::floor(v / kBrick)); };
  for (std::size_t i = 0; i < set.count(); ++i) {
    const openvdb::Vec3f* p = set.begin(i);
    for (std::size_t s = 0; s < set.size(i); ++s) {
      const Vec3d from = frame.toIndex(p[s]), to = s + 1 < set.size(i) ? frame.toIndex(p[s + 1]) : from;
      const int steps = int(std::ceil((to - from).length() / step));
      for (int k = 0; k <= steps; ++k) {
        const Vec3d at = from + (to - from) * (steps ? double(k) / steps : 0.0);
        for (int x = brickOf(at.x() - reach); x <= brickOf(at.x() + reach); ++x)
          for (int y = brickOf(at.y() - reach); y <= brickOf(at.y() + reach); ++y)
            for (int z = brickOf(at.z() - reach); z <= brickOf(at.z() + reach); ++z) bricks.insert(Coord(x, y, z));
      }
    }
  }
  const double halo = double(kBrick + 2 * halfWidth);
  const double operations = double(bricks.size()) * halo * halo * halo * 3.0 * double(2 * halfWidth + 1);
  if (operations > kMaxKernelOperations)
    refuse(operations, "kernel operations", kMaxKernelOperations,
           " (" + std::to_string(bricks.size()) + " bricks of " + std::to_string(kBrick) + "^3 voxels, a kernel " +
               std::to_string(2 * halfWidth + 1) + " voxels wide)");
}

namespace {

/// Dense scratch of one brick: the deposits with their halo, and the three 1D passes
/// (x outermost, z fastest, as in OpenVDB leaves).
struct BrickScratch {
  std::vector<float> input, alongX, alongY, output;
};

/// One 1D pass along an axis: out[x][y][z] = sum_k w[k] in[x+k..][y..][z..] for a box of
/// outDims, reading a box that is 2h longer along the axis.
void convolveAxis(const std::vector<float>& in, const Coord& inDims, std::vector<float>& out, const Coord& outDims,
                  int axis, const std::vector<float>& weights) {
  out.assign(size_t(outDims.x()) * size_t(outDims.y()) * size_t(outDims.z()), 0.0f);
  const size_t inYZ = size_t(inDims.y()) * size_t(inDims.z()), inZ = size_t(inDims.z());
  for (int x = 0; x < outDims.x(); ++x)
    for (int y = 0; y < outDims.y(); ++y) {
      float* __restrict row = &out[(size_t(x) * size_t(outDims.y()) + size_t(y)) * size_t(outDims.z())];
      for (size_t k = 0; k < weights.size(); ++k) {
        const float w = weights[k];
        const size_t kx = axis == 0 ? k : 0, ky = axis == 1 ? k : 0, kz = axis == 2 ? k : 0;
        const float* __restrict source = &in[(size_t(x) + kx) * inYZ + (size_t(y) + ky) * inZ + kz];
        for (int z = 0; z < outDims.z(); ++z) row[z] += w * source[z];
      }
    }
}

/// The density leaves of one brick: copy its deposits and halo, three passes, keep non-empty leaves.
std::vector<LeafT*> convolveBrick(const openvdb::FloatTree& deposits, const Coord& brick, const std::vector<float>& weights,
                                  BrickScratch& s) {
  const int h = int(weights.size() / 2), n = kBrick + 2 * h;
  const Coord origin(brick.x() * kBrick, brick.y() * kBrick, brick.z() * kBrick);
  const Coord lo = origin - Coord(h);
  s.input.assign(size_t(n) * size_t(n) * size_t(n), 0.0f);
  bool any = false;
  auto leafStart = [](int v) { return v & ~int(LeafT::DIM - 1); };
  for (int lx = leafStart(lo.x()); lx < lo.x() + n; lx += LeafT::DIM)
    for (int ly = leafStart(lo.y()); ly < lo.y() + n; ly += LeafT::DIM)
      for (int lz = leafStart(lo.z()); lz < lo.z() + n; lz += LeafT::DIM) {
        const LeafT* leaf = deposits.probeConstLeaf(Coord(lx, ly, lz));
        if (!leaf) continue;
        any = true;
        for (auto v = leaf->cbeginValueOn(); v; ++v) {
          const Coord c = v.getCoord() - lo;
          if (c.x() < 0 || c.y() < 0 || c.z() < 0 || c.x() >= n || c.y() >= n || c.z() >= n) continue;
          s.input[(size_t(c.x()) * size_t(n) + size_t(c.y())) * size_t(n) + size_t(c.z())] = *v;
        }
      }
  std::vector<LeafT*> leaves;
  if (!any) return leaves;
  convolveAxis(s.input, Coord(n, n, n), s.alongX, Coord(kBrick, n, n), 0, weights);
  convolveAxis(s.alongX, Coord(kBrick, n, n), s.alongY, Coord(kBrick, kBrick, n), 1, weights);
  convolveAxis(s.alongY, Coord(kBrick, kBrick, n), s.output, Coord(kBrick), 2, weights);

  constexpr int D = int(LeafT::DIM);
  for (int x0 = 0; x0 < kBrick; x0 += D)
    for (int y0 = 0; y0 < kBrick; y0 += D)
      for (int z0 = 0; z0 < kBrick; z0 += D) {
        LeafT* leaf = nullptr;
        for (int x = 0; x < D; ++x)
          for (int y = 0; y < D; ++y)
            for (int z = 0; z < D; ++z) {
              const float v = s.output[(size_t(x0 + x) * kBrick + size_t(y0 + y)) * kBrick + size_t(z0 + z)];
              if (!(v > 0.0f)) continue;
              if (!leaf) leaf = new LeafT(origin + Coord(x0, y0, z0), 0.0f, false);
              leaf->setValueOn(LeafT::coordToOffset(Coord(x, y, z)), v);
            }
        if (leaf) leaves.push_back(leaf);
      }
  return leaves;
}

std::string unitsOf(const PolylineSet& set, const KdeOptions& options) {
  if (options.normalisation == Normalisation::Peak) return "peak=1";
  return options.weightByLength ? set.lengthUnit + "/voxel" : "segments/voxel";
}

const char* kernelName(Kernel kernel) { return kernel == Kernel::Gaussian ? "gaussian" : "epanechnikov"; }

}  // namespace

std::vector<float> kernelWeights(Kernel kernel, double radius) {
  const int h = kernelHalfWidth(radius);
  std::vector<double> w(size_t(2 * h + 1));
  const double sigma = radius / 3.0;
  for (int i = -h; i <= h; ++i) {
    const double x = double(i);
    const double value = kernel == Kernel::Gaussian ? (std::abs(x) <= radius ? std::exp(-x * x / (2.0 * sigma * sigma)) : 0.0)
                                                    : std::max(0.0, 1.0 - (x / radius) * (x / radius));
    w[size_t(i + h)] = value;
  }
  double sum = 0.0;
  for (double v : w) sum += v;
  std::vector<float> weights;
  for (double v : w) weights.push_back(float(v / sum));
  return weights;
}

KdeFrame kdeFrame(const PolylineSet& set, const KdeOptions& options) {
  const std::string what = nameOf(set);
  if (!(options.radius > 0.0 && options.radius <= kMaxRadius))
    throw errorAbout(what, "kernel radius " + std::to_string(options.radius) + " voxels is out of range (0, 64]");
  const int pad = kernelHalfWidth(options.radius) + 1;
  if (options.resolution < 2 * pad + 8 || options.resolution > 4096)
    throw errorAbout(what, "resolution " + std::to_string(options.resolution) + " is out of range [" +
                               std::to_string(2 * pad + 8) + ", 4096] for a kernel radius of " +
                               std::to_string(options.radius) + " voxels");
  bool anySegment = false;
  for (std::size_t i = 0; i < set.count(); ++i) anySegment = anySegment || set.size(i) >= 2;
  if (!anySegment) throw errorAbout(what, "no polyline with two or more points: nothing to estimate a density from");
  for (std::size_t i = 0; i < set.points.size(); ++i)
    if (!std::isfinite(set.points[i].x()) || !std::isfinite(set.points[i].y()) || !std::isfinite(set.points[i].z()))
      throw errorAbout(what, "point " + std::to_string(i) + " has a coordinate that is not finite");

  const openvdb::BBoxd bounds = set.bounds();
  const Vec3d extent = bounds.extents();
  const double longest = std::max({extent.x(), extent.y(), extent.z(), 1e-6});
  KdeFrame frame;
  // The longest side spans resolution - 2 * pad - 1 voxels: the trilinear deposit reaches one
  // voxel further, the kernel h more, and everything stays inside [0, resolution).
  frame.voxelSize = longest / double(options.resolution - 2 * pad - 1);
  frame.origin = bounds.min() - Vec3d(pad * frame.voxelSize);
  for (int axis = 0; axis < 3; ++axis)
    frame.dims[axis] = std::min(options.resolution, int(std::ceil(extent[axis] / frame.voxelSize)) + 2 * pad + 1);
  return frame;
}

openvdb::FloatGrid::Ptr densityGrid(const PolylineSet& set, const KdeFrame& frame, const KdeOptions& options,
                                    const Progress& progress) {
  refuseDensityOverBudget(set, frame, options);
  const auto deposits = depositedWeights(set, frame, options, 0, set.count(), progress);
  return convolvedBricks(deposits->tree(), reachedBricks(deposits->tree(), options), options, progress);
}

openvdb::FloatGrid::Ptr convolvedBricks(const openvdb::FloatTree& deposits, const std::vector<Coord>& bricks,
                                        const KdeOptions& options, const Progress& progress) {
  const std::vector<float> weights = kernelWeights(options.kernel, options.radius);
  std::vector<std::vector<LeafT*>> brickLeaves(bricks.size());
  tbb::enumerable_thread_specific<BrickScratch> scratch;
  inBatches(bricks.size(), 16, progress, 0.3, 0.95, [&](std::size_t first, std::size_t last) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(first, last, 1), [&](const auto& range) {
      for (std::size_t b = range.begin(); b < range.end(); ++b)
        brickLeaves[b] = convolveBrick(deposits, bricks[b], weights, scratch.local());
    });
  });
  auto grid = openvdb::FloatGrid::create(0.0f);
  for (auto& leaves : brickLeaves)
    for (LeafT* leaf : leaves) grid->tree().addLeaf(leaf);
  return grid;
}

Volume densityVolume(const PolylineSet& set, const KdeOptions& options, const Progress& progress) {
  const KdeFrame frame = kdeFrame(set, options);
  Volume volume = densityVolume(densityGrid(set, frame, options, progress), frame, set, options);
  if (progress) progress(1.0);
  return volume;
}

Volume densityVolume(const PolylineSet& set, const PolylineFilter& filter, const KdeOptions& options,
                     const Progress& progress) {
  if (!filters(filter)) return densityVolume(set, options, progress);
  return densityVolume(filteredForDensity(set, filter), options, progress);
}

bool filters(const PolylineFilter& filter) { return filter.minLength > 0.0 || filter.bounds; }

PolylineSet filteredForDensity(const PolylineSet& set, const PolylineFilter& filter) {
  PolylineSet kept = filterPolylines(set, filter);
  if (kept.count() == 0)
    throw errorAbout(set.source, "no polyline is left after the minimum length and the box (--min-length, --bbox)");
  return kept;
}

Volume densityVolume(openvdb::FloatGrid::Ptr grid, const KdeFrame& frame, const PolylineSet& set,
                     const KdeOptions& options) {
  float peak = 0.0f;
  std::uint64_t stored = 0;
  for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf)
    for (auto v = leaf->cbeginValueOn(); v; ++v) peak = std::max(peak, *v), ++stored;
  if (options.normalisation == Normalisation::Peak && peak > 0.0f) {
    for (auto leaf = grid->tree().beginLeaf(); leaf; ++leaf)
      for (auto v = leaf->beginValueOn(); v; ++v) v.setValue(*v / peak);
    peak = 1.0f;
  }

  VolumeInfo info;
  info.dims = frame.dims;
  info.spacing = Vec3d(frame.voxelSize);
  info.origin = frame.origin;
  info.modality = "density";
  info.units = unitsOf(set, options);
  info.source = set.source;
  info.attributes = set.attributes;
  info.attributes["length_unit"] = set.lengthUnit;
  if (const auto frame = set.attributes.find("frame"); frame != set.attributes.end() && frame->second.find("RAS+") != std::string::npos)
    info.frame = "RAS";
  std::ostringstream kde;
  kde << kernelName(options.kernel) << " kernel, radius " << options.radius << " voxels, "
      << (options.weightByLength ? "weighted by length" : "every segment weighs 1") << ", " << set.count()
      << " polylines, " << set.points.size() << " points";
  info.attributes["kde"] = kde.str();
  info.threshold = 0.0f;
  info.background = 0.0f;
  info.valueMin = 0.0f;
  info.valueMax = peak;
  // Histogram over every voxel of the volume: the ones not stored are zero.
  Histogram& h = info.histogram;
  h.lo = 0.0;
  h.hi = peak;
  h.counts.assign(256, 0);
  const double scale = peak > 0.0f ? 256.0 / peak : 0.0;
  for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf)
    for (auto v = leaf->cbeginValueOn(); v; ++v) ++h.counts[size_t(std::min(255, int(double(*v) * scale)))];
  const std::uint64_t voxels = std::uint64_t(frame.dims.x()) * std::uint64_t(frame.dims.y()) * std::uint64_t(frame.dims.z());
  h.counts[0] += voxels - std::min(voxels, stored);

  Volume volume;
  volume.info = std::move(info);
  volume.grid = grid;
  volume.grid->setName("density");
  volume.grid->setTransform(makeTransform(volume.info));
  volume.grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  return volume;
}

std::vector<float> splatDensityReference(const PolylineSet& set, const KdeOptions& options, std::size_t first,
                                         std::size_t last) {
  const KdeFrame frame = kdeFrame(set, options);
  const std::vector<float> w = kernelWeights(options.kernel, options.radius);
  const int h = int(w.size() / 2);
  const Coord& d = frame.dims;
  std::vector<float> dense(size_t(d.x()) * size_t(d.y()) * size_t(d.z()), 0.0f);
  forEachSample(set, frame, options.weightByLength, first, last, [&](const Vec3d& p, double weight) {
    depositTrilinear(p, weight, [&](const Coord& c, double share) {
      for (int i = -h; i <= h; ++i)
        for (int j = -h; j <= h; ++j)
          for (int k = -h; k <= h; ++k) {
            const Coord v = c.offsetBy(i, j, k);
            dense[(size_t(v.z()) * size_t(d.y()) + size_t(v.y())) * size_t(d.x()) + size_t(v.x())] +=
                float(share * w[size_t(i + h)] * w[size_t(j + h)] * w[size_t(k + h)]);
          }
    });
  });
  if (options.normalisation == Normalisation::Peak) {
    const float peak = *std::max_element(dense.begin(), dense.end());
    if (peak > 0.0f)
      for (float& v : dense) v /= peak;
  }
  return dense;
}

}  // namespace voxlens
