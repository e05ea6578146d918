/// @file FrameTracer.h
/// @brief One frame's rays: the tiles they are traced in, the lens' bent rays and focus sphere,
/// and the stretches each ray is marched in, a SIMD vector of rays at a time (RayPackets).
#pragma once

#include "FocusEffects.h"
#include "Footprint.h"
#include "RayGeometry.h"
#include "RayPackets.h"
#include "Shading.h"
#include "SkipMap.h"
#include "TransferTable.h"

#include <voxlens/render/Raycaster.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <memory>
#include <optional>
#include <type_traits>

namespace voxlens::render_internal {

constexpr int kTile = 16;

/// The observer of rays that composite every sample (FrameTracer::traceRays).
struct NoSampleObserver {
  SampleUse operator()(int, const Vec3d&, double, float, float, float) const { return SampleUse::Composite; }
};

/// Whether a frame's view hides voxels as if cut away (SkipMap::exactFor).
inline bool viewCutsAway(const RenderSettings& settings) { return settings.view.mask && settings.view.cutAway; }

/// Renders every pixel over 16x16 screen tiles in parallel: each tile makes its own state once
/// (an accessor, a counter) and calls shadeTile(state, x0, y0, x1, y1) for its pixels
/// [x0, x1) x [y0, y1), so that neighbouring rays share warm caches.
template <typename MakeState, typename ShadeTile>
bool forEachTile(int width, int height, const std::atomic<bool>* cancel, const MakeState& makeState,
                 const ShadeTile& shadeTile) {
  const int tilesX = (width + kTile - 1) / kTile, tilesY = (height + kTile - 1) / kTile;
  std::atomic<bool> stopped{false};
  tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      stopped = true;
      return;
    }
    decltype(auto) state = makeState();  // a reference where makeState hands out one
    const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
    shadeTile(state, x0, y0, std::min(x0 + kTile, width), std::min(y0 + kTile, height));
  });
  return !stopped;
}

inline int scaled(int size, double scale) { return std::max(1, int(std::lround(size * scale))); }

/// The lens for one frame (Lens.h): the bent rays of its disc and its focus sphere.
class LensFrame {
 public:
  LensFrame(const LensParams& lens, const RayGenerator& rays, const Vec3d& eye, double pixelScale)
      : rays_(rays),
        eye_(eye),
        alpha_(lens.alpha),
        beta_(lens.beta),
        tMin_(lens.tMin),
        halfBlendPower_(lens.blendPower / 2.0),
        rotation_(lens.axisRotation) {
    planeCenter_ = rays.planePoint(lens.center.x() * pixelScale, lens.center.y() * pixelScale);
    const openvdb::Vec2d gap = lens.gap.value_or(lens.center) * pixelScale;
    const Vec3d planeGap = rays.planePoint(gap.x(), gap.y());
    axis_ = planeGap.unitSafe();
    radius_ = lens.radius * pixelScale * rays.planeUnitsPerPixel();
    focusCenter = eye + axis_ * tMin_;
    focusRadius = tMin_ * radius_ / planeGap.length();  // the lens radius carried to depth t_min
  }

  const Vec3d& axis() const { return axis_; }

  /// Whether the lens bends the ray of pixel (px, py): whether it lies inside the disc.
  bool bends(double px, double py) const { return discOffset(px, py).lengthSqr() < 1.0; }

  RayPath path(const Ray& straight, double px, double py) const {
    const Vec3d w = discOffset(px, py);
    const double s2 = w.lengthSqr();
    if (s2 >= 1.0) return RayPath::straight(straight);
    const double g = std::pow(s2, halfBlendPower_);  // s^k, the border blend
    const Vec3d& d = straight.direction;
    const Vec3d gathered = axis_ * (1.0 - alpha_) + d * alpha_;
    const Vec3d before = gathered * (1.0 - g) + d * g;
    const Vec3d fan = rotation_.rotateVector(gathered + w * beta_);
    const Vec3d after = fan * (1.0 - g) + d * g;
    RayPath path;
    path.count = 2;
    path.pieces[0] = {eye_, before, 0.0, tMin_};
    path.pieces[1] = {eye_ + before * tMin_, after, tMin_, std::numeric_limits<double>::infinity()};
    return path;
  }

