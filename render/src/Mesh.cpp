#include <voxlens/render/Mesh.h>

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Volume.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <vtkMarchingCubesTriangleCases.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <sstream>
#include <unistd.h>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec3d;
using openvdb::Vec3f;

namespace {

// VTK's cube: corner v sits at kCorner[v]; cube edge e runs from kEdge[e]'s lower corner along
// its axis (VTK's edges {0,1} {1,2} {3,2} {0,3} {4,5} {5,6} {7,6} {4,7} {0,4} {1,5} {3,7} {2,6}).
constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
struct CubeEdge {
  int dx, dy, dz, axis;
};
constexpr CubeEdge kEdge[12] = {{0, 0, 0, 0}, {1, 0, 0, 1}, {0, 1, 0, 0}, {0, 0, 0, 1}, {0, 0, 1, 0}, {1, 0, 1, 1},
                                {0, 1, 1, 0}, {0, 0, 1, 1}, {0, 0, 0, 2}, {1, 0, 0, 2}, {0, 1, 0, 2}, {1, 1, 0, 2}};

constexpr int kBlock = 8;       // cells of one block: those whose lower corner lies in an 8^3 leaf
constexpr int kSide = kBlock + 3;  // the values one block needs: from -1 (gradients) to 9
constexpr int kCorners = kBlock + 1;  // corners along each axis of the block's cells

/// The edge crossings whose lower end lies in one block, in the order of their keys (voxel
/// offset * 3 + axis), and the triangles of the block's cells.
struct BlockPart {
  std::vector<std::uint16_t> keys;
  std::vector<Vec3f> points, normals;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<std::uint8_t> cases;  // each cell's cube case (x, y, z order), where some cell straddles iso
  std::uint32_t base = 0;  // index of this block's first point in the whole mesh
};

/// The values a block of cells reads, copied from the (up to 27) leaves around it: the grid's
/// values, or the background outside the object's mask.
class BlockValues {
 public:
  BlockValues(const openvdb::FloatGrid& grid, const openvdb::MaskGrid* mask)
      : values_(grid.getConstAccessor()), background_(grid.background()) {
    if (mask) mask_.emplace(mask->getConstAccessor());
  }

  void fill(const Coord& origin) {
    using Leaf = openvdb::FloatTree::LeafNodeType;
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j)
        for (int k = -1; k <= 1; ++k) {
          const Coord neighbour = origin.offsetBy(i * kBlock, j * kBlock, k * kBlock);
          // The part of this neighbour the block reads, in block coordinates.
          const int x0 = i < 0 ? -1 : i * kBlock, x1 = i < 0 ? -1 : (i == 0 ? kBlock - 1 : kBlock + 1);
          const int y0 = j < 0 ? -1 : j * kBlock, y1 = j < 0 ? -1 : (j == 0 ? kBlock - 1 : kBlock + 1);
          const int z0 = k < 0 ? -1 : k * kBlock, z1 = k < 0 ? -1 : (k == 0 ? kBlock - 1 : kBlock + 1);
          const Leaf* leaf = values_.probeConstLeaf(neighbour);
          const float* data = leaf ? leaf->buffer().data() : nullptr;
          const float constant = leaf ? 0.0f : values_.getValue(neighbour);
          for (int x = x0; x <= x1; ++x)
            for (int y = y0; y <= y1; ++y) {
              const int row = ((x - i * kBlock) << 6) | ((y - j * kBlock) << 3);  // the leaf's x * 64 + y * 8
              for (int z = z0; z <= z1; ++z) at(x, y, z) = data ? data[row | (z - k * kBlock)] : constant;
            }
        }
    if (!mask_) return;
    for (int x = -1; x <= kBlock + 1; ++x)
      for (int y = -1; y <= kBlock + 1; ++y)
        for (int z = -1; z <= kBlock + 1; ++z)
          if (!mask_->isValueOn(origin.offsetBy(x, y, z))) at(x, y, z) = background_;
  }

