/// @file RayGeometry.h
/// @brief Rays in the volume's index space: frames clipped to boxes, the sample lattice, the
/// pieces of bent lens rays, and box exits for leaps over empty space.
#pragma once

#include <voxlens/render/Camera.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

namespace voxlens::render_internal {

using openvdb::Coord;
using openvdb::Vec3d;

/// A straight ray, or a straight piece of a bent one, in the volume's index space: positions
/// origin + direction * t for t in [tEnter, tExit], where it is inside the sampled box
/// [0, dims-1]^3 (and inside its piece). t is the world distance along the whole ray in units of
/// the volume's shortest voxel edge (IndexMap::unitWorld), so that one sample lattice runs
/// across the pieces, and a step means the same thickness in every direction through voxels of
/// any shape; depthOffset + t * worldPerIndex is the depth.
struct RayFrame {
  Vec3d origin, direction;  // index space; direction: index displacement per unit of t
  Vec3d inverseDirection;   // 1 / direction per axis (infinite along axes the ray does not move)
  double worldPerIndex = 1.0;
  double depthOffset = 0.0;
  double tEnter = 0.0, tExit = -1.0;
};

/// The world-to-index map as one matrix, applied inline (the Transform's virtual maps cost more
/// per ray than the rest of the ray setup), and the unit of the rays' parameter.
struct IndexMap {
  openvdb::Mat4d worldToIndex;
  double unitWorld;  // the world length of the shortest voxel edge
  double unitsPerWorld;  // 1 / unitWorld
  explicit IndexMap(const openvdb::math::Transform& xform)
      : worldToIndex(xform.baseMap()->getAffineMap()->getMat4().inverse()), unitWorld(shortestEdge(xform)),
        unitsPerWorld(1.0 / unitWorld) {}

  /// The world length of the shortest of the index axes' unit steps (OpenVDB maps row vectors:
  /// axis a goes to row a of the matrix).
  static double shortestEdge(const openvdb::math::Transform& xform) {
    const openvdb::Mat4d m = xform.baseMap()->getAffineMap()->getMat4();
    double shortest = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) shortest = std::min(shortest, Vec3d(m(a, 0), m(a, 1), m(a, 2)).length());
    return shortest;
  }
};

