/// @file RayPackets.h
/// @brief Rays marched a vector at a time: the state of the packet kernel's lanes and the
/// kernel's entry point, compiled for every SIMD target (RayKernel.cpp) and chosen at run time.
#pragma once

#include "FocusEffects.h"
#include "RayGeometry.h"
#include "Shading.h"
#include "SkipMap.h"
#include "TransferTable.h"
#include "ViewMasks.h"

#include <voxlens/render/Raycaster.h>

#include <cstdint>

namespace voxlens::render_internal {

/// What a ray has composited.
struct Composite {
  Rgba out;
  float depth = std::numeric_limits<float>::infinity();
  bool done = false;  // opaque (early termination), or stopped by an observer
  std::uint64_t samples = 0;
};

/// The skip maps a frame's rays are marched over. Lanes over the every-cell map
/// (VolumeBlocks::everyCellMap) sample the background where no block is.
struct PacketMaps {
  const SkipMap* frame = nullptr;
  const SkipMap* sphere = nullptr;  // the focus sphere's, past t_min where local opacity lifts values
  bool frameEveryCell = false, sphereEveryCell = false;
};

/// A ray as the packet kernel marches it: the stretches of FrameTracer::forEachStretch() that
/// it marches, clipped to their skip maps' boxes, with one lattice from tStart over all of them.
struct PacketRay {
  struct Stretch {
    RayFrame frame;
    bool sphereMap = false;    // marched with the focus sphere's skip map, not the frame's
    bool focus = false;        // the lens' focus effects act on it
    FocusEffects::Along focusAlong;  // with `focus`
  };
  static constexpr int kMostStretches = 8;  // two pieces, each split into four by the sphere
  Stretch stretches[kMostStretches];
  int count = 0;
  double tStart = 0.0;
  float startOpacity = 0.0f;  // RenderSettings::startOpacity at its pixel
  ShadingFrame light;
};

/// Lane masks: bit i is lane i.
using LaneBits = std::uint32_t;

/// Sees each visible sample of the rays a packet marches (picking, brushes, selection shares):
/// the ray's id, the index position, depth, value, opacity and the weight it would add; says
/// what to do with the sample (Raycaster::SampleVisitor).
struct PacketObserver {
  SampleUse (*visit)(void* context, int ray, const Vec3d& p, double depth, float value, float alpha, float weight);
  void* context;
};

/// Rays marched one per lane of the processor's vectors (16 floats with AVX-512, 8 with AVX2, 4
/// with SSE4 or the portable baseline), kVectors vectors a packet. Each iteration takes one
/// lattice point of every live lane: the lanes whose cell is visible sample, shade and composite
/// it, the others leap out of their empty region, all under masks. One ray's march is a chain of
/// dependent, unpredictable steps that leaves the processor mostly idle; here each load is a
/// gather over the lanes, and the vectors' chains are independent, so the processor overlaps
/// them (two vectors against one: 3 to 18% faster frames on every target here; three were no
/// faster on AVX2). A march returns once every lane has ended; then each lane takes its ray's
/// next stretch, or the tile's next ray, so that neighbouring rays march in step.
///
/// Each lane computes its ray's positions and leaps in double precision and its samples and
/// shading in single, in the same order on every target, and the kernel is compiled without
/// floating-point contraction: a ray composites the same bits in a vector of 16 as alone on the
/// one-lane target.
class RayPackets {
 public:
  static constexpr int kVectors = 2;
  static constexpr int kMostVectorLanes = 16;
  static constexpr int kMostLanes = kVectors * kMostVectorLanes;

  /// `views`: the frame's view and grey mask (settings.view.mask or settings.grey), or none.
  RayPackets(const VolumeBlocks& blocks, const PacketMaps& maps, const TransferTable& table, const SpecularPower& power,
             const RenderSettings& settings, const openvdb::Mat3s& gradientToWorld, const FocusEffects* focus,
             const ViewMasks* views)
      : blocks_(blocks), maps_(maps), table_(table), power_(power), settings_(settings), toWorld_(gradientToWorld),
        focus_(focus), views_(views), lanes_(laneCount()) {}