  float& at(int x, int y, int z) { return block_[((x + 1) * kSide + (y + 1)) * kSide + (z + 1)]; }
  float at(int x, int y, int z) const { return block_[((x + 1) * kSide + (y + 1)) * kSide + (z + 1)]; }
  Vec3d gradient(int x, int y, int z) const {  // central differences, index space
    return Vec3d(at(x + 1, y, z) - at(x - 1, y, z), at(x, y + 1, z) - at(x, y - 1, z), at(x, y, z + 1) - at(x, y, z - 1)) * 0.5;
  }
  /// Marks which of the 9^3 corners the block's cells read lie at or above iso, and says whether
  /// some cell straddles it (has corners on both sides).
  bool classify(float iso) {
    int count = 0;
    for (int x = 0; x <= kBlock; ++x)
      for (int y = 0; y <= kBlock; ++y)
        for (int z = 0; z <= kBlock; ++z) count += above_[(x * kCorners + y) * kCorners + z] = at(x, y, z) >= iso;
    return count > 0 && count < kCorners * kCorners * kCorners;
  }
  /// After classify: whether corner (x, y, z) lies at or above iso.
  bool above(int x, int y, int z) const { return above_[(x * kCorners + y) * kCorners + z]; }
  /// After classify: how many edges starting in the block cross iso.
  size_t crossings() const {
    size_t count = 0;
    for (int x = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y)
        for (int z = 0; z < kBlock; ++z) {
          const bool here = above(x, y, z);
          count += (above(x + 1, y, z) != here) + (above(x, y + 1, z) != here) + (above(x, y, z + 1) != here);
        }
    return count;
  }
  /// After classify: the cube case of cell (x, y, z), VTK's corner order.
  std::uint8_t cubeCase(int x, int y, int z) const {
    int index = 0;
    for (int v = 0; v < 8; ++v) index |= int(above(x + kCorner[v][0], y + kCorner[v][1], z + kCorner[v][2])) << v;
    return std::uint8_t(index);
  }

 private:
  openvdb::FloatGrid::ConstAccessor values_;
  std::optional<openvdb::MaskGrid::ConstAccessor> mask_;
  float background_;
  float block_[kSide * kSide * kSide];
  bool above_[kCorners * kCorners * kCorners];
};

/// Origins of the blocks whose cells can straddle iso: below and behind every stored block that
/// holds a value at or above iso (a cell reads its own block and its upper neighbours), in a
/// fixed order. With a mask, every block of the mask's.
std::vector<Coord> candidateBlocks(const openvdb::FloatGrid& grid, float iso, const openvdb::MaskGrid* mask) {
  std::vector<Coord> reaching;
  if (mask) {
    for (auto leaf = mask->tree().cbeginLeaf(); leaf; ++leaf) reaching.push_back(leaf->origin());
    forEachTileBlock(mask->tree(), [&](const Coord& origin, bool) { reaching.push_back(origin); });
  } else {
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
      const float* v = leaf->buffer().data();
      if (*std::max_element(v, v + leaf->SIZE) >= iso) reaching.push_back(leaf->origin());
    }
    forEachTileBlock(grid.tree(), [&](const Coord& origin, float value) {
      if (value >= iso) reaching.push_back(origin);
    });
  }
  std::vector<Coord> blocks;
  blocks.reserve(reaching.size() * 8);
  for (const Coord& origin : reaching)
    for (int d = 0; d < 8; ++d) blocks.push_back(origin.offsetBy(-(d & 1) * kBlock, -((d >> 1) & 1) * kBlock, -((d >> 2) & 1) * kBlock));
  std::sort(blocks.begin(), blocks.end());
  blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
  return blocks;
}

/// Runs body(n) for the blocks [0, count) in parallel, in batches, and reports after each batch,
/// from the calling thread, the fraction `from` .. `to` of the whole extraction.
template <typename Body>
void forEachBlockReporting(size_t count, const Progress& progress, double from, double to, const Body& body) {
  const size_t batch = std::max<size_t>(1024, count / 50);
  for (size_t begin = 0; begin < count; begin += batch) {
    const size_t end = std::min(count, begin + batch);
    tbb::parallel_for(begin, end, body);
    if (progress) progress(from + (to - from) * double(end) / double(count));
  }
}

}  // namespace

