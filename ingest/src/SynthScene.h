// Shared by the synthetic scenes: signed distance functions in mm, CT grain, and turning a
// scene's per-voxel sample into a volume with its labels grid.
#pragma once

#include <voxlens/sparse/Volume.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <string>

namespace voxlens::synth {

using openvdb::Vec3d;

constexpr float kAir = -1000.0f;

inline double sdBox(const Vec3d& p, const Vec3d& center, const Vec3d& half) {
  const Vec3d q(std::abs(p.x() - center.x()) - half.x(), std::abs(p.y() - center.y()) - half.y(),
                std::abs(p.z() - center.z()) - half.z());
  const Vec3d outside(std::max(q.x(), 0.0), std::max(q.y(), 0.0), std::max(q.z(), 0.0));
  return outside.length() + std::min(std::max(q.x(), std::max(q.y(), q.z())), 0.0);
}

/// Capped cylinder along one axis (0 = x, 1 = y, 2 = z) from a to b at the given radius.
inline double sdCylinder(const Vec3d& p, int axis, const Vec3d& center, double radius, double halfLength) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double radial = std::hypot(p[u] - center[u], p[v] - center[v]) - radius;
  const double along = std::abs(p[axis] - center[axis]) - halfLength;
  return std::min(std::max(radial, along), 0.0) + std::hypot(std::max(radial, 0.0), std::max(along, 0.0));
}

/// Approximate signed distance to a cylinder along y with an elliptic section (semi-axes a along
/// x, b along z), capped at |y - centre.y| = halfLength: first order in the ellipse's implicit
/// function, exact on the axes, good for walls much thinner than the ellipse.
inline double sdEllipticCylinder(const Vec3d& p, const Vec3d& center, double a, double b, double halfLength) {
  const double x = (p.x() - center.x()) / a, z = (p.z() - center.z()) / b;
  const double k = std::max(std::hypot(x, z), 1e-9);
  const double gradient = std::hypot(x / a, z / b) / k;
  const double planar = (k - 1.0) / std::max(gradient, 1e-9);
  const double along = std::abs(p.y() - center.y()) - halfLength;
  return std::min(std::max(planar, along), 0.0) + std::hypot(std::max(planar, 0.0), std::max(along, 0.0));
}

/// Torus whose ring lies in the plane normal to the given axis.
inline double sdTorus(const Vec3d& p, int axis, const Vec3d& center, double ring, double tube) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double q = std::hypot(p[u] - center[u], p[v] - center[v]) - ring;
  return std::hypot(q, p[axis] - center[axis]) - tube;
}

/// Four-pointed star prism in the x-y plane (tips along the diagonals), thickness along z.
inline double sdStar(const Vec3d& p, const Vec3d& center, double outer, double inner, double halfThickness) {
  // Folded into the first quadrant of a frame turned by 45 degrees, the star is the union of the
  // triangles (0,0)-(outer,0)-(a,a) and (0,0)-(a,a)-(0,outer), a = inner/sqrt2; its distance is
  // the distance to the nearer of their two outer edges.
  const double u = p.x() - center.x(), v = p.y() - center.y();
  const double x = std::abs(u + v) / std::sqrt(2.0), y = std::abs(u - v) / std::sqrt(2.0);
  const double a = inner / std::sqrt(2.0);
  auto edge = [&](double x0, double y0, double x1, double y1) {
    const double ex = x1 - x0, ey = y1 - y0;
    const double t = std::clamp(((x - x0) * ex + (y - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
    const double dx = x - (x0 + t * ex), dy = y - (y0 + t * ey);
    const double side = ex * (y - y0) - ey * (x - x0);  // > 0: towards the centre
    return std::make_pair(std::hypot(dx, dy), side);
  };
  const auto [d1, s1] = edge(outer, 0.0, a, a);
  const auto [d2, s2] = edge(a, a, 0.0, outer);
  const bool inside = s1 >= 0.0 || s2 >= 0.0;  // the star is concave at (a, a): a union of two triangles
  const double planar = inside ? -std::min(d1, d2) : std::min(d1, d2);
  const double along = std::abs(p.z() - center.z()) - halfThickness;
  return std::min(std::max(planar, along), 0.0) + std::hypot(std::max(planar, 0.0), std::max(along, 0.0));
}

/// Deterministic per-voxel grain in [-1, 1].
inline float grain(int i, int j, int k) {
  std::uint32_t h = std::uint32_t(i) * 73856093u ^ std::uint32_t(j) * 19349663u ^ std::uint32_t(k) * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return float(h & 0xffff) / 32767.5f - 1.0f;
}

struct Object {
  int label;
  float value;  ///< HU
  Vec3d lo, hi; ///< bounds in mm, for culling
  std::function<double(const Vec3d&)> solid;  ///< signed distance of the material
  std::function<double(const Vec3d&)> hull;   ///< signed distance of the outer hull (clothes stay out)
};

/// The volume of a scene over a cube of `cubeMm` sampled at size^3 voxels: scene.sample(i, j, k,
/// value, label) gives each voxel; values at or below `threshold` are left out of the grid.
template <typename Scene>
Volume voxelise(const Scene& scene, int size, double cubeMm, VolumeInfo info, float threshold,
                std::map<int, std::string> labelNames) {
  const openvdb::Coord dims(size, size, size);
  auto forEachVoxel = [size](int z0, int z1, auto&& body) {
    size_t n = 0;
    for (int k = z0; k < z1; ++k)
      for (int j = 0; j < size; ++j)
        for (int i = 0; i < size; ++i) body(i, j, k, n++);
  };
  DenseSource values{dims, [&](int z0, int z1, float* out) {
    forEachVoxel(z0, z1, [&](int i, int j, int k, size_t n) { std::int32_t l; scene.sample(i, j, k, out[n], l); });
  }};
  LabelSource labels{dims, [&](int z0, int z1, std::int32_t* out) {
    forEachVoxel(z0, z1, [&](int i, int j, int k, size_t n) { float v; scene.sample(i, j, k, v, out[n]); });
  }};
  info.spacing = openvdb::Vec3d(cubeMm / size);
  Volume volume = makeVolume(values, info, &threshold);
  volume.labels = buildLabelGrid(labels);
  volume.labels->setName("labels");
  volume.labels->setTransform(volume.grid->transform().copy());
  volume.labelNames = std::move(labelNames);
  return volume;
}

}  // namespace voxlens::synth
