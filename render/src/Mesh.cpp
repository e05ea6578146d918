#include <voxlens/render/Mesh.h>

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Volume.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <openvdb/tree/LeafManager.h>

#include <vtkMarchingCubesTriangleCases.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <sstream>
#include <type_traits>
#include <sys/mman.h>
#include <unistd.h>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec3d;
using openvdb::Vec3f;

namespace {

// VTK's cube: corners 0 to 3 go round the lower z face as (0, 0), (1, 0), (1, 1), (0, 1), and
// 4 to 7 the same on the upper one. Cube edge e runs from kEdge[e]'s lower corner along its axis
// (VTK's edges {0,1} {1,2} {3,2} {0,3} {4,5} {5,6} {7,6} {4,7} {0,4} {1,5} {3,7} {2,6}).
struct CubeEdge {
  int dx, dy, dz, axis;
};
constexpr CubeEdge kEdge[12] = {{0, 0, 0, 0}, {1, 0, 0, 1}, {0, 1, 0, 0}, {0, 0, 0, 1}, {0, 0, 1, 0}, {1, 0, 1, 1},
                                {0, 1, 1, 0}, {0, 0, 1, 1}, {0, 0, 0, 2}, {1, 0, 0, 2}, {0, 1, 0, 2}, {1, 1, 0, 2}};

constexpr int kBlock = 8;       // cells of one block: those whose lower corner lies in an 8^3 leaf
constexpr int kSide = kBlock + 3;  // the values one block needs: from -1 (gradients) to 9
constexpr int kCorners = kBlock + 1;  // corners along each axis of the block's cells

/// Which of a block's lower faces (x = 0, y = 0, z = 0: bits 0, 1, 2) a voxel lies on. The
/// vertices on them are the ones the block's lower neighbours also use.
int lowerFaces(int x, int y, int z) { return (x == 0) | (y == 0) << 1 | (z == 0) << 2; }

/// One block's share of the mesh, found in pass 1: the edge crossings whose lower end lies in
/// it (their edge slots: the order of its vertices, grouped by the lower faces their voxel lies
/// on), each cell's cube case, and where its vertices and triangles start in the
/// whole mesh.
struct BlockPart {
  std::vector<std::uint16_t> keys;
  std::array<std::uint16_t, 9> groupStart{};  // keys[groupStart[f] .. groupStart[f + 1]) lie on faces f
  std::vector<std::uint8_t> cases;  // x, y, z order; empty where no cell straddles iso
  std::uint32_t triangleCount = 0;
  std::uint32_t firstVertex = 0;
  std::size_t firstTriangle = 0;
};

/// Which of a block's 9^3 cell corners lie at or above iso: bit z of row(x, y).
class CornerBits {
 public:
  std::uint16_t& row(int x, int y) { return rows_[x * kCorners + y]; }
  std::uint16_t row(int x, int y) const { return rows_[x * kCorners + y]; }
  /// The edges from corners (x, y, 0 .. 7) along `axis` that cross iso, as bits of z.
  std::uint8_t crossed(int x, int y, int axis) const {
    const std::uint16_t here = row(x, y);
    const std::uint16_t there = axis == 0 ? row(x + 1, y) : axis == 1 ? row(x, y + 1) : std::uint16_t(here >> 1);
    return std::uint8_t((here ^ there) & 0xFF);
  }
  /// The cube cases of cells (x, y, 0 .. 7), in VTK's corner order; false where all eight are 0
  /// or all 255 (no triangles).
  bool cubeCases(int x, int y, std::uint8_t* cases) const {
    const std::uint16_t r0 = row(x, y), r1 = row(x + 1, y), r2 = row(x + 1, y + 1), r3 = row(x, y + 1);
    if ((r0 | r1 | r2 | r3) == 0 || (r0 & r1 & r2 & r3) == (1 << kCorners) - 1) return false;
    std::uint8_t face[kCorners];  // corners 0 to 3 of the square at each z
    for (int z = 0; z < kCorners; ++z) face[z] = std::uint8_t((r0 >> z & 1) | (r1 >> z & 1) << 1 | (r2 >> z & 1) << 2 | (r3 >> z & 1) << 3);
    for (int z = 0; z < kBlock; ++z) cases[z] = std::uint8_t(face[z] | face[z + 1] << 4);
    return true;
  }

