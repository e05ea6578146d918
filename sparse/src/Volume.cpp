#include <voxlens/sparse/Volume.h>
#include <voxlens/sparse/Sandbox.h>

#include "VdbLayout.h"

#include <openvdb/io/File.h>
#include <openvdb/tools/Count.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/Prune.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <fstream>
#include <mutex>
#include <sstream>
#include <unistd.h>

namespace voxlens {

namespace fs = std::filesystem;
using openvdb::Coord;
using LeafT = openvdb::FloatTree::LeafNodeType;

namespace {

constexpr int kSlab = 8;  // z-slabs one leaf thick: each leaf is built from one slab
static_assert(LeafT::DIM == kSlab && openvdb::Int32Tree::LeafNodeType::DIM == kSlab);

int slabCount(const Coord& dims) { return (dims.z() + kSlab - 1) / kSlab; }

size_t sliceVoxels(const Coord& dims) { return size_t(dims.x()) * size_t(dims.y()); }

/// Runs body(slab, values, zCount) for every z-slab in parallel, with a per-thread buffer.
template <typename T, typename Body>
void forEachSlab(const DenseSlabs<T>& source, const Body& body) {
  tbb::enumerable_thread_specific<std::vector<T>> buffers;
  tbb::parallel_for(0, slabCount(source.dims), [&](int slab) {
    auto& buffer = buffers.local();
    const int z0 = slab * kSlab;
    const int z1 = std::min(z0 + kSlab, source.dims.z());
    buffer.resize(sliceVoxels(source.dims) * size_t(z1 - z0));
    source.fill(z0, z1, buffer.data());
    body(slab, buffer.data(), z1 - z0);
  });
}

/// The shared sparse builder: a block is stored whole if any of its voxels is active.
template <typename GridT, typename IsActive>
typename GridT::Ptr buildSparse(const DenseSlabs<typename GridT::ValueType>& source,
                                const IsActive& isActive,
                                typename GridT::ValueType background) {
  using Leaf = typename GridT::TreeType::LeafNodeType;
  const Coord dims = source.dims;
  const int blocksX = (dims.x() + kSlab - 1) / kSlab;
  const int blocksY = (dims.y() + kSlab - 1) / kSlab;
  std::vector<std::vector<Leaf*>> slabLeaves(size_t(slabCount(dims)));

  forEachSlab(source, [&](int slab, const auto* values, int zCount) {
    auto& leaves = slabLeaves[size_t(slab)];
    const int z0 = slab * kSlab;
    const size_t nx = size_t(dims.x()), nxy = sliceVoxels(dims);
    auto row = [&](int x0, int y, int z) { return values + size_t(z) * nxy + size_t(y) * nx + size_t(x0); };
    for (int by = 0; by < blocksY; ++by) {
      for (int bx = 0; bx < blocksX; ++bx) {
        const int x0 = bx * kSlab, y0 = by * kSlab;
        const int xCount = std::min(kSlab, dims.x() - x0), yCount = std::min(kSlab, dims.y() - y0);
        bool anyActive = false;
        for (int z = 0; z < zCount && !anyActive; ++z)
          for (int y = 0; y < yCount && !anyActive; ++y)
            for (int x = 0; x < xCount; ++x) anyActive |= isActive(row(x0, y0 + y, z)[x]);
        if (!anyActive) continue;
        auto* leaf = new Leaf(Coord(x0, y0, z0), background, false);
        for (int z = 0; z < zCount; ++z)
          for (int y = 0; y < yCount; ++y)
            for (int x = 0; x < xCount; ++x) {
              const auto value = row(x0, y0 + y, z)[x];
              const openvdb::Index offset = Leaf::coordToOffset(Coord(x, y, z));
              leaf->setValueOnly(offset, value);
              if (isActive(value)) leaf->setValueOn(offset);
            }
        leaves.push_back(leaf);
      }
    }
  });

  auto grid = GridT::create(background);
  for (auto& leaves : slabLeaves)
    for (Leaf* leaf : leaves) grid->tree().addLeaf(leaf);
  openvdb::tools::prune(grid->tree());
  return grid;
}

}  // namespace

std::uint64_t Histogram::total() const {
  std::uint64_t sum = 0;
  for (auto c : counts) sum += c;
  return sum;
}

double Histogram::quantile(double fraction) const {
  const std::uint64_t all = total();
  if (all == 0) return lo;
  const double target = std::clamp(fraction, 0.0, 1.0) * double(all);
  double seen = 0.0;
  for (size_t i = 0; i < counts.size(); ++i) {
    seen += double(counts[i]);
    if (seen >= target) return lo + binWidth() * double(i + 1);
  }
  return hi;
}

openvdb::math::Transform::Ptr makeTransform(const VolumeInfo& info) {
  const openvdb::Vec3d& d = info.spacing;
  for (int axis = 0; axis < 3; ++axis)
    if (!(d[axis] > 1e-9 && d[axis] < 1e9))
      throw errorAbout(info.source, "voxel spacing " + std::to_string(d.x()) + " x " + std::to_string(d.y()) + " x " +
                                        std::to_string(d.z()) + " is not a positive size per voxel");
  if (!std::isfinite(info.origin.x()) || !std::isfinite(info.origin.y()) || !std::isfinite(info.origin.z()))
    throw errorAbout(info.source, "its origin is not a finite position");
  const double det = info.orientation.det();
  if (!(std::abs(std::abs(det) - 1.0) < 1e-3))
    throw errorAbout(info.source, "its axis directions are not unit and independent (determinant " + std::to_string(det) + ")");
  openvdb::Mat4d m = openvdb::Mat4d::identity();
  for (int axis = 0; axis < 3; ++axis)
    for (int row = 0; row < 3; ++row) m[axis][row] = info.orientation[row][axis] * info.spacing[axis];
  m.setTranslation(info.origin);
  try {
    return openvdb::math::Transform::createLinearTransform(m);
  } catch (const openvdb::ArithmeticError& e) {
    // OpenVDB's maps judge scales against absolute tolerances (a voxel volume under 3e-15, an
    // axis entry under 1e-8 counts as none), which plausible-looking spacings can fall under.
    throw errorAbout(info.source, "voxel spacing " + std::to_string(d.x()) + " x " + std::to_string(d.y()) + " x " +
                                      std::to_string(d.z()) + " is too small for OpenVDB to place (" + e.what() + ")");
  }
}

ValueStatistics computeStatistics(const DenseSource& source, int bins) {
  struct Partial {
    float min = std::numeric_limits<float>::infinity();
    float max = -std::numeric_limits<float>::infinity();
    std::uint64_t nonFinite = 0;
    double sum = 0.0;
  };
  // One partial result per slab, combined in slab order: the same answer for any thread count.
  std::vector<Partial> partials(size_t(slabCount(source.dims)));
  forEachSlab(source, [&](int slab, const float* values, int zCount) {
    Partial p;
    const size_t n = sliceVoxels(source.dims) * size_t(zCount);
    for (size_t i = 0; i < n; ++i) {
      const float v = values[i];
      if (!std::isfinite(v)) { ++p.nonFinite; continue; }
      p.min = std::min(p.min, v);
      p.max = std::max(p.max, v);
      p.sum += double(v);
    }
    partials[size_t(slab)] = p;
  });

  ValueStatistics stats;
  Partial all;
  for (const auto& p : partials) {
    all.min = std::min(all.min, p.min);
    all.max = std::max(all.max, p.max);
    all.nonFinite += p.nonFinite;
    all.sum += p.sum;
  }
  const double voxels = double(sliceVoxels(source.dims)) * double(source.dims.z());
  stats.nonFinite = all.nonFinite;
  if (all.min > all.max) return stats;  // no finite value at all
  stats.min = all.min;
  stats.max = all.max;
  stats.mean = all.sum / std::max(1.0, voxels - double(all.nonFinite));

  Histogram& h = stats.histogram;
  h.lo = stats.min;
  h.hi = stats.max;
  h.counts.assign(size_t(bins), 0);
  const double scale = h.hi > h.lo ? double(bins) / (h.hi - h.lo) : 0.0;
  std::vector<std::vector<std::uint64_t>> slabCounts(partials.size());
  forEachSlab(source, [&](int slab, const float* values, int zCount) {
    auto& counts = slabCounts[size_t(slab)];
    counts.assign(size_t(bins), 0);
    const size_t n = sliceVoxels(source.dims) * size_t(zCount);
    for (size_t i = 0; i < n; ++i) {
      if (!std::isfinite(values[i])) continue;
      const int bin = std::min(bins - 1, int((double(values[i]) - h.lo) * scale));
      ++counts[size_t(bin)];
    }
  });
  for (const auto& counts : slabCounts)
    for (int b = 0; b < bins; ++b) h.counts[size_t(b)] += counts[size_t(b)];
  return stats;
}

float defaultThreshold(const Histogram& histogram, const std::string& modality,
                       const std::string& units) {
  if (histogram.counts.empty()) return float(histogram.lo);
  if (units == "HU" && (modality == "CT" || modality == "baggage-CT"))
    return float(std::clamp(-900.0, histogram.lo, histogram.hi));

  // Smooth, find the background peak among the lowest quarter of bins, then walk down its slope
  // to the valley (or to where the slope has fallen to almost nothing).
  const auto& c = histogram.counts;
  const int n = int(c.size());
  std::vector<double> smooth(size_t(n), 0.0);
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    int k = 0;
    for (int j = std::max(0, i - 2); j <= std::min(n - 1, i + 2); ++j, ++k) s += double(c[size_t(j)]);
    smooth[size_t(i)] = s / k;
  }
  int peak = 0;
  for (int i = 1; i < std::max(1, n / 4); ++i)
    if (smooth[size_t(i)] > smooth[size_t(peak)]) peak = i;
  int valley = peak;
  while (valley + 1 < n && smooth[size_t(valley + 1)] <= smooth[size_t(valley)] &&
         smooth[size_t(valley)] > 0.005 * smooth[size_t(peak)])
    ++valley;
  return float(histogram.lo + histogram.binWidth() * double(valley + 1));
}

