// The synthetic bag: objects are signed distance functions in mm, voxelised with one voxel of
// anti-aliasing (partial-volume effect, as a scanner would see them) and a little CT grain.
#include <voxlens/ingest/Synth.h>

#include "SynthScene.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

namespace voxlens {

namespace {

using namespace synth;

constexpr double kCubeMm = 640.0;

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
    // Shuriken behind the gap between mugs A and B, its four diagonal tips touching their backs.
    const Vec3d star(325, 205, 331);
    add(kBagShuriken, 1400, star - Vec3d(46, 46, 4), star + Vec3d(46, 46, 4),
        [=](const Vec3d& p) { return sdStar(p, star, 45, 14, 3); });
    // Ceramic mugs standing on the bottom of the bag, each with a handle.
    const std::pair<int, Vec3d> mugs[] = {{kBagMugA, {280, 204, 370}}, {kBagMugB, {370, 204, 370}},
                                          {kBagMugC, {325, 204, 270}}};
    for (const auto& [label, centre] : mugs) {
      const Vec3d c = centre;  // a copy the lambdas can capture (C++17 cannot capture a structured binding)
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
    // Objects are painted over what lies beneath them by their coverage, the first listed last:
    // where two overlap or touch (the scissors' blades, the bottle and its liquid), a voxel
    // blends the two materials instead of one material with air.
    for (auto object = objects_.rbegin(); object != objects_.rend(); ++object) {
      if (!inBox(p, object->lo, object->hi, h)) continue;
      const double coverage = std::clamp(0.5 - object->solid(p) / h, 0.0, 1.0);
      if (coverage <= 0.0) continue;
      value = float(value + coverage * (object->value - value));
      if (coverage >= 0.5) label = object->label;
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
  if (size < 32 || size > 2048) throw Error("synth baggage --size " + std::to_string(size) + ": must be in 32..2048");
  VolumeInfo info;
  info.modality = "baggage-CT";
  info.units = "HU";
  info.source = "voxlens synth baggage --size " + std::to_string(size);
  return voxelise(BagScene(size), size, kCubeMm, info, -900.0f,
                  {{kBagShell, "shell"}, {kBagFrame, "frame"}, {kBagWheels, "wheels"}, {kBagHandleRods, "handle rods"},
                   {kBagClothes, "clothes"}, {kBagMugA, "mug A"}, {kBagMugB, "mug B"}, {kBagMugC, "mug C"},
                   {kBagShuriken, "shuriken"}, {kBagBottle, "metal bottle"}, {kBagLiquid, "liquid"},
                   {kBagEngine, "engine block"}, {kBagScissors, "scissors"}});
}

}  // namespace voxlens