std::uint64_t meshVertexBudget() {
  constexpr std::uint64_t kBytesPerVertex = 100;  // blocks' parts and the assembled mesh, both held at the end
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

  // The index-to-world map as one matrix (the Transform's virtual maps cost more per vertex).
  const openvdb::Mat4d indexToWorld = grid.transform().baseMap()->getAffineMap()->getMat4();
  const openvdb::Mat3d gradientToWorld = indexToWorld.getMat3().inverse();
  const bool mirrors = indexToWorld.getMat3().det() < 0.0;  // e.g. j = (0, -1, 0), as scans often are
  const auto inRegion = [&](const Coord& c) { return !cells || cells->isInside(c); };
  // An edge of some meshed cell: both its ends are corners of those cells.
  openvdb::CoordBBox corners = cells ? *cells : openvdb::CoordBBox();
  corners.max().offset(1);
  const auto edgeInRegion = [&](const Coord& c, int axis) {
    if (!cells) return true;
    Coord end = c;
    end[axis] += 1;
    return corners.isInside(c) && corners.isInside(end);
  };

  tbb::enumerable_thread_specific<std::unique_ptr<BlockValues>> scratch(
      [&] { return std::make_unique<BlockValues>(grid, options.mask); });

  // Pass 1: one vertex per edge crossing, owned by the block of the edge's lower end. The
  // crossings are counted against the budget before any is stored.
  const std::uint64_t maxVertices = std::min<std::uint64_t>(options.maxVertices ? options.maxVertices : meshVertexBudget(),
                                                            std::numeric_limits<std::uint32_t>::max());  // 32-bit indices
  std::atomic<std::uint64_t> counted{0};
  forEachBlockReporting(blocks.size(), options.progress, 0.0, 0.5, [&](size_t n) {
    BlockValues* values = scratch.local().get();
    values->fill(blocks[n]);
    if (!values->classify(iso)) return;
    BlockPart& part = parts[n];
    const size_t crossings = values->crossings();
    if (counted.fetch_add(crossings) + crossings > maxVertices) {
      std::ostringstream m;
      m << "the isosurface at iso-value " << iso << " has more than " << maxVertices
        << " vertices, the most a mesh may have on this machine; raise --iso, or mesh one object with --mask";
      throw Error(m.str());
    }
    part.keys.reserve(crossings);
    part.points.reserve(crossings);
    part.normals.reserve(crossings);
    // The cube case of every cell, for pass 2, which then needs no values.
    part.cases.resize(kBlock * kBlock * kBlock);
    for (int x = 0, cell = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y)
        for (int z = 0; z < kBlock; ++z, ++cell) part.cases[size_t(cell)] = values->cubeCase(x, y, z);
    for (int x = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y)
        for (int z = 0; z < kBlock; ++z) {
          const Coord c = blocks[n].offsetBy(x, y, z);
          const float v0 = values->at(x, y, z);
          for (int axis = 0; axis < 3; ++axis) {
            const int nx = x + (axis == 0), ny = y + (axis == 1), nz = z + (axis == 2);
            if (values->above(x, y, z) == values->above(nx, ny, nz) || !edgeInRegion(c, axis)) continue;
            const float v1 = values->at(nx, ny, nz);
            // Kept off the corners so that crossings on different edges never coincide.
            const double t = std::clamp(double(iso - v0) / double(v1 - v0), 1e-4, 1.0 - 1e-4);
            Vec3d p(c.x(), c.y(), c.z());
            p[axis] += t;
            const Vec3d g = values->gradient(x, y, z) * (1.0 - t) + values->gradient(nx, ny, nz) * t;
            part.keys.push_back(std::uint16_t(((x * kBlock + y) * kBlock + z) * 3 + axis));
            part.points.push_back(Vec3f(indexToWorld.transform(p)));
            part.normals.push_back(Vec3f(-(gradientToWorld * g).unitSafe()));
          }
        }
  });
  std::uint32_t total = 0;
  for (BlockPart& part : parts) {
    part.base = total;
    total += std::uint32_t(part.points.size());
  }

  // Pass 2: the triangles of each cell from the table, on the vertices of its crossed edges.
  const vtkMarchingCubesTriangleCases* table = vtkMarchingCubesTriangleCases::GetCases();
  tbb::enumerable_thread_specific<std::vector<std::uint32_t>> vertexSlots(std::vector<std::uint32_t>(kCorners * kCorners * kCorners * 3));
  forEachBlockReporting(blocks.size(), options.progress, 0.5, 1.0, [&](size_t n) {
    // Only a block that straddles iso has cells with triangles (their corners are its values).
    BlockPart& part = parts[n];
    if (part.cases.empty()) return;
    // The vertex of every crossed edge from the block's corners (0 .. 8 along each axis): its
    // own crossings, and those its upper neighbours own on the faces they share. Only crossed
    // edges are read, and each is written first, so the table is never cleared.
    std::uint32_t* vertex = vertexSlots.local().data();
    const auto slot = [](int x, int y, int z, int axis) { return ((x * kCorners + y) * kCorners + z) * 3 + axis; };
    for (int d = 0; d < 8; ++d) {
      const int ox = (d & 1) * kBlock, oy = ((d >> 1) & 1) * kBlock, oz = ((d >> 2) & 1) * kBlock;
      const BlockPart* owner = d == 0 ? &part : blockOf(blocks[n].offsetBy(ox, oy, oz));
      if (!owner) continue;
      for (size_t i = 0; i < owner->keys.size(); ++i) {
        const int key = owner->keys[i], axis = key % 3, voxel = key / 3;
        const int x = voxel >> 6, y = (voxel >> 3) & 7, z = voxel & 7;
        if ((ox && x) || (oy && y) || (oz && z)) continue;  // not on a face this block shares
        vertex[slot(x + ox, y + oy, z + oz, axis)] = owner->base + std::uint32_t(i);
      }
    }
    auto vertexOf = [&](int x, int y, int z, int axis) { return vertex[slot(x, y, z, axis)]; };
    size_t triangles = 0;
    for (const std::uint8_t index : part.cases)
      for (const int* e = table[index].edges; *e >= 0; e += 3) ++triangles;
    part.triangles.reserve(triangles);
    for (int x = 0, cell = 0; x < kBlock; ++x)
      for (int y = 0; y < kBlock; ++y)
        for (int z = 0; z < kBlock; ++z, ++cell) {
          const int index = part.cases[size_t(cell)];
          if (index == 0 || index == 255) continue;
          const Coord c = blocks[n].offsetBy(x, y, z);
          if (!inRegion(c)) continue;
          const int* edges = table[index].edges;
          for (int e = 0; edges[e] >= 0; e += 3) {
            std::uint32_t corner[3];
            for (int k = 0; k < 3; ++k) {
              const CubeEdge& edge = kEdge[edges[e + k]];
              corner[k] = vertexOf(x + edge.dx, y + edge.dy, z + edge.dz, edge.axis);
            }
            // VTK's table winds triangles counter-clockwise seen from outside (from lower values)
            // in index space; an index-to-world map that mirrors turns them clockwise in the world.
            if (mirrors) part.triangles.emplace_back(corner[0], corner[2], corner[1]);
            else part.triangles.emplace_back(corner[0], corner[1], corner[2]);
          }
        }
    std::vector<std::uint8_t>().swap(part.cases);
  });

  Mesh mesh;
  mesh.points.reserve(total);
  mesh.normals.reserve(total);
  size_t triangles = 0;
  for (const BlockPart& part : parts) triangles += part.triangles.size();
  mesh.triangles.reserve(triangles);
  for (const BlockPart& part : parts) {
    mesh.points.insert(mesh.points.end(), part.points.begin(), part.points.end());
    mesh.normals.insert(mesh.normals.end(), part.normals.begin(), part.normals.end());
    mesh.triangles.insert(mesh.triangles.end(), part.triangles.begin(), part.triangles.end());
  }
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

}  // namespace voxlens