openvdb::FloatGrid::Ptr buildSparseGrid(const DenseSource& source, float threshold,
                                        float background) {
  return buildSparse<openvdb::FloatGrid>(
      source, [threshold](float v) { return v > threshold; }, background);
}

openvdb::Int32Grid::Ptr buildLabelGrid(const LabelSource& source) {
  return buildSparse<openvdb::Int32Grid>(source, [](std::int32_t v) { return v != 0; }, 0);
}

Volume makeVolume(const DenseSource& source, VolumeInfo info, const float* threshold) {
  const ValueStatistics stats = computeStatistics(source);
  if (stats.nonFinite > 0)
    throw errorAbout(info.source, std::to_string(stats.nonFinite) +
                                      " voxels are NaN or infinite; voxlens needs finite values");
  info.valueMin = stats.min;
  info.valueMax = stats.max;
  info.histogram = stats.histogram;
  info.threshold = threshold ? *threshold : defaultThreshold(stats.histogram, info.modality, info.units);
  info.background = std::min(stats.min, info.threshold);
  info.dims = source.dims;

  Volume volume;
  volume.grid = buildSparseGrid(source, info.threshold, info.background);
  volume.info = std::move(info);
  volume.grid->setName("density");
  volume.grid->setTransform(makeTransform(volume.info));
  volume.grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  return volume;
}