 private:
  std::uint16_t rows_[kCorners * kCorners];
};

/// The values a block of cells reads, copied from the (up to 27) leaves around it: the grid's
/// values, or the background outside the object's mask.
class BlockValues {
 public:
  BlockValues(const openvdb::FloatGrid& grid, const openvdb::MaskGrid* mask)
      : values_(grid.getConstAccessor()), background_(grid.background()) {
    if (mask) mask_.emplace(mask->getConstAccessor());
  }

  /// What a fill copies: the cells' corners (0 .. 8 along each axis, from the block's own leaf
  /// and its 7 upper neighbours), or those and the layer around them that gradients read
  /// (-1 .. 9, from all 27).
  enum class Reach { kCorners, kGradients };

  void fill(const Coord& origin, Reach reach) {
    using Leaf = openvdb::FloatTree::LeafNodeType;
    const bool margin = reach == Reach::kGradients;
    const int first = margin ? -1 : 0, last = margin ? kBlock + 1 : kBlock;
    for (int i = first; i <= 1; ++i)
      for (int j = first; j <= 1; ++j)
        for (int k = first; k <= 1; ++k) {
          const Coord neighbour = origin.offsetBy(i * kBlock, j * kBlock, k * kBlock);
          // The part of this neighbour the block reads, in block coordinates.
          const auto range = [&](int n) { return n < 0 ? std::pair(-1, -1) : n == 0 ? std::pair(0, kBlock - 1) : std::pair(kBlock, last); };
          const auto [x0, x1] = range(i);
          const auto [y0, y1] = range(j);
          const int z0 = range(k).first;
          const Leaf* leaf = values_.probeConstLeaf(neighbour);
          const float constant = leaf ? 0.0f : values_.getValue(neighbour);
          const float* data = leaf ? leaf->buffer().data() : nullptr;
          // Runs along z of 1, 2 or 8 values, copied at a size known when compiled (as calls to
          // memmove, these short copies cost more than the rest of the fill).
          const auto copyRun = [&](auto length, float* out, int offset) {
            if (data) std::memcpy(out, data + offset, sizeof(float) * length);
            else std::fill_n(out, length(), constant);
          };
          for (int x = x0; x <= x1; ++x)
            for (int y = y0; y <= y1; ++y) {
              float* out = &at(x, y, z0);
              const int offset = ((x - i * kBlock) << 6) | ((y - j * kBlock) << 3) | (z0 - k * kBlock);
              if (k == 0) copyRun(std::integral_constant<int, kBlock>(), out, offset);
              else if (k > 0 && margin) copyRun(std::integral_constant<int, 2>(), out, offset);
              else copyRun(std::integral_constant<int, 1>(), out, offset);
            }
        }
    if (!mask_) return;
    for (int x = first; x <= last; ++x)
      for (int y = first; y <= last; ++y)
        for (int z = first; z <= last; ++z)
          if (!mask_->isValueOn(origin.offsetBy(x, y, z))) at(x, y, z) = background_;
  }

  float& at(int x, int y, int z) { return block_[((x + 1) * kSide + (y + 1)) * kSide + (z + 1)]; }
  float at(int x, int y, int z) const { return block_[((x + 1) * kSide + (y + 1)) * kSide + (z + 1)]; }
  Vec3f gradient(int x, int y, int z) const {  // central differences, index space
    return Vec3f(at(x + 1, y, z) - at(x - 1, y, z), at(x, y + 1, z) - at(x, y - 1, z), at(x, y, z + 1) - at(x, y, z - 1)) * 0.5f;
  }
  /// The block's corners at or above iso; false where no cell straddles iso (every corner on one side).
  bool classify(float iso, CornerBits& bits) const {
    constexpr std::uint16_t kFullRow = (1 << kCorners) - 1;
    std::uint16_t anyAbove = 0, allAbove = kFullRow;
    for (int x = 0; x <= kBlock; ++x)
      for (int y = 0; y <= kBlock; ++y) {
        const float* column = &block_[((x + 1) * kSide + (y + 1)) * kSide + 1];  // z = 0 up
        std::uint16_t row = 0;
        for (int z = 0; z <= kBlock; ++z) row |= std::uint16_t(column[z] >= iso) << z;
        bits.row(x, y) = row;
        anyAbove |= row;
        allAbove &= row;
      }
    return anyAbove != 0 && allAbove != kFullRow;
  }