  Vec3d focusCenter;
  double focusRadius = 0.0;

 private:
  /// Pixel (px, py) on the image plane, from the disc's centre, of unit length at the rim.
  Vec3d discOffset(double px, double py) const { return (rays_.planePoint(px, py) - planeCenter_) / radius_; }

  const RayGenerator& rays_;
  Vec3d eye_, planeCenter_, axis_;
  double radius_ = 0.0;  // on the image plane at unit distance
  double alpha_, beta_, tMin_, halfBlendPower_;
  openvdb::math::Quatd rotation_;
};

/// Mean and standard deviation of the values at 150 random points (fixed seed) of the half of a
/// world sphere that lies beyond its centre along `axis`, over the points visible under
/// `visibility`; none when no point is visible.
std::optional<std::pair<float, float>> focusStatistics(const openvdb::FloatGrid& grid, const TransferTable& visibility,
                                                       const Vec3d& center, double radius, const Vec3d& axis,
                                                       float valueSpan);

/// Everything one frame's rays share, and the tracing of its rays in packets (RayPackets): each
/// ray's pieces (bent inside the lens), under the focus effects where they meet the lens' focus
/// sphere, whose part beyond t_min is marched over a skip map of its own when local opacity can
/// make cells the frame's map rules out visible.
class FrameTracer {
 public:
  const int width, height;  // of the image, after the resolution scale

  /// @throw Error for a layer behind of another size than the frame, a lens with a layer behind
  /// or an orthographic camera, or a bad lens (validateLens).
  FrameTracer(const VolumeBlocks& impl, const TransferFunction& tf, const Camera& camera, const RenderSettings& settings);

  std::uint64_t blocksLeftOut() const { return blocksLeftOut_; }

  /// Whether no ray can see anything (nothing visible, no focus sphere to make it so).
  bool blank() const { return impl_.skip.skipAll && !(focus_ && focus_->opacity) && !settings_.behind; }

  /// Where a ray goes: through (px, py) in the frame's pixels (after the resolution scale), with
  /// the offset of its first sample (jitter, in steps).
  struct RayAt {
    double px, py, jitter;
  };

  /// Traces rays 0 .. count - 1, ray i through rayAt(i), handing each composite to write(i, acc);
  /// observe(i, p, depth, value, alpha, weight) sees each visible sample of ray i (index position
  /// p) and says what to do with it. The rays, in order, go to the packet's lanes each time the
  /// packet has ended all of its rays.
  template <typename RayAtOf, typename Observer, typename Write>
  void traceRays(int count, const RayAtOf& rayAt, Observer& observe, const Write& write) const {
    std::unique_ptr<RayPackets>& packets = packets_.local();  // a thread's, for its tiles
    if (!packets)
      packets = std::make_unique<RayPackets>(impl_, maps_, table_, specularPower_, settings_, toWorld_,
                                             focus_ ? &*focus_ : nullptr, views_.get());
    PacketObserver hook{[](void* context, int ray, const Vec3d& p, double depth, float value, float alpha, float weight) {
                          return (*static_cast<Observer*>(context))(ray, p, depth, value, alpha, weight);
                        },
                        &observe};
    packets->observe(std::is_same_v<Observer, NoSampleObserver> ? nullptr : &hook);
    int next = 0;  // the next ray
    // Starts the next ray that has a lattice point in a lane, writing those before it; false
    // when none is left.
    const auto refill = [&](int lane) {
      for (; next < count; ++next) {
        const RayAt r = rayAt(next);
        if (mayMeetVolume(r.px, r.py) && packetRay(r.px, r.py, r.jitter, packets->ray(lane)) && packets->start(lane, next)) {
          ++next;
          return true;
        }
        write(next, overLayer(unstarted(r.px, r.py), r.px, r.py));
      }
      return false;
    };
    LaneBits live = 0;
    for (int lane = 0; lane < packets->lanes(); ++lane)
      if (refill(lane)) live |= (LaneBits(1) << lane);
    while (live) {
      const LaneBits ended = packets->march(live);
      for (int lane = 0; lane < packets->lanes(); ++lane) {
        if (!((ended >> lane) & 1u) || packets->resume(lane)) continue;
        const int ray = packets->rayOf(lane);
        const RayAt r = rayAt(ray);
        write(ray, overLayer(packets->result(lane), r.px, r.py));
        if (!refill(lane)) live &= ~(LaneBits(1) << lane);
      }
    }
    packets->observe(nullptr);
  }