  /// The lanes of a packet, and of one vector, on the SIMD target in use (SimdTarget.h).
  static int laneCount();
  static int vectorLanes();
  int lanes() const { return lanes_; }

  /// Where a free lane's next ray is made (kept, so that rays need no fresh memory).
  PacketRay& ray(int lane) { return rays_[lane]; }
  /// Starts the ray made in a free lane at its first stretch with a lattice point; false if it
  /// has none (the lane stays free). `ray` is what result() and the observer call it.
  bool start(int lane, int ray);
  /// The observer of the rays marched from now on (none: every sample is composited).
  void observe(const PacketObserver* observer) { observer_ = observer; }
  /// Moves a lane whose stretch ended to its ray's next stretch with a lattice point; false
  /// when the ray is done (opaque, stopped by the observer, or out of stretches).
  bool resume(int lane);
  /// What the ray in a lane composited.
  Composite result(int lane) const;
  int rayOf(int lane) const { return ray_[lane]; }

  /// Marches the `live` lanes until all of their stretches end; returns them. Lanes that end
  /// first wait idle: refilling them while the others march costs more than their idle steps
  /// (measured on AVX2, 1280x720: the CT phantom 49 ms against 59 when half of the lanes were
  /// refilled, the bag 512^3 105 against 129).
  LaneBits march(LaneBits live);

  /// The lanes' state, a vector per quantity (the first lanes() entries of each).
  struct alignas(64) Lanes {
    double origin[3][kMostLanes], direction[3][kMostLanes];  // the stretch's RayFrame
    /// The march's own ray, in floats: lattice point k at start + heading * (k * step), start
    /// the stretch's point at tStart; 1 / heading bounded, so that exits stay finite.
    float start[3][kMostLanes], heading[3][kMostLanes], inverseHeading[3][kMostLanes];
    double tStart[kMostLanes], depthOffset[kMostLanes], worldPerIndex[kMostLanes];
    float focusA[kMostLanes], focusK0[kMostLanes], focusNearest[kMostLanes];  // FocusEffects::Along
    int opacityFrom[kMostLanes];
    float light[3][kMostLanes], halfway[3][kMostLanes], view[3][kMostLanes];  // ShadingFrame
    int k[kMostLanes], last[kMostLanes];  // the lattice point to take, and the stretch's last one
    int taken[kMostLanes];                // the last lattice point taken: the next stretch resumes after it
    float r[kMostLanes], g[kMostLanes], b[kMostLanes], a[kMostLanes], depth[kMostLanes];
    int samples[kMostLanes];
  };

  // What the kernel reads (RayKernel.cpp).
  const VolumeBlocks& blocks_;
  const PacketMaps maps_;
  const TransferTable& table_;
  const SpecularPower& power_;
  const RenderSettings& settings_;
  const openvdb::Mat3s toWorld_;
  const FocusEffects* focus_;
  const ViewMasks* views_;
  const int lanes_;
  Lanes state_;
  LaneBits sphereLanes_ = 0, focusLanes_ = 0;  // lanes whose stretch has the sphere's map, its effects
  const PacketObserver* observer_ = nullptr;
  LaneBits stoppedLanes_ = 0;  // lanes whose ray the observer stopped

  /// Makes the masks of the blocks that lanes `unmade` entered before any ray had used them.
  void makeBlocks(const SkipMap& map, const int* slots, LaneBits unmade) const {
    for (int lane = 0; lane < lanes_; ++lane)
      if ((unmade >> lane) & 1u) blocks_.visibleBlock(map, slots[lane]);
  }

 private:
  PacketRay rays_[kMostLanes];
  int next_[kMostLanes] = {};  // each lane's next stretch
  int ray_[kMostLanes] = {};
};

}  // namespace voxlens::render_internal