 private:
  openvdb::FloatGrid::ConstAccessor values_;
  std::optional<openvdb::MaskGrid::ConstAccessor> mask_;
  float background_;
  float block_[kSide * kSide * kSide];
};

/// An edge of a block's corner lattice (0 .. 8 along each axis) by its lower corner and axis:
/// linear in x, y and z, so that an edge seen from a neighbouring block is a fixed offset away.
constexpr int edgeSlot(int x, int y, int z, int axis) { return ((x * kCorners + y) * kCorners + z) * 3 + axis; }
constexpr int kEdgeSlots = kCorners * kCorners * kCorners * 3;

/// VTK's triangle table with each cube edge given as its slot relative to the cell's lower
/// corner: triangles[case] lists three per triangle, ended by -1; count[case] says how many.
struct CaseTable {
  std::array<std::array<std::int16_t, 16>, 256> triangles;
  std::array<std::uint8_t, 256> count{};
  CaseTable() {
    const vtkMarchingCubesTriangleCases* table = vtkMarchingCubesTriangleCases::GetCases();
    for (int index = 0; index < 256; ++index) {
      int n = 0;
      for (const int* e = table[index].edges; *e >= 0; ++e, ++n) {
        const CubeEdge& edge = kEdge[*e];
        triangles[size_t(index)][size_t(n)] = std::int16_t(edgeSlot(edge.dx, edge.dy, edge.dz, edge.axis));
      }
      triangles[size_t(index)][size_t(n)] = -1;
      count[size_t(index)] = std::uint8_t(n / 3);
    }
  }
};

/// The blocks offset by -8 along the axes of `d` (bit 0 x, 1 y, 2 z) from a block at `origin`:
/// those whose cells' corners reach into it.
Coord lowerNeighbour(const Coord& origin, int d) {
  return origin.offsetBy(-(d & 1) * kBlock, -((d >> 1) & 1) * kBlock, -((d >> 2) & 1) * kBlock);
}

/// For each d, whether a leaf holds a value at or above iso where lowerNeighbour(d)'s cells
/// read it: anywhere for d = 0, on its x = 0 face for d = 1, along its x = y = 0 edge for d = 3,
/// at voxel 0 for d = 7, and so on (bit d of the result).
std::uint8_t reachesIso(const float* v, float iso) {
  // ORs over whole ranges (no early exit), which vectorise.
  bool any = false, x0 = false, y0 = false, z0 = false, xy0 = false, xz0 = false, yz0 = false;
  for (int i = 0; i < kBlock * kBlock * kBlock; ++i) any |= v[i] >= iso;
  for (int i = 0; i < kBlock * kBlock; ++i) x0 |= v[i] >= iso;
  for (int x = 0; x < kBlock; ++x)
    for (int k = 0; k < kBlock; ++k) {
      y0 |= v[x * 64 + k] >= iso;      // y = 0, z = k
      z0 |= v[x * 64 + k * 8] >= iso;  // y = k, z = 0
    }
  for (int k = 0; k < kBlock; ++k) {
    xy0 |= v[k] >= iso;
    xz0 |= v[k * 8] >= iso;
    yz0 |= v[k * 64] >= iso;
  }
  return std::uint8_t(any | x0 << 1 | y0 << 2 | xy0 << 3 | z0 << 4 | xz0 << 5 | yz0 << 6 | (v[0] >= iso) << 7);
}

/// Origins of the blocks whose cells can straddle iso: those with a corner at or above iso,
/// from their own leaf or where they reach into an upper neighbour's, in a fixed order. With a
/// mask, every block of the mask's and those below and behind them.
std::vector<Coord> candidateBlocks(const openvdb::FloatGrid& grid, float iso, const openvdb::MaskGrid* mask) {
  std::vector<std::pair<Coord, std::uint8_t>> reaching;  // a block, and which lower neighbours it reaches
  if (mask) {
    for (auto leaf = mask->tree().cbeginLeaf(); leaf; ++leaf) reaching.emplace_back(leaf->origin(), 0xFF);
    forEachTileBlock(mask->tree(), [&](const Coord& origin, bool) { reaching.emplace_back(origin, 0xFF); });
  } else {
    openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(grid.tree());
    std::vector<std::uint8_t> reaches(leaves.leafCount());
    leaves.foreach([&](const openvdb::FloatTree::LeafNodeType& leaf, size_t n) { reaches[n] = reachesIso(leaf.buffer().data(), iso); });
    for (size_t n = 0; n < reaches.size(); ++n)
      if (reaches[n]) reaching.emplace_back(leaves.leaf(n).origin(), reaches[n]);
    forEachTileBlock(grid.tree(), [&](const Coord& origin, float value) {
      if (value >= iso) reaching.emplace_back(origin, 0xFF);
    });
  }
  std::vector<Coord> blocks;
  blocks.reserve(reaching.size() * 8);
  for (const auto& [origin, reached] : reaching)
    for (int d = 0; d < 8; ++d)
      if (reached >> d & 1) blocks.push_back(lowerNeighbour(origin, d));
  tbb::parallel_sort(blocks.begin(), blocks.end());
  blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
  return blocks;
}

/// Runs body(n) for the blocks [0, count) in parallel, in batches of at most a fiftieth of them.
/// After each batch, from the calling thread, it calls afterBatch(begin, end) and reports the
/// fraction `from` .. `to` of the whole extraction.
template <typename Body, typename AfterBatch>
void forEachBlockReporting(size_t count, const Progress& progress, double from, double to, const Body& body,
                           const AfterBatch& afterBatch) {
  const size_t batch = std::max<size_t>(1024, count / 50);
  for (size_t begin = 0; begin < count; begin += batch) {
    const size_t end = std::min(count, begin + batch);
    tbb::parallel_for(begin, end, body);
    afterBatch(begin, end);
    if (progress) progress(from + (to - from) * double(end) / double(count));
  }
}

}  // namespace