 private:
  /// The ray through (px, py) as a PacketRay; false when it has no stretch to march.
  bool packetRay(double px, double py, double jitter, PacketRay& packet) const;

  /// False where the ray cannot meet a cell that can be visible: a straight ray (not in the
  /// lens' disc) outside the box's outline on the image (the bounds of its corners, with a pixel
  /// to spare) or outside the footprint of the blocks that can be visible, so that such pixels
  /// cost no ray.
  bool mayMeetVolume(double px, double py) const {
    const openvdb::Vec3d at(px, py, 0.0);
    if (discOnImage_.isInside(at) && lens_->bends(px, py)) return true;
    return boxOnImage_.isInside(at) && (!footprint_ || footprint_->covers(px, py));
  }
  /// The image rectangle (z = 0) of mayMeetVolume: everything when a corner of the box lies
  /// behind the eye.
  openvdb::BBoxd outlineOnImage(const Camera& camera) const;

  /// The depth of the layer behind the volume at a pixel (infinite where it shows nothing).
  float surfaceDepthAt(double px, double py) const {
    const bool onLayer = settings_.behind && px >= 0.0 && py >= 0.0 && px < width && py < height;
    return onLayer ? settings_.behind->depth[size_t(py) * size_t(width) + size_t(px)] : std::numeric_limits<float>::infinity();
  }
  /// The opacity a ray starts with (RenderSettings::startOpacity), 0 without.
  float startOpacityAt(double px, double py) const {
    return settings_.startOpacity ? (*settings_.startOpacity)[size_t(py) * size_t(width) + size_t(px)] : 0.0f;
  }
  /// The composite of a ray that takes no sample: its start opacity, ended if that ends it.
  Composite unstarted(double px, double py) const {
    Composite acc;
    acc.out.a = startOpacityAt(px, py);
    acc.done = acc.out.a >= settings_.earlyTermination;
    return acc;
  }
  /// A ray's composite over the layer behind the volume, where the ray did not end before it.
  Composite overLayer(Composite acc, double px, double py) const {
    const float surfaceDepth = surfaceDepthAt(px, py);
    if (acc.done || !std::isfinite(surfaceDepth)) return acc;
    const Rgba& surface = settings_.behind->pixels[size_t(py) * size_t(width) + size_t(px)];
    const float w = 1.0f - acc.out.a;
    acc.out = Rgba{acc.out.r + w * surface.r, acc.out.g + w * surface.g, acc.out.b + w * surface.b, acc.out.a + w * surface.a};
    if (std::isinf(acc.depth)) acc.depth = surfaceDepth;
    return acc;
  }

  /// Where the frame's line crosses the focus sphere (world space), within the frame.
  bool focusInterval(const RayFrame& f, double& b0, double& b1) const;

