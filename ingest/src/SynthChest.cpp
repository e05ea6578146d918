// The synthetic chest: nested tissues painted from the outside in (fat, muscle, lungs) and
// organs over them, each a signed distance function in mm with one voxel of partial volume.
#include <voxlens/ingest/Synth.h>

#include "SynthScene.h"

#include <vector>

namespace voxlens {

namespace {

using namespace synth;

constexpr double kCubeMm = 400.0;

class ChestScene {
 public:
  explicit ChestScene(int size) : voxelMm_(kCubeMm / size) {
    const Vec3d body(200, 200, 200);
    const double a = 160, b = 110, halfLength = 160;  // torso section and height
    auto add = [&](int label, float value, Vec3d lo, Vec3d hi, std::function<double(const Vec3d&)> solid) {
      layers_.push_back({label, value, lo, hi, solid, solid});
    };
    // Painted in this order: later layers cover earlier ones.
    const Vec3d bodyLo = body - Vec3d(a, halfLength, b), bodyHi = body + Vec3d(a, halfLength, b);
    add(kChestFat, -100, bodyLo, bodyHi, [=](const Vec3d& p) { return sdEllipticCylinder(p, body, a, b, halfLength); });
    add(kChestMuscle, 50, bodyLo, bodyHi,
        [=](const Vec3d& p) { return sdEllipticCylinder(p, body, a - 8, b - 8, halfLength - 8); });
    add(kChestLungs, -850, bodyLo, bodyHi,
        [=](const Vec3d& p) { return sdEllipticCylinder(p, body + Vec3d(0, 5, 0), a - 16, b - 16, 135); });
    const Vec3d heart(215, 190, 235);
    add(kChestHeart, 40, heart - Vec3d(50, 55, 45), heart + Vec3d(50, 55, 45),
        [=](const Vec3d& p) { return ((p - heart) / Vec3d(50, 55, 45)).length() * 45.0 - 45.0; });
    add(kChestSpine, 700, Vec3d(182, 40, 87), Vec3d(218, 360, 123),
        [=](const Vec3d& p) { return sdCylinder(p, 1, Vec3d(200, 200, 105), 18, 160); });
    // Ribs: hoops 16 mm tall through the muscle wall, 9 mm apart.
    for (int i = 0; i <= 10; ++i) {
      const double y = 70.0 + 25.0 * i;
      add(kChestRibs, 700, Vec3d(bodyLo.x(), y - 8, bodyLo.z()), Vec3d(bodyHi.x(), y + 8, bodyHi.z()),
          [=](const Vec3d& p) {
            const Vec3d level(body.x(), y, body.z());
            return std::max(sdEllipticCylinder(p, level, a - 8, b - 8, 8), -sdEllipticCylinder(p, level, a - 16, b - 16, 9));
          });
    }
    // The tumour: muscle density, in the right lung just behind the chest wall, behind a rib.
    add(kChestTumour, 45, kTumourCenter - Vec3d(kTumourRadius), kTumourCenter + Vec3d(kTumourRadius),
        [](const Vec3d& p) { return (p - kTumourCenter).length() - kTumourRadius; });
  }

  void sample(int i, int j, int k, float& value, std::int32_t& label) const {
    const Vec3d p = (Vec3d(i, j, k) + Vec3d(0.5)) * voxelMm_;
    value = kAir;
    label = 0;
    for (const Object& layer : layers_) {
      if (p.x() < layer.lo.x() - voxelMm_ || p.y() < layer.lo.y() - voxelMm_ || p.z() < layer.lo.z() - voxelMm_ ||
          p.x() > layer.hi.x() + voxelMm_ || p.y() > layer.hi.y() + voxelMm_ || p.z() > layer.hi.z() + voxelMm_)
        continue;
      const double coverage = std::clamp(0.5 - layer.solid(p) / voxelMm_, 0.0, 1.0);
      value = float(value + coverage * (layer.value - value));
      if (coverage >= 0.5) label = layer.label;
    }
    if (value > kAir) value += 12.0f * grain(i, j, k);
  }

  static inline const Vec3d kTumourCenter{135, 220, 250};
  static constexpr double kTumourRadius = 22;

 private:
  double voxelMm_;
  std::vector<Object> layers_;
};

}  // namespace

Volume synthChest(int size) {
  if (size < 32 || size > 1024) throw Error("synth chest --size " + std::to_string(size) + ": must be in 32..1024");
  VolumeInfo info;
  info.modality = "CT";
  info.units = "HU";
  info.source = "voxlens synth chest --size " + std::to_string(size);
  return voxelise(ChestScene(size), size, kCubeMm, info, -900.0f,
                  {{kChestFat, "skin and fat"}, {kChestMuscle, "muscle"}, {kChestLungs, "lungs"},
                   {kChestHeart, "heart"}, {kChestSpine, "spine"}, {kChestRibs, "ribs"}, {kChestTumour, "tumour"}});
}

}  // namespace voxlens