void* allocateMeshMemory(std::size_t bytes) {
  constexpr std::size_t kHugePage = std::size_t(2) << 20;
  if (bytes < 2 * kHugePage) return ::operator new(bytes);
  const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* memory = std::aligned_alloc(kHugePage, rounded);
  if (!memory) throw std::bad_alloc();
  ::madvise(memory, rounded, MADV_HUGEPAGE);  // a hint: where the kernel has none, 4 KB pages
  return memory;
}

void releaseMeshMemory(void* memory, std::size_t bytes) {
  if (bytes < 2 * (std::size_t(2) << 20)) ::operator delete(memory);
  else std::free(memory);
}

std::uint64_t meshVertexBudget() {
  constexpr std::uint64_t kBytesPerVertex = 100;  // the mesh (about 50: a point, a normal, two triangles), twice over for what writing or drawing it copies
  const std::uint64_t memory = std::uint64_t(::sysconf(_SC_PHYS_PAGES)) * std::uint64_t(::sysconf(_SC_PAGESIZE));
  return std::min<std::uint64_t>(std::numeric_limits<std::uint32_t>::max(), memory / 4 / kBytesPerVertex);
}

Mesh extractIsosurface(const openvdb::FloatGrid& grid, float iso, const IsosurfaceOptions& options) {
  if (!(iso > grid.background()))
    throw Error("iso-value " + std::to_string(iso) + " is not above the background " +
                std::to_string(grid.background()) + ": the surface would wrap all space");
  std::vector<Coord> blocks = candidateBlocks(grid, iso, options.mask);
  // The cells to mesh, by their lower corners: the region's, within the domain's.
  std::optional<openvdb::CoordBBox> cells = options.region;
  if (options.domain) {
    const openvdb::CoordBBox inside(options.domain->min(), options.domain->max().offsetBy(-1));
    cells = cells ? openvdb::CoordBBox(openvdb::Coord::maxComponent(cells->min(), inside.min()),
                                       openvdb::Coord::minComponent(cells->max(), inside.max()))
                  : inside;
  }
  if (cells) {
    // The corners of those cells reach one voxel past their upper faces.
    openvdb::CoordBBox withEdges = *cells;
    withEdges.max().offset(1);
    blocks.erase(std::remove_if(blocks.begin(), blocks.end(),
                                [&](const Coord& o) {
                                  return !withEdges.hasOverlap(openvdb::CoordBBox::createCube(o, kBlock));
                                }),
                 blocks.end());
  }
  std::vector<BlockPart> parts(blocks.size());
  // The blocks are sorted: a block's index is found by binary search (no hash map to build).
  const auto blockOf = [&](const Coord& origin) -> const BlockPart* {
    const auto at = std::lower_bound(blocks.begin(), blocks.end(), origin);
    return at != blocks.end() && *at == origin ? &parts[size_t(at - blocks.begin())] : nullptr;
  };

  // Whether a block's cells, and so its corners, all lie in the meshed cells (most do; the
  // others test each cell and edge).
  const auto wholeBlockMeshed = [&](const Coord& origin) {
    return !cells || cells->isInside(openvdb::CoordBBox(origin, origin.offsetBy(kBlock - 1)));
  };
  const auto inRegion = [&](const Coord& c) { return !cells || cells->isInside(c); };
  // An edge of some meshed cell: both its ends are corners of those cells.
  openvdb::CoordBBox corners = cells ? *cells : openvdb::CoordBBox();
  corners.max().offset(1);
  const auto edgeMeshed = [&](const Coord& c, int axis) {
    Coord end = c;
    end[axis] += 1;
    return corners.isInside(c) && corners.isInside(end);
  };

  tbb::enumerable_thread_specific<std::unique_ptr<BlockValues>> scratch(
      [&] { return std::make_unique<BlockValues>(grid, options.mask); });

  // Pass 1: each block's crossed edges (one vertex each, owned by the block of the edge's lower
  // end) and its cells' cube cases. The crossings are counted against the budget after each
  // batch, before the mesh is allocated.
  const std::uint64_t maxVertices = std::min<std::uint64_t>(options.maxVertices ? options.maxVertices : meshVertexBudget(),
                                                            std::numeric_limits<std::uint32_t>::max());  // 32-bit indices
  static const CaseTable kCases;
  std::uint64_t counted = 0;
  const auto countAgainstTheBudget = [&](size_t begin, size_t end) {
    for (size_t n = begin; n < end; ++n) counted += parts[n].keys.size();
    if (counted <= maxVertices) return;
    std::ostringstream m;
    m << "the isosurface at iso-value " << iso << " has more than " << maxVertices
      << " vertices, the most a mesh may have on this machine; raise --iso, or mesh one object with --mask";
    throw Error(m.str());
  };
  forEachBlockReporting(blocks.size(), options.progress, 0.0, 0.5, [&](size_t n) {
    BlockValues* values = scratch.local().get();
    const Coord& origin = blocks[n];
    values->fill(origin, BlockValues::Reach::kCorners);
    CornerBits bits;
    if (!values->classify(iso, bits)) return;
    const bool whole = wholeBlockMeshed(origin);
    // The crossings, bucketed by the lower faces their voxel lies on.
    std::uint16_t keys[8][kBlock * kBlock * kBlock * 3];  // each crossing's edge slot
    std::array<size_t, 8> inGroup{};
    for (int x = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y) {
        const std::uint8_t crossed[3] = {bits.crossed(x, y, 0), bits.crossed(x, y, 1), bits.crossed(x, y, 2)};
        for (unsigned any = crossed[0] | crossed[1] | crossed[2]; any; any &= any - 1) {
          const int z = __builtin_ctz(any), faces = lowerFaces(x, y, z);
          for (int axis = 0; axis < 3; ++axis)
            if ((crossed[axis] >> z & 1) && (whole || edgeMeshed(origin.offsetBy(x, y, z), axis)))
              keys[faces][inGroup[size_t(faces)]++] = std::uint16_t(edgeSlot(x, y, z, axis));
        }
      }
    size_t crossings = 0;
    for (size_t inOne : inGroup) crossings += inOne;
    BlockPart& part = parts[n];
    part.keys.reserve(crossings);
    for (int faces = 0; faces < 8; ++faces) {
      part.groupStart[size_t(faces)] = std::uint16_t(part.keys.size());
      part.keys.insert(part.keys.end(), keys[faces], keys[faces] + inGroup[size_t(faces)]);
    }
    part.groupStart[8] = std::uint16_t(part.keys.size());
    // The cube case of every meshed cell (0, no triangles, for the others), so that pass 2
    // needs no classification.
    part.cases.assign(kBlock * kBlock * kBlock, 0);
    for (int x = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y) {
        std::uint8_t* cases = &part.cases[size_t((x * kBlock + y) * kBlock)];
        if (!bits.cubeCases(x, y, cases)) continue;
        for (int z = 0; z < kBlock; ++z) {
          if (!whole && !inRegion(origin.offsetBy(x, y, z))) cases[z] = 0;
          part.triangleCount += kCases.count[cases[z]];
        }
      }
  }, countAgainstTheBudget);

  // The mesh, allocated once at its size; each block fills its own ranges of it.
  std::uint32_t vertices = 0;
  std::size_t triangles = 0;
  for (BlockPart& part : parts) {
    part.firstVertex = vertices;
    part.firstTriangle = triangles;
    vertices += std::uint32_t(part.keys.size());
    triangles += part.triangleCount;
  }
  Mesh mesh;
  mesh.points.resize(vertices);
  mesh.normals.resize(vertices);
  mesh.triangles.resize(triangles);

  // Pass 2: each block's vertices, then the triangles of its cells from the table, on the
  // vertices of their crossed edges. Positions are kept relative to the block's origin in
  // floats, then placed by the index-to-world map as one matrix (the Transform's virtual maps
  // cost more per vertex).
  const openvdb::Mat4d indexToWorld = grid.transform().baseMap()->getAffineMap()->getMat4();
  const openvdb::Mat3s axesToWorld(indexToWorld.getMat3());
  const openvdb::Mat3s gradientToWorld(indexToWorld.getMat3().inverse());
  const bool mirrors = indexToWorld.getMat3().det() < 0.0;  // e.g. j = (0, -1, 0), as scans often are
  tbb::enumerable_thread_specific<std::vector<std::uint32_t>> vertexSlots{std::vector<std::uint32_t>(kEdgeSlots)};
  forEachBlockReporting(blocks.size(), options.progress, 0.5, 1.0, [&](size_t n) {
    const BlockPart& part = parts[n];
    if (part.cases.empty()) return;
    BlockValues* values = scratch.local().get();
    const Coord& origin = blocks[n];
    values->fill(origin, BlockValues::Reach::kGradients);
    const Vec3f originInWorld(indexToWorld.transform(Vec3d(origin.x(), origin.y(), origin.z())));
    for (size_t i = 0; i < part.keys.size(); ++i) {
      const int key = part.keys[i], axis = key % 3, corner = key / 3;
      const int x = corner / (kCorners * kCorners), y = corner / kCorners % kCorners, z = corner % kCorners;
      const int nx = x + (axis == 0), ny = y + (axis == 1), nz = z + (axis == 2);
      const float v0 = values->at(x, y, z), v1 = values->at(nx, ny, nz);
      // Kept off the corners so that crossings on different edges never coincide.
      const float t = std::clamp((iso - v0) / (v1 - v0), 1e-4f, 1.0f - 1e-4f);
      Vec3f local{float(x), float(y), float(z)};
      local[axis] += t;
      const Vec3f g = values->gradient(x, y, z) * (1.0f - t) + values->gradient(nx, ny, nz) * t;
      mesh.points[part.firstVertex + i] = originInWorld + local * axesToWorld;
      mesh.normals[part.firstVertex + i] = -(gradientToWorld * g).unitSafe();
    }

    // The vertex of every crossed edge from the block's corners (0 .. 8 along each axis): its
    // own crossings, and those its upper neighbours own on the faces they share. Only crossed
    // edges are read, and each is written first, so the table is never cleared.
    std::uint32_t* vertex = vertexSlots.local().data();
    for (int d = 0; d < 8; ++d) {
      const int ox = (d & 1) * kBlock, oy = ((d >> 1) & 1) * kBlock, oz = ((d >> 2) & 1) * kBlock;
      const BlockPart* owner = d == 0 ? &part : blockOf(origin.offsetBy(ox, oy, oz));
      if (!owner) continue;
      // The owner's crossings on the faces it shares with this block (all of its own), moved
      // into this block's lattice.
      const int shared = (ox != 0) | (oy != 0) << 1 | (oz != 0) << 2, offset = edgeSlot(ox, oy, oz, 0);
      for (int faces = 0; faces < 8; ++faces) {
        if ((faces & shared) != shared) continue;
        for (size_t i = owner->groupStart[size_t(faces)]; i < owner->groupStart[size_t(faces) + 1]; ++i)
          vertex[owner->keys[i] + offset] = owner->firstVertex + std::uint32_t(i);
      }
    }
    openvdb::Vec3I* out = mesh.triangles.data() + part.firstTriangle;
    for (int x = 0, cell = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y)
        for (int z = 0; z < kBlock; ++z, ++cell) {
          const int index = part.cases[size_t(cell)];
          if (index == 0 || index == 255) continue;
          const std::uint32_t* cellEdges = vertex + edgeSlot(x, y, z, 0);
          for (const std::int16_t* e = kCases.triangles[size_t(index)].data(); *e >= 0; e += 3) {
            // VTK's table winds triangles counter-clockwise seen from outside (from lower values)
            // in index space; an index-to-world map that mirrors turns them clockwise in the world.
            const std::uint32_t a = cellEdges[e[0]], b = cellEdges[e[1]], c = cellEdges[e[2]];
            *out++ = mirrors ? openvdb::Vec3I(a, c, b) : openvdb::Vec3I(a, b, c);
          }
        }
  }, [](size_t, size_t) {});
  return mesh;
}