// ---- file I/O ---------------------------------------------------------------------------

namespace {

const char* kMetaPrefix = "voxlens_";
const char* kAttributePrefix = "attr_";

std::string key(const char* name) { return std::string(kMetaPrefix) + name; }

void storeInfo(openvdb::GridBase& grid, const VolumeInfo& info) {
  grid.insertMeta(key("dims"), openvdb::Vec3IMetadata(openvdb::Vec3i(info.dims.asVec3i())));
  grid.insertMeta(key("spacing"), openvdb::Vec3DMetadata(info.spacing));
  grid.insertMeta(key("origin"), openvdb::Vec3DMetadata(info.origin));
  for (int axis = 0; axis < 3; ++axis) {
    const openvdb::Vec3d column(info.orientation[0][axis], info.orientation[1][axis],
                                info.orientation[2][axis]);
    grid.insertMeta(key("axis") + std::to_string(axis), openvdb::Vec3DMetadata(column));
  }
  grid.insertMeta(key("frame"), openvdb::StringMetadata(info.frame));
  grid.insertMeta(key("modality"), openvdb::StringMetadata(info.modality));
  grid.insertMeta(key("units"), openvdb::StringMetadata(info.units));
  grid.insertMeta(key("source"), openvdb::StringMetadata(info.source));
  grid.insertMeta(key("threshold"), openvdb::FloatMetadata(info.threshold));
  grid.insertMeta(key("background"), openvdb::FloatMetadata(info.background));
  grid.insertMeta(key("value_min"), openvdb::FloatMetadata(info.valueMin));
  grid.insertMeta(key("value_max"), openvdb::FloatMetadata(info.valueMax));
  grid.insertMeta(key("histogram_lo"), openvdb::DoubleMetadata(info.histogram.lo));
  grid.insertMeta(key("histogram_hi"), openvdb::DoubleMetadata(info.histogram.hi));
  std::ostringstream counts;
  for (auto c : info.histogram.counts) counts << c << ' ';
  grid.insertMeta(key("histogram_counts"), openvdb::StringMetadata(counts.str()));
  for (const auto& [name, value] : info.attributes)
    grid.insertMeta(key(kAttributePrefix) + name, openvdb::StringMetadata(value));
}

template <typename T>
bool loadMeta(const openvdb::GridBase& grid, const char* name, T& value) {
  using MetaT = openvdb::TypedMetadata<T>;
  const auto meta = grid.getMetadata<MetaT>(key(name));
  if (!meta) return false;
  value = meta->value();
  return true;
}

/// Facts of a grid: from voxlens metadata where present, otherwise derived from the grid.
VolumeInfo loadInfo(const openvdb::FloatGrid& grid, const fs::path& path) {
  VolumeInfo info;
  info.source = path.string();
  openvdb::Vec3i dims;
  if (loadMeta(grid, "dims", dims)) {
    info.dims = Coord(dims);
    loadMeta(grid, "spacing", info.spacing);
    loadMeta(grid, "origin", info.origin);
    for (int axis = 0; axis < 3; ++axis) {
      openvdb::Vec3d column;
      if (loadMeta(grid, ("axis" + std::to_string(axis)).c_str(), column))
        for (int row = 0; row < 3; ++row) info.orientation[row][axis] = column[row];
    }
    loadMeta(grid, "frame", info.frame);
    loadMeta(grid, "modality", info.modality);
    loadMeta(grid, "units", info.units);
    loadMeta(grid, "source", info.source);
    loadMeta(grid, "threshold", info.threshold);
    loadMeta(grid, "background", info.background);
    loadMeta(grid, "value_min", info.valueMin);
    loadMeta(grid, "value_max", info.valueMax);
    loadMeta(grid, "histogram_lo", info.histogram.lo);
    loadMeta(grid, "histogram_hi", info.histogram.hi);
    std::string counts;
    if (loadMeta(grid, "histogram_counts", counts)) {
      std::istringstream in(counts);
      for (std::uint64_t c; in >> c;) info.histogram.counts.push_back(c);
    }
    const std::string attributeKey = key(kAttributePrefix);
    for (auto meta = grid.beginMeta(); meta != grid.endMeta(); ++meta)
      if (meta->first.rfind(attributeKey, 0) == 0)
        info.attributes[meta->first.substr(attributeKey.size())] = meta->second->str();
    return info;
  }
  // A float grid from another tool: take what the grid itself can tell.
  const openvdb::CoordBBox bbox = grid.evalActiveVoxelBoundingBox();
  info.dims = bbox.empty() ? Coord(0) : bbox.max() + Coord(1);
  info.spacing = grid.voxelSize();
  info.background = grid.background();
  const auto range = openvdb::tools::minMax(grid.tree());
  info.valueMin = range.min();
  info.valueMax = range.max();
  info.threshold = info.background;
  return info;
}

/// Every grid of a .vdb file, walked first (VdbLayout.h). Lazily: the voxel values stay in the
/// file, mapped, until something reads them (OpenVDB's delayed loading).
openvdb::GridPtrVecPtr readAllGrids(const fs::path& path, bool lazily = false) {
  openvdb::initialize();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw errorAbout(path.string(), "no such file");
  if (fs::is_directory(path, ec)) throw errorAbout(path.string(), "is a directory, not a .vdb file");
  const auto unwalked = sparse_internal::checkVdbLayout(path);
  auto read = [&] {
    try {
      openvdb::io::File file(path.string());
      file.open(/*delayLoad=*/lazily);
      auto grids = std::make_shared<openvdb::GridPtrVec>();
      const auto metas = file.readAllGridMetadata();
      for (const auto& meta : *metas) {
        const bool walked = std::find(unwalked.begin(), unwalked.end(), meta->getName()) == unwalked.end();
        grids->push_back(walked ? file.readGrid(meta->getName()) : meta);  // unwalked: no tree
      }
      file.close();
      return grids;
    } catch (const std::exception& e) {
      throw errorAbout(path.string(), std::string("not a readable OpenVDB file (") + e.what() + ")");
    }
  };
  trialParseInChild(path.string(), [&] { read(); });
  return read();
}

}  // namespace

