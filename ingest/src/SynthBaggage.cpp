// The synthetic bag: objects are signed distance functions in mm, voxelised with one voxel of
// anti-aliasing (partial-volume effect, as a scanner would see them) and a little CT grain.
#include <voxlens/ingest/Synth.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

namespace voxlens {

namespace {

using openvdb::Vec3d;

constexpr double kCubeMm = 640.0;
constexpr float kAir = -1000.0f;

double sdBox(const Vec3d& p, const Vec3d& center, const Vec3d& half) {
  const Vec3d q(std::abs(p.x() - center.x()) - half.x(), std::abs(p.y() - center.y()) - half.y(),
                std::abs(p.z() - center.z()) - half.z());
  const Vec3d outside(std::max(q.x(), 0.0), std::max(q.y(), 0.0), std::max(q.z(), 0.0));
  return outside.length() + std::min(std::max(q.x(), std::max(q.y(), q.z())), 0.0);
}

/// Capped cylinder along one axis (0 = x, 1 = y, 2 = z) from a to b at the given radius.
double sdCylinder(const Vec3d& p, int axis, const Vec3d& center, double radius, double halfLength) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double radial = std::hypot(p[u] - center[u], p[v] - center[v]) - radius;
  const double along = std::abs(p[axis] - center[axis]) - halfLength;
  return std::min(std::max(radial, along), 0.0) + std::hypot(std::max(radial, 0.0), std::max(along, 0.0));
}

/// Torus whose ring lies in the plane normal to the given axis.
double sdTorus(const Vec3d& p, int axis, const Vec3d& center, double ring, double tube) {
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double q = std::hypot(p[u] - center[u], p[v] - center[v]) - ring;
  return std::hypot(q, p[axis] - center[axis]) - tube;
}

/// Four-pointed star prism in the x-y plane (tips along +-x and +-y), thickness along z.
double sdStar(const Vec3d& p, const Vec3d& center, double outer, double inner, double halfThickness) {
  const double x = std::abs(p.x() - center.x()), y = std::abs(p.y() - center.y());
  // In the first quadrant the star is the union of two triangles: (0,0)-(outer,0)-(0,inner)... as
  // a polygon (outer,0) -> (inner/sqrt2, inner/sqrt2) -> (0,outer); distance by its two edges.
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
  const bool inside = s1 >= 0.0 && s2 >= 0.0;
  const double planar = inside ? -std::min(d1, d2) : std::min(d1, d2);
  const double along = std::abs(p.z() - center.z()) - halfThickness;
  return std::min(std::max(planar, along), 0.0) + std::hypot(std::max(planar, 0.0), std::max(along, 0.0));
}

/// Deterministic per-voxel grain in [-1, 1].
float grain(int i, int j, int k) {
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

class BagScene {
 public:
  explicit BagScene(int size) : voxelMm_(kCubeMm / size) {
    const Vec3d bagCenter(320, 320, 320), bagHalf(280, 170, 120);
    auto add = [&](int label, float value, Vec3d lo, Vec3d hi, std::function<double(const Vec3d&)> solid,
                   std::function<double(const Vec3d&)> hull = nullptr) {
      objects_.push_back({label, value, lo, hi, solid, hull ? hull : solid});
    };
    // Order is priority: where two objects overlap, the earlier one wins.
    // Scissors: two thin steel blades crossing at a pivot, with plastic rings.
    const Vec3d pivot(470, 400, 380);
    for (double angle : {0.2, -0.2}) {
      add(kBagScissors, 2900, pivot - Vec3d(70, 8, 40), pivot + Vec3d(70, 8, 40), [=](const Vec3d& p) {
        const double c = std::cos(angle), s = std::sin(angle);
        const Vec3d d = p - pivot;
        const Vec3d r(c * d.x() + s * d.z(), d.y(), -s * d.x() + c * d.z());
        return sdBox(r, Vec3d(10, 0, 0), Vec3d(55, 1.5, 4.5));
      });
    }
    for (double dz : {-14.0, 14.0}) {
      const Vec3d ring = pivot + Vec3d(-62, 0, dz);
      add(kBagScissors, 300, ring - Vec3d(20, 6, 20), ring + Vec3d(20, 6, 20),
          [=](const Vec3d& p) { return sdTorus(p, 1, ring, 11, 3); });
    }
    // Engine-like block: steel with three bores.
    const Vec3d engine(140, 230, 330), engineHalf(70, 70, 60);
    add(kBagEngine, 2800, engine - engineHalf, engine + engineHalf, [=](const Vec3d& p) {
      double d = sdBox(p, engine, engineHalf);
      for (double x : {100.0, 140.0, 180.0}) d = std::max(d, -sdCylinder(p, 1, Vec3d(x, 230, 330), 18, 80));
      return d;
    }, [=](const Vec3d& p) { return sdBox(p, engine, engineHalf); });
    // Metal bottle lying along x, 80% full of liquid.
    const Vec3d bottle(500, 200, 250);
    add(kBagBottle, 2500, bottle - Vec3d(80, 35, 35), bottle + Vec3d(80, 35, 35),
        [=](const Vec3d& p) { return std::max(sdCylinder(p, 0, bottle, 35, 80), -sdCylinder(p, 0, bottle, 32.5, 77)); },
        [=](const Vec3d& p) { return sdCylinder(p, 0, bottle, 35, 80); });
    add(kBagLiquid, 60, bottle - Vec3d(77, 33, 33), bottle + Vec3d(77, 33, 33), [=](const Vec3d& p) {
      return std::max(sdCylinder(p, 0, bottle, 32.5, 77), p.y() - (bottle.y() + 20));
    });
    // Shuriken between the mugs, touching mugs A and B with its side tips.
    const Vec3d star(325, 205, 328);
    add(kBagShuriken, 1400, star - Vec3d(46, 46, 4), star + Vec3d(46, 46, 4),
        [=](const Vec3d& p) { return sdStar(p, star, 45, 14, 3); });
    // Ceramic mugs standing on the bottom of the bag, each with a handle.
    const std::pair<int, Vec3d> mugs[] = {{kBagMugA, {280, 204, 370}}, {kBagMugB, {370, 204, 370}},
                                          {kBagMugC, {325, 204, 270}}};
    for (const auto& [label, c] : mugs) {
      const double handleX = label == kBagMugB ? 52 : -52;
      add(label, 1400, c - Vec3d(70, 48, 42), c + Vec3d(70, 48, 42), [=](const Vec3d& p) {
        const double cup = std::max(sdCylinder(p, 1, c, 40, 47.5), -sdCylinder(p, 1, c + Vec3d(0, 6, 0), 34, 47.5));
        const double handle = std::max(sdTorus(p, 2, c + Vec3d(handleX, 0, 0), 22, 5), -(std::abs(p.x() - c.x()) - 39));
        return std::min(cup, handle);
      }, [=](const Vec3d& p) { return sdCylinder(p, 1, c, 40, 47.5); });
    }
    // Telescopic handle rods, aluminium, along the back wall.
    for (double z : {260.0, 380.0}) {
      const Vec3d rod(62, 320, z);
      add(kBagHandleRods, 2600, rod - Vec3d(8, 162, 8), rod + Vec3d(8, 162, 8),
          [=](const Vec3d& p) { return sdCylinder(p, 1, rod, 7, 160); });
    }
    // Rubber wheels under the four bottom corners.
    for (double x : {75.0, 565.0})
      for (double z : {225.0, 415.0}) {
        const Vec3d wheel(x, 127, z);
        add(kBagWheels, 250, wheel - Vec3d(23, 23, 11), wheel + Vec3d(23, 23, 11),
            [=](const Vec3d& p) { return sdCylinder(p, 2, wheel, 22, 10); });
      }
    // Shell: a 5 mm plastic box; frame rails along its four long edges.
    add(kBagShell, 150, bagCenter - bagHalf - Vec3d(3), bagCenter + bagHalf + Vec3d(3),
        [=](const Vec3d& p) { return std::abs(sdBox(p, bagCenter, bagHalf)) - 2.5; });
    for (double y : {-1.0, 1.0})
      for (double z : {-1.0, 1.0}) {
        const Vec3d rail(320, 320 + y * 164, 320 + z * 114);
        add(kBagFrame, 400, rail - Vec3d(282, 7, 7), rail + Vec3d(282, 7, 7),
            [=](const Vec3d& p) { return sdCylinder(p, 0, rail, 6, 280); });
      }
    clothesLo_ = bagCenter - bagHalf + Vec3d(3);
    clothesHi_ = bagCenter + bagHalf - Vec3d(3);
  }

  /// Value and label of voxel (i, j, k).
  void sample(int i, int j, int k, float& value, std::int32_t& label) const {
    const Vec3d p = (Vec3d(i, j, k) + Vec3d(0.5)) * voxelMm_;
    const double h = voxelMm_;
    float under = kAir;
    std::int32_t underLabel = kBagAir;
    if (inBox(p, clothesLo_, clothesHi_, 0.0) && clothesAllowed(p)) {
      // Folded fabric: thin wavy layers with air between them.
      const double fold = std::sin(2.0 * M_PI * (p.y() + 12.0 * std::sin(p.x() / 45.0) + 9.0 * std::cos(p.z() / 38.0)) / 16.0);
      const double coverage = std::clamp((fold - 0.1) * 2.0 * 16.0 / (2.0 * M_PI * h) + 0.5, 0.0, 1.0);
      under = float(kAir + coverage * (-170.0 + 40.0 * std::sin(p.x() / 23.0 + p.z() / 31.0) - kAir));
      if (coverage >= 0.5) underLabel = kBagClothes;
    }
    value = under;
    label = underLabel;
    for (const Object& object : objects_) {
      if (!inBox(p, object.lo, object.hi, h)) continue;
      const double coverage = std::clamp(0.5 - object.solid(p) / h, 0.0, 1.0);
      if (coverage <= 0.0) continue;
      value = float(under + coverage * (object.value - under));
      label = coverage >= 0.5 ? object.label : underLabel;
      break;
    }
    if (value > kAir) value += 12.0f * grain(i, j, k);
  }

 private:
  static bool inBox(const Vec3d& p, const Vec3d& lo, const Vec3d& hi, double pad) {
    return p.x() >= lo.x() - pad && p.y() >= lo.y() - pad && p.z() >= lo.z() - pad &&
           p.x() <= hi.x() + pad && p.y() <= hi.y() + pad && p.z() <= hi.z() + pad;
  }
  bool clothesAllowed(const Vec3d& p) const {
    for (const Object& object : objects_)
      if (object.label != kBagShell && object.label != kBagFrame && inBox(p, object.lo, object.hi, 5.0) &&
          object.hull(p) < 4.0)
        return false;
    return true;
  }

  double voxelMm_;
  std::vector<Object> objects_;
  Vec3d clothesLo_, clothesHi_;
};

}  // namespace

Volume synthBaggage(int size) {
  if (size < 32 || size > 1024) throw Error("synth baggage --size " + std::to_string(size) + ": must be in 32..1024");
  const BagScene scene(size);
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

  VolumeInfo info;
  info.spacing = openvdb::Vec3d(kCubeMm / size);
  info.modality = "baggage-CT";
  info.units = "HU";
  info.source = "voxlens synth baggage --size " + std::to_string(size);
  const float threshold = -900.0f;
  Volume volume = makeVolume(values, info, &threshold);
  volume.labels = buildLabelGrid(labels);
  volume.labels->setName("labels");
  volume.labels->setTransform(volume.grid->transform().copy());
  volume.labelNames = {{kBagShell, "shell"},   {kBagFrame, "frame"},      {kBagWheels, "wheels"},
                       {kBagHandleRods, "handle rods"}, {kBagClothes, "clothes"}, {kBagMugA, "mug A"},
                       {kBagMugB, "mug B"},     {kBagMugC, "mug C"},       {kBagShuriken, "shuriken"},
                       {kBagBottle, "metal bottle"}, {kBagLiquid, "liquid"}, {kBagEngine, "engine block"},
                       {kBagScissors, "scissors"}};
  return volume;
}

}  // namespace voxlens