MeshFacts meshFacts(const Mesh& mesh) {
  MeshFacts facts;
  facts.points = mesh.points.size();
  facts.triangles = mesh.triangles.size();
  std::unordered_map<std::uint64_t, int> edgeUses;
  edgeUses.reserve(mesh.triangles.size() * 2);
  for (const openvdb::Vec3I& t : mesh.triangles) {
    const Vec3d a(mesh.points[t[0]]), b(mesh.points[t[1]]), c(mesh.points[t[2]]);
    const Vec3d cross = (b - a).cross(c - a);
    facts.area += 0.5 * cross.length();
    facts.volume += a.dot((b).cross(c)) / 6.0;
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t u = t[k], v = t[(k + 1) % 3];
      ++edgeUses[std::min(u, v) << 32 | std::max(u, v)];
    }
  }
  facts.closed = !mesh.triangles.empty();
  for (const auto& [edge, uses] : edgeUses) {
    if (uses == 1) ++facts.openEdges;
    if (uses != 2) facts.closed = false;
  }
  for (const Vec3f& p : mesh.points) facts.bounds.expand(Vec3d(p));
  return facts;
}

std::optional<openvdb::CoordBBox> scanDomain(const VolumeInfo& info) {
  const openvdb::Coord dims = info.dims;
  if (dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0) return std::nullopt;
  return openvdb::CoordBBox(openvdb::Coord(0), dims.offsetBy(-1));
}

std::string emptySurfaceMessage(const VolumeInfo& info, float iso) {
  std::ostringstream out;
  out << "empty mesh: no surface at iso-value " << iso << " (values span " << info.valueMin << " .. " << info.valueMax
      << " " << info.units << ")";
  return out.str();
}

}  // namespace voxlens