std::string readTextFile(const fs::path& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) throw errorAbout(path.string(), "cannot open " + what);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

void writeFileAtomically(const fs::path& path,
                         const std::function<void(const fs::path& tmp)>& write) {
  static std::atomic<unsigned> counter{0};
  const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw errorAbout(path.string(), "output directory " + dir.string() + " does not exist");
  if (fs::is_directory(path, ec)) throw errorAbout(path.string(), "is a directory");
  fs::path tmp = path;
  tmp += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  try {
    write(tmp);
    fs::rename(tmp, path);
  } catch (const Error&) {
    fs::remove(tmp, ec);
    throw;
  } catch (const std::exception& e) {
    fs::remove(tmp, ec);
    throw errorAbout(path.string(), std::string("cannot write (") + e.what() + ")");
  }
}

void writeVolume(const Volume& volume, const fs::path& path) {
  openvdb::initialize();
  if (!volume.grid) throw errorAbout(path.string(), "no grid to write");
  openvdb::GridPtrVec grids;
  // Shallow copies share the trees, so writing never touches the caller's grids.
  auto density = volume.grid->copyGrid();
  density->setName("density");
  density->setTransform(makeTransform(volume.info));
  storeInfo(*density, volume.info);
  grids.push_back(density);
  if (volume.labels) {
    auto labels = volume.labels->copyGrid();
    labels->setName("labels");
    labels->setTransform(makeTransform(volume.info));
    std::ostringstream names;
    for (const auto& [id, name] : volume.labelNames) names << id << '=' << name << ';';
    labels->insertMeta(key("label_names"), openvdb::StringMetadata(names.str()));
    grids.push_back(labels);
  }
  if (volume.mask) {
    auto mask = volume.mask->copyGrid();
    mask->setName("mask");
    mask->setTransform(makeTransform(volume.info));
    grids.push_back(mask);
  }
  writeFileAtomically(path, [&](const fs::path& tmp) {
    openvdb::io::File file(tmp.string());
    file.setCompression(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    file.write(grids);
    file.close();
  });
}

namespace {

/// The volume a .vdb's grids make: its density (or first float) grid, labels and mask.
Volume volumeOf(const openvdb::GridPtrVec& grids, const fs::path& path) {
  Volume volume;
  openvdb::FloatGrid::Ptr firstFloat;
  std::string found;
  for (const auto& base : grids) {
    found += (found.empty() ? "" : ", ") + base->getName() + " [" + base->type() + "]";
    if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
      if (!firstFloat) firstFloat = f;
      if (f->getName() == "density") volume.grid = f;
    }
    if (auto l = openvdb::gridPtrCast<openvdb::Int32Grid>(base); l && l->getName() == "labels") {
      volume.labels = l;
      std::string names;
      loadMeta(*l, "label_names", names);
      std::istringstream in(names);
      for (std::string entry; std::getline(in, entry, ';');) {
        const auto eq = entry.find('=');
        char* end = nullptr;
        const long id = eq == std::string::npos ? 0 : std::strtol(entry.c_str(), &end, 10);
        if (eq != std::string::npos && end == entry.c_str() + eq) volume.labelNames[int(id)] = entry.substr(eq + 1);  // others: unreadable, left out
      }
    }
  }
  if (!volume.grid) volume.grid = firstFloat;
  for (const auto& base : grids)
    if (auto m = openvdb::gridPtrCast<openvdb::MaskGrid>(base); m && m->getName() == "mask") volume.mask = m;
  if (!volume.grid)
    throw errorAbout(path.string(), "holds no float grid to use as a volume (grids: " +
                                        (found.empty() ? std::string("none") : found) + ")");
  volume.info = loadInfo(*volume.grid, path);
  return volume;
}

}  // namespace