/// Narrows [t0, t1] to the parameters where the frame's line lies in the box [lo, hi]; t1 < t0
/// when it misses.
[[gnu::always_inline]] inline void clipToBox(const RayFrame& f, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1) {
  for (int a = 0; a < 3; ++a) {
    if (std::abs(f.direction[a]) < 1e-12) {
      if (f.origin[a] < lo[a] || f.origin[a] > hi[a]) t1 = -std::numeric_limits<double>::infinity();
      continue;
    }
    double ta = (lo[a] - f.origin[a]) * f.inverseDirection[a], tb = (hi[a] - f.origin[a]) * f.inverseDirection[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
}

/// The frame of the straight line origin + direction * t (index space), clipped to the sampled
/// box of a volume of `dims` voxels and to t in [tBegin, tEnd].
[[gnu::always_inline]] inline RayFrame clippedFrame(const Vec3d& origin, const Vec3d& direction, double tBegin, double tEnd,
                                                   const Coord& dims) {
  RayFrame f;
  f.origin = origin;
  f.direction = direction;
  for (int a = 0; a < 3; ++a) f.inverseDirection[a] = 1.0 / f.direction[a];
  f.tEnter = tBegin;
  f.tExit = tEnd;
  clipToBox(f, Vec3d(0.0), (dims - Coord(1)).asVec3d(), f.tEnter, f.tExit);
  return f;
}

/// The lattice points k (at t = tStart + k * step) a march takes in a frame: [first, last], from
/// `from` on. The frame's ends are widened by a hair: an extra sample is exact, a lost one is not.
inline std::pair<long, long> latticeRange(const RayFrame& f, double tStart, double inverseStep, long from) {
  return {std::max({0L, from, long(std::ceil((f.tEnter - tStart) * inverseStep - 1e-6))}),
          long(std::floor((f.tExit - tStart) * inverseStep + 1e-6))};
}

/// Narrows frame f to the lattice points k (at t = tStart + k * step) whose points lie in the
/// half-open brick [lo, hi) on every axis, with ends half a step from them, so that the
/// widening of latticeRange() takes no point of a neighbour brick. Each axis' test of a point
/// against a plane is one expression, whichever brick asks, and is monotone in the plane, so
/// the bricks of a k-d split share out every lattice point of a ray exactly once.
inline void keepBrickLattice(RayFrame& f, double tStart, double step, const openvdb::BBoxd& brick) {
  const double inverseStep = 1.0 / step;
  double first = -std::numeric_limits<double>::infinity(), end = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double lo = brick.min()[a], hi = brick.max()[a];
    if (std::abs(f.direction[a]) < 1e-12) {  // along the planes: in or out whole
      if (!(f.origin[a] >= lo && f.origin[a] < hi)) end = first;
      continue;
    }
    // The lattice position where the ray meets each plane; a point at or past it is beyond the plane.
    const auto at = [&](double plane) { return ((plane - f.origin[a]) * f.inverseDirection[a] - tStart) * inverseStep; };
    if (f.direction[a] > 0.0) {  // x >= lo from k = ceil(at(lo)); x < hi before k = ceil(at(hi))
      if (std::isfinite(lo)) first = std::max(first, std::ceil(at(lo)));
      if (std::isfinite(hi)) end = std::min(end, std::ceil(at(hi)));
    } else {  // x >= lo up to k = floor(at(lo)); x < hi from k = floor(at(hi)) + 1
      if (std::isfinite(lo)) end = std::min(end, std::floor(at(lo)) + 1.0);
      if (std::isfinite(hi)) first = std::max(first, std::floor(at(hi)) + 1.0);
    }
  }
  if (end <= first) {
    f.tExit = -std::numeric_limits<double>::infinity();
    return;
  }
  if (std::isfinite(first)) f.tEnter = std::max(f.tEnter, tStart + (first - 0.5) * step);
  if (std::isfinite(end)) f.tExit = std::min(f.tExit, tStart + (end - 0.5) * step);
}

/// A ray as the pieces render() marches: the straight ray of a pixel, or a lens ray bent at
/// t_min. Piece i holds the world points start + direction * (t - tFrom) for world parameter t
/// in [tFrom, tTo]; directions need not be unit.
struct RayPath {
  struct Piece {
    Vec3d start, direction;
    double tFrom, tTo;
  };
  Piece pieces[2];
  int count = 1;
  bool unitDirections = false;  // every piece's direction has length 1
  static RayPath straight(const Ray& ray) {
    RayPath path;
    path.pieces[0] = {ray.origin, ray.direction, 0.0, std::numeric_limits<double>::infinity()};
    path.unitDirections = true;  // a Ray's direction is a unit vector
    return path;
  }
};

/// The index-space frames of a path's pieces, with one parameter over the whole path: world arc
/// length in units of the shortest voxel edge.
struct IndexPath {
  RayFrame frames[2];
  int count = 0;
  bool missesTheBox() const {
    for (int i = 0; i < count; ++i)
      if (frames[i].tExit >= frames[i].tEnter) return false;
    return true;
  }
  [[gnu::always_inline]] IndexPath(const RayPath& path, const IndexMap& map, const Coord& dims) : count(path.count) {
    double arc = 0.0;  // the parameter at the start of the piece
    for (int i = 0; i < count; ++i) {
      const RayPath::Piece& piece = path.pieces[i];
      const Vec3d start = map.worldToIndex.transform(piece.start);
      // The parameter per unit of the piece's t; known for unit directions (a square root and a
      // division on each ray's chain of dependent steps: 1 to 3% of a CT frame).
      const double length = path.unitDirections ? map.unitsPerWorld : piece.direction.length() * map.unitsPerWorld;
      const double inverseLength = path.unitDirections ? map.unitWorld : 1.0 / length;
      const Vec3d heading = map.worldToIndex.transform3x3(piece.direction) * inverseLength;
      const double arcEnd = arc + (piece.tTo - piece.tFrom) * length;
      frames[i] = clippedFrame(start - heading * arc, heading, arc, arcEnd, dims);
      frames[i].worldPerIndex = inverseLength;
      frames[i].depthOffset = piece.tFrom - arc * inverseLength;
      arc = arcEnd;
    }
  }
};

/// Deterministic per-pixel offset in [0, 1) for jittered first samples.
inline double pixelJitter(int x, int y) {
  std::uint32_t h = std::uint32_t(x) * 0x9E3779B1u ^ std::uint32_t(y) * 0x85EBCA77u;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  return double(h & 0xffffff) / double(0x1000000);
}

}  // namespace voxlens::render_internal