  /// Calls visit(inSphereMap, f, t0, t1, inFocus) for the stretches of a ray, in order: each
  /// piece, ended at a layer behind the volume (surfaceDepth), and split where the sphere's own
  /// skip map takes over. A stretch [t0, t1] of frame f is marched with the sphere's skip map
  /// or the frame's, and with or without the focus effects. Sets tStart, where the lattice
  /// starts: where the ray enters, plus its jitter.
  template <typename Visit>
  void forEachStretch(const IndexPath& path, float surfaceDepth, double jitter, double& tStart, const Visit& visit) const {
    tStart = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < path.count; ++i) {
      RayFrame f = path.frames[i];
      if (std::isfinite(surfaceDepth)) f.tExit = std::min(f.tExit, (double(surfaceDepth) - f.depthOffset) / f.worldPerIndex);
      if (f.tExit < f.tEnter) continue;
      if (std::isnan(tStart)) tStart = f.tEnter + jitter * settings_.step;
      if (settings_.brick) keepBrickLattice(f, tStart, settings_.step, *settings_.brick);
      if (f.tExit < f.tEnter) continue;
      double b0, b1;
      if (focus_ && focusInterval(f, b0, b1)) {
        // The focus effects cover the whole piece (samples outside the sphere take none), so
        // that its rays end their stretches with their neighbours. Local opacity acts from
        // t_min on; where it can lift cells the skip masks rule out, that part of the sphere is
        // marched with the sphere's own skip map.
        const double opacityFrom = focusLifts_ ? (focus_->opacityFrom - f.depthOffset) / f.worldPerIndex : b1;
        if (opacityFrom < b1) {
          visit(false, f, f.tEnter, std::max(b0, opacityFrom), true);
          visit(true, f, std::max(b0, opacityFrom), b1, true);
          visit(false, f, b1, f.tExit, true);
        } else {
          visit(false, f, f.tEnter, f.tExit, true);
        }
      } else {
        visit(false, f, f.tEnter, f.tExit, false);
      }
    }
  }

  /// The part [t0, t1] of frame f that a march over `map` covers: nothing outside its field's box
  /// (the every-cell map: nothing outside the volume's, where the background may be visible);
  /// empty (tExit < tEnter) when it covers none.
  static RayFrame stretch(const RayFrame& f, double t0, double t1, const SkipMap& map, bool everyCell) {
    RayFrame piece = f;
    piece.tEnter = std::max(f.tEnter, t0);
    piece.tExit = std::min(f.tExit, t1);
    if (map.skipAll) piece.tExit = -std::numeric_limits<double>::infinity();
    if (piece.tExit >= piece.tEnter && !everyCell)
      clipToBox(piece, map.field.voxelLo(), map.field.voxelHi(), piece.tEnter, piece.tExit);
    return piece;
  }

  /// The candidate blocks the focus sphere can sample: those meeting its index-space bounds.
  openvdb::CoordBBox focusBlocks() const;

  const VolumeBlocks& impl_;
  const RenderSettings& settings_;
  const RayGenerator rays_;
  const IndexMap indexMap_;
  const openvdb::Mat3s toWorld_;
  const TransferTable table_;
  const SpecularPower specularPower_;
  std::uint64_t blocksLeftOut_ = 0;  // blocks of the main skip map found empty before this frame
  std::optional<LensFrame> lens_;
  std::optional<FocusEffects> focus_;
  bool focusLifts_ = false;  // the opacity pulse lifts values the transfer function hides
  openvdb::BBoxd boxOnImage_;   // mayMeetVolume
  /// mayMeetVolume's footprint of the frame's skip map, and of the focus sphere's where it lifts
  /// values the transfer function hides; none where skipping is not exact.
  std::optional<Footprint> footprint_;
  openvdb::BBoxd discOnImage_;  // the square about the lens' disc, empty without a lens
  std::shared_ptr<SkipMap> focusSkip_;
  /// The skip maps the rays are marched over: the frame's (its transfer function's, or the
  /// every-cell map where skipping is off or would not be exact) and the focus sphere's.
  PacketMaps maps_;
  std::unique_ptr<ViewMasks> views_;  // with a view or grey mask
  mutable tbb::enumerable_thread_specific<std::unique_ptr<RayPackets>> packets_;
};

}  // namespace voxlens::render_internal
