#include "Footprint.h"

#include <algorithm>
#include <cmath>

namespace voxlens::render_internal {

namespace {

/// Camera coordinates (right, up, forward) of index-space points, affine in the index: those of
/// the origin plus those of each index axis' unit step.
struct IndexToCamera {
  Vec3d origin, axis[3];

  IndexToCamera(const openvdb::math::Transform& transform, const Camera& camera) {
    const Vec3d eye = camera.eye(), right = camera.right(), up = camera.up(), forward = camera.forward();
    const auto toCamera = [&](const Vec3d& world) { return Vec3d(world.dot(right), world.dot(up), world.dot(forward)); };
    const Vec3d zero = transform.indexToWorld(Vec3d(0.0));
    origin = toCamera(zero - eye);
    for (int a = 0; a < 3; ++a) {
      Vec3d unit(0.0);
      unit[a] = 1.0;
      axis[a] = toCamera(transform.indexToWorld(unit) - zero);
    }
  }
  Vec3d operator()(const Vec3d& index) const { return origin + axis[0] * index.x() + axis[1] * index.y() + axis[2] * index.z(); }
};

/// The tile a pixel position lies in, -1 or `count` past the image's edges.
int tileOf(double position, int count) {
  return int(std::clamp(std::floor(position / Footprint::kTile), -1.0, double(count)));
}

}  // namespace

Footprint::Footprint(const Camera& camera, int width, int height)
    : camera_(camera), width_(width), height_(height), tilesX_((width + kTile - 1) / kTile),
      tilesY_((height + kTile - 1) / kTile), tiles_(size_t(tilesX_) * size_t(tilesY_), 0) {}

void Footprint::cover(const VolumeBlocks& blocks, const SkipMap& map) {
  if (everywhere_) return;
  const Camera& camera = camera_;
  const int width = width_, height = height_;
  const IndexToCamera toCamera(blocks.grid->transform(), camera);
  // Camera::project, from camera coordinates.
  const double aspect = double(width) / double(height);
  const double halfY = camera.orthographic ? camera.orthoHeight / 2.0 : std::tan(camera.fovYDegrees * M_PI / 360.0);
  const double scaleX = 0.5 * width / (halfY * aspect), scaleY = 0.5 * height / halfY;
  const Vec3d side[3] = {toCamera.axis[0] * kBlock, toCamera.axis[1] * kBlock, toCamera.axis[2] * kBlock};
  for (std::size_t slot = 0; slot < map.slots; ++slot) {
    const VisibleBlock& block = map.visibleBlocks[slot];
    if (block.state.load(std::memory_order_acquire) == 2 && block.empty()) continue;
    const Vec3d corner0 = toCamera(blocks.candidates[size_t(block.candidate)].first.asVec3d());
    double xLo = INFINITY, xHi = -INFINITY, yLo = INFINITY, yHi = -INFINITY;
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3d p = corner0 + ((corner & 1) ? side[0] : Vec3d(0.0)) + ((corner & 2) ? side[1] : Vec3d(0.0)) +
                      ((corner & 4) ? side[2] : Vec3d(0.0));
      if (!camera.orthographic && p.z() <= 0.0) {
        everywhere_ = true;
        return;
      }
      const double depth = camera.orthographic ? 1.0 : p.z();
      const double x = 0.5 * width + p.x() / depth * scaleX, y = 0.5 * height - p.y() / depth * scaleY;
      xLo = std::min(xLo, x), xHi = std::max(xHi, x), yLo = std::min(yLo, y), yHi = std::max(yHi, y);
    }
    // A pixel to spare, as the volume's outline on the image has.
    const int tx0 = std::max(tileOf(xLo - 1.0, tilesX_), 0), tx1 = std::min(tileOf(xHi + 1.0, tilesX_), tilesX_ - 1);
    const int ty0 = std::max(tileOf(yLo - 1.0, tilesY_), 0), ty1 = std::min(tileOf(yHi + 1.0, tilesY_), tilesY_ - 1);
    if (tx0 > tx1 || ty0 > ty1) continue;  // off the image
    for (int ty = ty0; ty <= ty1; ++ty)
      std::fill(tiles_.begin() + std::ptrdiff_t(ty) * tilesX_ + tx0, tiles_.begin() + std::ptrdiff_t(ty) * tilesX_ + tx1 + 1, 1);
  }
}

}  // namespace voxlens::render_internal