Volume readVolume(const fs::path& path) { return volumeOf(*readAllGrids(path), path); }

Volume readVolumeLazily(const fs::path& path) { return volumeOf(*readAllGrids(path, /*lazily=*/true), path); }

void keepBlocksMeeting(Volume& volume, const openvdb::CoordBBox& voxels) {
  // Whole blocks only: a block cut by the box would be loaded to be cut.
  const openvdb::CoordBBox blocks(voxels.min() & ~7, voxels.max() | 7);
  volume.grid->clip(blocks);
  if (volume.labels) volume.labels->clip(blocks);
  if (volume.mask) volume.mask->clip(blocks);
}

openvdb::MaskGrid::Ptr readMask(const fs::path& path) {
  const auto grids = readAllGrids(path);
  if (grids->empty()) throw errorAbout(path.string(), "holds no grid to use as a mask");
  openvdb::GridBase::Ptr chosen = grids->front();
  for (const auto& grid : *grids)
    if (grid->getName() == "mask") chosen = grid;
  auto mask = openvdb::MaskGrid::create();
  auto addTopology = [&](const auto& typed) { mask->topologyUnion(typed); };
  if (!chosen->apply<openvdb::GridTypes>(addTopology))
    throw errorAbout(path.string(), "grid '" + chosen->getName() + "' is of a type a mask cannot be made of");
  mask->setTransform(chosen->transform().copy());
  if (mask->empty()) throw errorAbout(path.string(), "the mask has no active voxel");
  return mask;
}

