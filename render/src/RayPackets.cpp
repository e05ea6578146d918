#include "RayPackets.h"

#include <algorithm>

namespace voxlens::render_internal {

bool RayPackets::start(int lane, int rayId) {
  const PacketRay& ray = rays_[lane];
  next_[lane] = 0;
  Lanes& l = state_;
  for (int a = 0; a < 3; ++a) {
    l.light[a][lane] = ray.light.light[a];
    l.halfway[a][lane] = ray.light.halfway[a];
    l.view[a][lane] = ray.light.view[a];
  }
  l.taken[lane] = -1;
  l.r[lane] = l.g[lane] = l.b[lane] = 0.0f;
  l.a[lane] = ray.startOpacity;
  l.depth[lane] = std::numeric_limits<float>::infinity();
  l.samples[lane] = 0;
  ray_[lane] = rayId;
  stoppedLanes_ &= ~(LaneBits(1) << lane);
  return resume(lane);
}

bool RayPackets::resume(int lane) {
  Lanes& l = state_;
  if (l.a[lane] >= settings_.earlyTermination || ((stoppedLanes_ >> lane) & 1u)) return false;
  const PacketRay& ray = rays_[lane];
  const double step = settings_.step;
  for (; next_[lane] < ray.count; ++next_[lane]) {
    const PacketRay::Stretch& s = ray.stretches[next_[lane]];
    const RayFrame& f = s.frame;
    auto [first, last] = latticeRange(f, ray.tStart, 1.0 / step, long(l.taken[lane]) + 1);
    // A stretch also ends at its first lattice point past tExit.
    while (last >= first && ray.tStart + double(last) * step > f.tExit + 1e-9) --last;
    if (last < first) continue;
    for (int a = 0; a < 3; ++a) {
      l.origin[a][lane] = f.origin[a];
      l.direction[a][lane] = f.direction[a];
      l.start[a][lane] = float(f.origin[a] + f.direction[a] * ray.tStart);
      l.heading[a][lane] = float(f.direction[a]);
      // Bounded, so that exits stay finite; axes along which the float heading does not move
      // have no exit (the kernel's mask).
      l.inverseHeading[a][lane] = float(std::clamp(f.inverseDirection[a], -1e30, 1e30));
    }
    l.tStart[lane] = ray.tStart;
    l.depthOffset[lane] = f.depthOffset;
    l.worldPerIndex[lane] = f.worldPerIndex;
    l.focusA[lane] = s.focusAlong.a;
    l.focusK0[lane] = s.focusAlong.k0;
    l.focusNearest[lane] = s.focusAlong.nearest;
    l.opacityFrom[lane] = s.focusAlong.opacityFrom;
    l.k[lane] = int(first);
    l.last[lane] = int(last);
    const LaneBits bit = LaneBits(1) << lane;
    sphereLanes_ = s.sphereMap ? sphereLanes_ | bit : sphereLanes_ & ~bit;
    focusLanes_ = s.focus ? focusLanes_ | bit : focusLanes_ & ~bit;
    ++next_[lane];
    return true;
  }
  return false;
}

Composite RayPackets::result(int lane) const {
  const Lanes& l = state_;
  Composite acc;
  acc.out = Rgba{l.r[lane], l.g[lane], l.b[lane], l.a[lane]};
  acc.depth = l.depth[lane];
  acc.samples = std::uint64_t(l.samples[lane]);
  acc.done = l.a[lane] >= settings_.earlyTermination || ((stoppedLanes_ >> lane) & 1u);
  return acc;
}

}  // namespace voxlens::render_internal
