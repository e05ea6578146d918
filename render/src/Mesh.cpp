#include <voxlens/render/Mesh.h>

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Volume.h>

#include <openvdb/tools/Morphology.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/parallel_for.h>

#include <vtkMarchingCubesTriangleCases.h>

#include <algorithm>
#include <cstdint>
#include <unordered_map>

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

struct CoordHash {
  size_t operator()(const Coord& c) const {
    return size_t(c.x()) * 73856093u ^ size_t(c.y()) * 19349663u ^ size_t(c.z()) * 83492791u;
  }
};

using CellTree = openvdb::MaskTree;
using CellLeaf = CellTree::LeafNodeType;

/// The edge crossings whose lower end lies in one leaf of the cell topology, in the order of
/// their keys (voxel offset * 3 + axis), and the triangles of the leaf's cells.
struct LeafPart {
  std::vector<std::uint16_t> keys;
  std::vector<Vec3f> points, normals;
  std::vector<openvdb::Vec3I> triangles;
  std::uint32_t base = 0;  // index of this leaf's first point in the whole mesh
};

/// Values as the surface sees them: the grid's, or the background outside the object's mask.
class Field {
 public:
  Field(const openvdb::FloatGrid& grid, const openvdb::MaskGrid* mask)
      : values_(grid.getConstAccessor()), background_(grid.background()) {
    if (mask) mask_.emplace(mask->getConstAccessor());
  }
  float operator()(const Coord& c) const {
    if (mask_ && !mask_->isValueOn(c)) return background_;
    return values_.getValue(c);
  }
  Vec3d gradient(const Coord& c) const {  // central differences, index space
    return Vec3d((*this)(c.offsetBy(1, 0, 0)) - (*this)(c.offsetBy(-1, 0, 0)),
                 (*this)(c.offsetBy(0, 1, 0)) - (*this)(c.offsetBy(0, -1, 0)),
                 (*this)(c.offsetBy(0, 0, 1)) - (*this)(c.offsetBy(0, 0, -1))) * 0.5;
  }

 private:
  openvdb::FloatGrid::ConstAccessor values_;
  std::optional<openvdb::MaskGrid::ConstAccessor> mask_;
  float background_;
};

}  // namespace

Mesh extractIsosurface(const openvdb::FloatGrid& grid, float iso, const IsosurfaceOptions& options) {
  if (!(iso > grid.background()))
    throw Error("iso-value " + std::to_string(iso) + " is not above the background " +
                std::to_string(grid.background()) + ": the surface would wrap all space");
  // Cells whose corners can straddle iso: around the voxels that can be at or above it.
  openvdb::MaskGrid cells;
  if (options.mask) {
    cells.topologyUnion(*options.mask);
    cells.topologyIntersection(grid);
  } else {
    cells.topologyUnion(grid);
  }
  cells.tree().voxelizeActiveTiles();
  openvdb::tools::dilateActiveValues(cells.tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX, openvdb::tools::IGNORE_TILES);
  if (options.region) {
    // Edges of the region's cells start up to one voxel past its upper faces.
    openvdb::CoordBBox withEdges = *options.region;
    withEdges.max().offset(1);
    cells.clip(withEdges);
  }
  cells.tree().voxelizeActiveTiles();  // dilation and clipping may leave full blocks as tiles
  openvdb::tree::LeafManager<const CellTree> leaves(cells.tree());
  std::unordered_map<Coord, size_t, CoordHash> leafOf;
  for (size_t n = 0; n < leaves.leafCount(); ++n) leafOf[leaves.leaf(n).origin()] = n;
  std::vector<LeafPart> parts(leaves.leafCount());

  const openvdb::math::Transform& xform = grid.transform();
  const openvdb::Mat3d gradientToWorld = xform.baseMap()->getAffineMap()->getMat4().getMat3().inverse();
  const auto above = [iso](float v) { return v >= iso; };

  // Pass 1: one vertex per edge crossing, owned by the leaf of the edge's lower end.
  tbb::parallel_for(size_t(0), leaves.leafCount(), [&](size_t n) {
    const Field field(grid, options.mask);
    LeafPart& part = parts[n];
    for (auto voxel = leaves.leaf(n).cbeginValueOn(); voxel; ++voxel) {
      const Coord c = voxel.getCoord();
      const float v0 = field(c);
      for (int axis = 0; axis < 3; ++axis) {
        Coord next = c;
        next[axis] += 1;
        const float v1 = field(next);
        if (above(v0) == above(v1)) continue;
        // Kept off the corners so that crossings on different edges never coincide.
        const double t = std::clamp(double(iso - v0) / double(v1 - v0), 1e-4, 1.0 - 1e-4);
        Vec3d p(c.x(), c.y(), c.z());
        p[axis] += t;
        const Vec3d g = field.gradient(c) * (1.0 - t) + field.gradient(next) * t;
        part.keys.push_back(std::uint16_t(voxel.pos() * 3 + unsigned(axis)));
        part.points.push_back(Vec3f(xform.indexToWorld(p)));
        part.normals.push_back(Vec3f(-(gradientToWorld * g).unitSafe()));
      }
    }
  });
  std::uint32_t total = 0;
  for (LeafPart& part : parts) {
    part.base = total;
    total += std::uint32_t(part.points.size());
  }

  // Pass 2: the triangles of each cell from the table, on the vertices of its crossed edges.
  const vtkMarchingCubesTriangleCases* cases = vtkMarchingCubesTriangleCases::GetCases();
  tbb::parallel_for(size_t(0), leaves.leafCount(), [&](size_t n) {
    const Field field(grid, options.mask);
    LeafPart& part = parts[n];
    auto vertexOf = [&](const Coord& c, int axis) {
      const LeafPart& owner = parts[leafOf.at(c & ~(CellLeaf::DIM - 1))];
      const auto key = std::uint16_t(CellLeaf::coordToOffset(c) * 3 + unsigned(axis));
      const auto at = std::lower_bound(owner.keys.begin(), owner.keys.end(), key);
      return owner.base + std::uint32_t(at - owner.keys.begin());
    };
    for (auto voxel = leaves.leaf(n).cbeginValueOn(); voxel; ++voxel) {
      const Coord c = voxel.getCoord();
      if (options.region && !options.region->isInside(c)) continue;
      int index = 0;
      for (int v = 0; v < 8; ++v)
        if (above(field(c.offsetBy(kCorner[v][0], kCorner[v][1], kCorner[v][2])))) index |= 1 << v;
      if (index == 0 || index == 255) continue;
      const int* edges = cases[index].edges;
      for (int e = 0; edges[e] >= 0; e += 3) {
        std::uint32_t corner[3];
        for (int k = 0; k < 3; ++k) {
          const CubeEdge& edge = kEdge[edges[e + k]];
          corner[k] = vertexOf(c.offsetBy(edge.dx, edge.dy, edge.dz), edge.axis);
        }
        // VTK's table winds triangles counter-clockwise seen from outside (from lower values).
        part.triangles.emplace_back(corner[0], corner[1], corner[2]);
      }
    }
  });

  Mesh mesh;
  mesh.points.reserve(total);
  mesh.normals.reserve(total);
  for (const LeafPart& part : parts) {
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