openvdb::MaskGrid::Ptr readMaskUnion(const std::vector<fs::path>& paths) {
  auto mask = openvdb::MaskGrid::create();
  for (const auto& path : paths) mask->topologyUnion(*readMask(path));
  return mask;
}

std::map<std::string, openvdb::MaskGrid::Ptr> readMaskGrids(const fs::path& path) {
  const auto grids = readAllGrids(path);
  std::map<std::string, openvdb::MaskGrid::Ptr> masks;
  for (const auto& grid : *grids)
    if (auto mask = openvdb::gridPtrCast<openvdb::MaskGrid>(grid)) masks[mask->getName()] = mask;
  return masks;
}

std::vector<std::pair<std::string, std::string>> listGrids(const fs::path& path) {
  std::vector<std::pair<std::string, std::string>> out;
  const auto grids = readAllGrids(path);
  for (const auto& grid : *grids) out.emplace_back(grid->getName(), grid->type());
  return out;
}

openvdb::MaskGrid::Ptr labelMask(const Volume& volume, int label) {
  auto mask = openvdb::MaskGrid::create();
  if (volume.grid) mask->setTransform(volume.grid->transform().copy());
  if (!volume.labels) return mask;
  auto acc = mask->getAccessor();
  for (auto v = volume.labels->cbeginValueOn(); v; ++v) {
    if (*v != label) continue;
    if (v.isVoxelValue()) acc.setValueOn(v.getCoord());
    else mask->tree().fill(v.getBoundingBox(), true, true);  // a tile: every voxel it covers
  }
  mask->tree().voxelizeActiveTiles();  // so that iterating the mask visits voxels only
  return mask;
}

std::vector<float> toDense(const openvdb::FloatGrid& grid, const Coord& dims) {
  std::vector<float> values(size_t(dims.x()) * size_t(dims.y()) * size_t(dims.z()));
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(
      openvdb::CoordBBox(Coord(0), dims - Coord(1)), values.data());
  openvdb::tools::copyToDense(grid, dense);
  return values;
}

}  // namespace voxlens
