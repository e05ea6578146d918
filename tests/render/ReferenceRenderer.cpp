#include "ReferenceRenderer.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace voxlens::test {

using openvdb::Vec3d;

DenseVolume denseCopy(const Volume& volume) {
  DenseVolume dense;
  dense.dims = volume.info.dims;
  dense.background = volume.grid->background();
  dense.transform = volume.grid->transformPtr();
  dense.values.assign(size_t(dense.dims.x()) * size_t(dense.dims.y()) * size_t(dense.dims.z()), dense.background);
  auto accessor = volume.grid->getConstAccessor();
  size_t n = 0;
  for (int z = 0; z < dense.dims.z(); ++z)
    for (int y = 0; y < dense.dims.y(); ++y)
      for (int x = 0; x < dense.dims.x(); ++x) dense.values[n++] = accessor.getValue(openvdb::Coord(x, y, z));
  return dense;
}

namespace {

struct Sample {
  double value;
  Vec3d gradient;  // index space
};

double voxel(const DenseVolume& v, int x, int y, int z) {
  if (x < 0 || y < 0 || z < 0 || x >= v.dims.x() || y >= v.dims.y() || z >= v.dims.z()) return v.background;
  return v.values[size_t(x) + size_t(v.dims.x()) * (size_t(y) + size_t(v.dims.y()) * size_t(z))];
}

/// The trilinear interpolant at p and its exact gradient.
Sample trilinear(const DenseVolume& v, const Vec3d& p) {
  const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
  const double u[3] = {p.x() - i, p.y() - j, p.z() - k};
  Sample s{0.0, Vec3d(0.0)};
  for (int corner = 0; corner < 8; ++corner) {
    const int d[3] = {corner & 1, (corner >> 1) & 1, (corner >> 2) & 1};
    const double c = voxel(v, i + d[0], j + d[1], k + d[2]);
    double weight = 1.0;
    Vec3d derivative(1.0);
    for (int a = 0; a < 3; ++a) {
      const double w = d[a] ? u[a] : 1.0 - u[a];
      weight *= w;
      for (int b = 0; b < 3; ++b) derivative[b] *= (a == b) ? (d[a] ? 1.0 : -1.0) : w;
    }
    s.value += weight * c;
    s.gradient += derivative * c;
  }
  return s;
}

}  // namespace

double valueAt(const DenseVolume& volume, const Vec3d& p) { return trilinear(volume, p).value; }

Image referenceRender(const DenseVolume& volume, const TransferFunction& tf, const Camera& camera,
                      const RenderSettings& settings) {
  Image image(settings.width, settings.height);
  const openvdb::Mat4d indexToWorld = volume.transform->baseMap()->getAffineMap()->getMat4();
  const openvdb::Mat4d worldToIndex = indexToWorld.inverse();
  // OpenVDB maps row vectors, world = index * M, so the Jacobian is M^T and gradients map by
  // J^-T = M^-1 (as a matrix on column vectors).
  const openvdb::Mat3d inverse = indexToWorld.getMat3().inverse();
  const Vec3d hi = (volume.dims - openvdb::Coord(1)).asVec3d();
  const Vec3d spacing = volume.transform->voxelSize();
  const double unitWorld = std::min({spacing.x(), spacing.y(), spacing.z()});
  const Shading& shading = settings.shading;
  for (int y = 0; y < settings.height; ++y)
    for (int x = 0; x < settings.width; ++x) {
      const Ray ray = camera.rayThrough(x + 0.5, y + 0.5, settings.width, settings.height);
      const Vec3d start = worldToIndex.transform(ray.origin);
      // The lattice's unit is a world distance of the shortest voxel edge (ray.direction is a
      // world unit vector): the index displacement per unit is the map of that distance.
      const double indexPerWorld = 1.0 / unitWorld;
      const Vec3d direction = worldToIndex.transform3x3(ray.direction * unitWorld);
      // Where the ray is inside the sampled box, in those units from its origin.
      double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        if (std::abs(direction[a]) < 1e-12) {
          if (start[a] < 0.0 || start[a] > hi[a]) t1 = -1.0;
          continue;
        }
        double ta = (0.0 - start[a]) / direction[a], tb = (hi[a] - start[a]) / direction[a];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      double r = 0, g = 0, b = 0, alpha = 0;
      float depth = std::numeric_limits<float>::infinity();
      const Vec3d view = -ray.direction;
      const Vec3d light = shading.lightDirection ? shading.lightDirection->unitSafe() : view;
      const Vec3d halfway = (light + view).unitSafe();
      for (double t = t0; t1 >= t0 && t <= t1 + 1e-9 && alpha < settings.earlyTermination; t += settings.step) {
        const Sample s = trilinear(volume, start + direction * t);
        const Rgba c = tf.evaluate(float(s.value));
        if (!(c.a > 0.0f)) continue;
        const double a = 1.0 - std::pow(1.0 - std::min(double(c.a), 0.999999), settings.step);
        double cr = c.r, cg = c.g, cb = c.b;
        Vec3d normal(0.0);
        for (int row = 0; row < 3; ++row)
          for (int column = 0; column < 3; ++column) normal[row] += inverse(row, column) * s.gradient[column];
        if (shading.enabled && normal.length() > 1e-6) {
          const Vec3d n = normal.unitSafe();
          const double lit = shading.ambient + shading.diffuse * std::abs(n.dot(light));
          const double highlight = shading.specular * std::pow(std::abs(n.dot(halfway)), double(shading.shininess));
          cr = cr * lit + highlight;
          cg = cg * lit + highlight;
          cb = cb * lit + highlight;
        }
        if (std::isinf(depth)) depth = float(t / indexPerWorld);
        const double w = (1.0 - alpha) * a;
        r += w * cr;
        g += w * cg;
        b += w * cb;
        alpha += w;
      }
      image.at(x, y) = Rgba{float(r), float(g), float(b), float(alpha)};
      image.depth[size_t(y) * size_t(settings.width) + size_t(x)] = depth;
    }
  return image;
}

ImageDifference compareImages(const Image& a, const Image& b) {
  ImageDifference d;
  if (a.width != b.width || a.height != b.height) {
    d.largest = std::numeric_limits<double>::infinity();
    return d;
  }
  double sum = 0.0;
  for (size_t n = 0; n < a.pixels.size(); ++n) {
    const Rgba &p = a.pixels[n], &q = b.pixels[n];
    if (p.a <= 0.0f && q.a <= 0.0f) continue;
    for (const double difference : {std::abs(double(p.r) - q.r), std::abs(double(p.g) - q.g), std::abs(double(p.b) - q.b)}) {
      sum += difference;
      d.largest = std::max(d.largest, difference);
    }
    ++d.pixels;
  }
  d.mean = d.pixels ? sum / (3.0 * double(d.pixels)) : 0.0;
  return d;
}

}  // namespace voxlens::test
