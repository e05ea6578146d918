// The lens' automatic parameters (Lens.h, autoLens): the target found along the double-clicked
// ray, the gap to slip through in front of it, the fan that covers it, and the look fitted to it.
#include <voxlens/render/Lens.h>

#include <voxlens/render/Raycaster.h>

#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec2d;
using openvdb::Vec3d;

namespace {

/// The border blend's power autoLens gives: the fan's reach peaks at 0.76 of the lens radius,
/// leaving the outer quarter of the disc to the pushed-away occluders (Lens.h).
constexpr double kAutoBlendPower = 8.0;

/// A visible sample of a ray, whatever lies in front of it.
struct ProfileSample {
  Vec3d world;
  double depth;
  float value, alpha;
};

/// Every visible sample of the plain ray through `pixel`, front to back, none composited: the
/// whole ray, also past where its pixel would have ended it.
std::vector<ProfileSample> profileAlong(const Raycaster& raycaster, const Camera& camera, const RenderSettings& plain,
                                        const Vec2d& pixel) {
  std::vector<ProfileSample> profile;
  raycaster.traceRays(camera, plain, {pixel}, [&](std::size_t, const RaySample& s, const Coord&) {
    profile.push_back({s.world, s.depth, s.value, s.alpha});
    return SampleUse::Pass;
  });
  return profile;
}

/// A stretch [begin, end) of a profile whose values belong together.
struct Segment {
  std::size_t begin, end;
};

/// Sum of squared deviations from the mean of values [begin, end), from prefix sums.
double squaredDeviations(const std::vector<double>& sum, const std::vector<double>& squares, std::size_t begin,
                         std::size_t end) {
  const double n = double(end - begin), s = sum[end] - sum[begin];
  return std::max(0.0, squares[end] - squares[begin] - s * s / n);
}

/// Where the profile's structure changes: it is cut where consecutive samples lie further apart
/// than `contiguous` (clear space between), and each stretch once more where its values change
/// level: into the two or three parts (a step, or a bump or dip between two) that leave least
/// squared deviation from the parts' means, when that removes at least half of it and each part
/// keeps `shortest` samples.
std::vector<Segment> segmentsOf(const std::vector<ProfileSample>& profile, double contiguous, std::size_t shortest) {
  std::vector<double> sum{0.0}, squares{0.0};
  for (const ProfileSample& s : profile) {
    sum.push_back(sum.back() + s.value);
    squares.push_back(squares.back() + double(s.value) * s.value);
  }
  const auto deviations = [&](std::size_t begin, std::size_t end) { return squaredDeviations(sum, squares, begin, end); };
  std::vector<Segment> segments;
  for (std::size_t begin = 0; begin < profile.size();) {
    std::size_t end = begin + 1;
    while (end < profile.size() && profile[end].depth - profile[end - 1].depth <= contiguous) ++end;
    // Cuts at i and j (j == end: a step at i alone).
    const double whole = deviations(begin, end);
    double best = 0.5 * whole;
    std::size_t cutI = 0, cutJ = 0;
    for (std::size_t i = begin + shortest; i + shortest <= end; ++i) {
      const double front = deviations(begin, i);
      if (front + deviations(i, end) < best) best = front + deviations(i, end), cutI = i, cutJ = end;
      for (std::size_t j = i + shortest; j + shortest <= end; ++j) {
        const double parts = front + deviations(i, j) + deviations(j, end);
        if (parts < best) best = parts, cutI = i, cutJ = j;
      }
    }
    if (cutI == 0) {
      segments.push_back({begin, end});
    } else {
      segments.push_back({begin, cutI});
      segments.push_back({cutI, cutJ});
      if (cutJ < end) segments.push_back({cutJ, end});
    }
    begin = end;
  }
  return segments;
}

/// Opacity of a segment seen alone.
double ownOpacity(const std::vector<ProfileSample>& profile, const Segment& segment) {
  double transmittance = 1.0;
  for (std::size_t i = segment.begin; i < segment.end; ++i) transmittance *= 1.0 - profile[i].alpha;
  return 1.0 - transmittance;
}

/// The segment the user glimpses a hidden target in: the one that would add most to the pixel
/// if the nearest segment that hides anything (opacity 0.02 or more alone) were clear. A ray
/// that meets one such segment sees it plainly.
Segment targetOf(const std::vector<ProfileSample>& profile, const std::vector<Segment>& segments) {
  std::size_t hider = 0;
  while (hider + 1 < segments.size() && ownOpacity(profile, segments[hider]) < 0.02) ++hider;
  if (hider + 1 == segments.size()) return segments[hider];
  double transmittance = 1.0, bestWeight = -1.0;
  Segment target = segments[hider + 1];
  for (std::size_t k = hider + 1; k < segments.size(); ++k) {
    const double own = ownOpacity(profile, segments[k]);
    if (transmittance * own > bestWeight) bestWeight = transmittance * own, target = segments[k];
    transmittance *= 1.0 - own;
  }
  return target;
}

/// Opacity that the transfer function gives a straight world segment, marched every `step`
/// shortest voxel edges (the raycaster's step correction).
double opacityAlong(const openvdb::FloatGrid& grid, const TransferFunction& tf, const Vec3d& from, const Vec3d& to,
                    double step) {
  const openvdb::FloatGrid::ConstAccessor accessor = grid.getConstAccessor();
  openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler> sampler(accessor,
                                                                                                     grid.transform());
  const Vec3d voxel = grid.voxelSize();
  const double spacing = step * std::min({voxel.x(), voxel.y(), voxel.z()});
  const int samples = int(std::ceil((to - from).length() / spacing));
  double transmittance = 1.0;
  for (int k = 0; k < samples && transmittance > 1e-3; ++k) {
    const float a = tf.opacity(sampler.wsSample(from + (to - from) * ((k + 0.5) / samples)));
    if (a > 0.0f) transmittance *= std::pow(1.0 - double(a), step);
  }
  return 1.0 - transmittance;
}

/// The rotation that turns unit vector a onto unit vector b (about a x b).
openvdb::math::Quatd turning(const Vec3d& a, const Vec3d& b) {
  const Vec3d axis = a.cross(b);
  const double angle = std::atan2(axis.length(), a.dot(b));
  if (axis.length() < 1e-12) return openvdb::math::Quatd::identity();
  return openvdb::math::Quatd(axis.unitSafe(), angle);
}

/// Pixels on rings about a centre, out to a radius (ring k of kCount at k / kCount of it, 8k
/// pixels each), the centre first; those off the image are left out.
struct Rings {
  static constexpr int kCount = 8;
  std::vector<Vec2d> pixels;
  std::vector<int> ringOf;
};

Rings ringsAbout(const Vec2d& center, double radius, int width, int height) {
  Rings rings{{center}, {0}};
  for (int ring = 1; ring <= Rings::kCount; ++ring)
    for (int k = 0; k < 8 * ring; ++k) {
      const double angle = 2.0 * M_PI * k / (8 * ring);
      const Vec2d at = center + Vec2d(std::cos(angle), std::sin(angle)) * (radius * ring / Rings::kCount);
      if (at.x() < 0.0 || at.x() > width || at.y() < 0.0 || at.y() > height) continue;
      rings.pixels.push_back(at);
      rings.ringOf.push_back(ring);
    }
  return rings;
}

/// The largest fraction of the lens radius (in 16ths, at least a quarter) out to which the
/// lens' gathered rays (no fan, no local effects; 8 directions per radius) reach t_min about as
/// clear as its axis: with at most 30% of the axis' transmittance more opacity on the way.
double clearReach(const Raycaster& raycaster, const Camera& camera, const RenderSettings& plain, const LensParams& lens,
                  double axisOpacity) {
  LensParams gathered = lens;
  gathered.beta = 0.0;
  gathered.localLighting = gathered.localOpacity = false;
  RenderSettings probing = plain;
  probing.lens = gathered;
  std::vector<Vec2d> rim;
  for (int k = 1; k <= 16; ++k)
    for (int direction = 0; direction < 8; ++direction) {
      const double angle = direction * M_PI / 4.0;
      rim.push_back(lens.center + Vec2d(std::cos(angle), std::sin(angle)) * (k / 16.0 * lens.radius * 0.999));
    }
  std::vector<double> rimClear(rim.size(), 1.0);
  raycaster.traceRays(camera, probing, rim, [&](std::size_t ray, const RaySample& s, const Coord&) {
    if (s.depth >= lens.tMin) return SampleUse::Stop;
    rimClear[ray] *= 1.0 - double(s.alpha);
    return SampleUse::Pass;
  });
  double clear = 0.25;
  for (int k = 1; k <= 16; ++k) {
    double blocked = 0.0;
    for (int direction = 0; direction < 8; ++direction) blocked += (1.0 - rimClear[std::size_t(k - 1) * 8 + direction]) / 8.0;
    if (blocked > axisOpacity + 0.3 * (1.0 - axisOpacity)) break;
    clear = std::max(clear, k / 16.0);
  }
  return clear;
}

/// Over a 16 x 16 grid of the lens' disc, the mean share of each ray's opacity that the samples
/// `counts` takes give.
template <typename Counts>
double shareInDisc(const Raycaster& raycaster, const Camera& camera, const RenderSettings& plain, const LensParams& lens,
                   const Counts& counts) {
  std::vector<Vec2d> disc;
  for (int j = 0; j < 16; ++j)
    for (int i = 0; i < 16; ++i) {
      const Vec2d at = lens.center + Vec2d(i - 7.5, j - 7.5) * (lens.radius / 8.0);
      if ((at - lens.center).length() <= lens.radius && at.x() >= 0.0 && at.x() <= plain.width && at.y() >= 0.0 &&
          at.y() <= plain.height)
        disc.push_back(at);
    }
  std::vector<double> counted(disc.size(), 0.0), opacity(disc.size(), 0.0);
  RenderSettings lensed = plain;
  lensed.lens = lens;
  raycaster.traceRays(camera, lensed, disc, [&](std::size_t ray, const RaySample& s, const Coord&) {
    opacity[ray] += s.weight;
    if (counts(s)) counted[ray] += s.weight;
    return SampleUse::Composite;
  });
  double shares = 0.0;
  for (std::size_t k = 0; k < disc.size(); ++k) shares += opacity[k] > 0.0 ? counted[k] / opacity[k] : 0.0;
  return disc.empty() ? 0.0 : shares / double(disc.size());
}

}  // namespace

AutoLens autoLens(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                  const openvdb::Vec2d& center, const LensParams& base) {
  AutoLens choice;
  LensParams& lens = choice.lens;
  lens = base;
  lens.center = center;
  lens.gap.reset();
  lens.openness = 1.0;
  validateLens(lens, settings.width, settings.height);
  if (camera.orthographic) throw Error("the lens needs a perspective camera");
  RenderSettings plain = settings;
  plain.lens.reset();
  plain.resolutionScale = 1.0;
  const std::vector<ProfileSample> profile = profileAlong(raycaster, camera, plain, center);
  if (profile.empty()) {
    std::ostringstream out;
    out << "lens --auto: the ray through (" << center.x() << ", " << center.y()
        << ") meets nothing visible; put the lens on a target you can glimpse";
    throw Error(out.str());
  }
  // The target: where the values along the ray change, the part behind what hides it.
  const openvdb::FloatGrid& grid = raycaster.grid();
  const Vec3d voxel = grid.voxelSize();
  const double voxelSize = (voxel.x() + voxel.y() + voxel.z()) / 3.0;
  const double sampleSpacing = settings.step * std::min({voxel.x(), voxel.y(), voxel.z()});
  const std::size_t shortest = std::max<std::size_t>(2, std::size_t(std::lround(2.0 * voxelSize / sampleSpacing)));
  const Segment target =
      targetOf(profile, segmentsOf(profile, 2.0 * settings.step * std::max({voxel.x(), voxel.y(), voxel.z()}), shortest));
  const ProfileSample &front = profile[target.begin], &back = profile[target.end - 1];
  const ProfileSample& middle = profile[(target.begin + target.end) / 2];
  choice.targetFrom = front.depth;
  choice.targetTo = back.depth;
  double sum = 0.0, squares = 0.0;
  for (std::size_t i = target.begin; i < target.end; ++i) sum += profile[i].value, squares += double(profile[i].value) * profile[i].value;
  const double count = double(target.end - target.begin), mean = sum / count;
  const auto [lowest, highest] =
      std::minmax_element(profile.begin(), profile.end(), [](const auto& a, const auto& b) { return a.value < b.value; });
  const double span = std::max(1e-6, double(highest->value) - double(lowest->value));
  double sigma = std::max(std::sqrt(std::max(0.0, squares / count - mean * mean)), 0.02 * span);
  // The pulse lifts only values the transfer function shows (its 3 sigma, where local opacity
  // cuts it off, a little inside them): the hidden ones about them are empty space (air, a
  // density's faint tails), which it would fill with fog, and which the focus sphere would then
  // have to march.
  const TransferFunction& tf = raycaster.transferFunction();
  for (const auto& [lo, hi] : tf.visibleValues().intervals)
    if (mean >= lo && mean <= hi) sigma = std::min({sigma, 0.33 * (mean - lo), 0.33 * (double(hi) - mean)});
  const ValuePulse pulse{float(mean), float(sigma)};
  const auto ofTarget = [&](const RaySample& s) {
    return s.depth >= front.depth - voxelSize && s.depth <= back.depth + voxelSize &&
           std::abs(s.value - pulse.mean) <= 1.5f * pulse.sigma;
  };

  // Rings of plain rays about the click, out to the lens radius: how clear each is up to the
  // target's depth, and whether it meets the target's values there.
  const RayGenerator rays(camera, settings.width, settings.height);
  const Vec3d eye = camera.eye();
  const Rings rings = ringsAbout(center, lens.radius, settings.width, settings.height);
  const std::vector<Vec2d>& around = rings.pixels;
  const std::vector<int>& ringOf = rings.ringOf;
  std::vector<std::vector<std::pair<double, float>>> seen(around.size());  // (depth, alpha) in front of the target
  std::vector<char> meetsTarget(around.size(), 0);
  raycaster.traceRays(camera, plain, around, [&](std::size_t ray, const RaySample& s, const Coord&) {
    if (s.depth > back.depth + voxelSize) return SampleUse::Stop;
    if (s.depth < front.depth) seen[ray].emplace_back(s.depth, s.alpha);
    if (ofTarget(s)) meetsTarget[ray] = 1;
    return SampleUse::Pass;
  });
  // The target's radius across the view: out to the last ring that mostly meets it.
  std::vector<int> meeting(Rings::kCount + 1, 0), ringSize(Rings::kCount + 1, 0);
  for (std::size_t k = 0; k < around.size(); ++k) ++ringSize[ringOf[k]], meeting[ringOf[k]] += meetsTarget[k];
  int lastRing = 0;
  while (lastRing < Rings::kCount && 2 * meeting[lastRing + 1] >= ringSize[lastRing + 1] && ringSize[lastRing + 1] > 0)
    ++lastRing;
  const double radiusPixels = lens.radius * (lastRing + 0.5) / Rings::kCount;
  const Vec3d planeCenter = rays.planePoint(center.x(), center.y());
  const double worldPerPixelAtTarget = rays.planeUnitsPerPixel() * middle.depth / planeCenter.length();
  const double targetRadius = radiusPixels * worldPerPixelAtTarget;

  const double approach = std::max(0.0, front.depth - 1.5 * voxelSize);  // t_min on the clicked ray

  // The gap: of those rays, the one whose way to the target, up to where its rays are gathered
  // and from there across to the clicked ray's t_min, is clearest (nearer the click by a little
  // when they tie). A gap's rays are gathered to just in front of the target, or less deep where
  // the fan would otherwise turn more than 45 degrees to face it and show it edge-on: beside a
  // thin target they fan out from a little higher up.
  struct Gap {
    std::size_t ray = 0;
    double gathered = 0.0, opacity = 1.0, cost = 2.0;
  };
  Gap atTarget, higher;  // the best gathered to just in front of the target, and less deep
  const Vec3d approachPoint = eye + planeCenter.unitSafe() * approach, toMiddle = middle.world - eye;
  for (std::size_t k = 0; k < around.size(); ++k) {
    const Vec3d axis = rays.planePoint(around[k].x(), around[k].y()).unitSafe();
    const double along = toMiddle.dot(axis), across = (toMiddle - axis * along).length();
    const double gathered = k == 0 ? approach : std::min(approach, along - across);
    if (k > 0 && !(gathered > 0.0)) continue;
    double clear = 1.0;  // transmittance up to where the rays are gathered
    for (const auto& [depth, alpha] : seen[k])
      if (depth < gathered) clear *= 1.0 - double(alpha);
    const double opacity = 1.0 - clear * (1.0 - opacityAlong(grid, tf, eye + axis * gathered, approachPoint, settings.step));
    const Gap gap{k, gathered, opacity, opacity + 0.05 * ringOf[k] / Rings::kCount};
    Gap& best = gathered < approach ? higher : atTarget;
    if (gap.cost < best.cost) best = gap;
  }

  const Vec3d clicked = planeCenter.unitSafe();
  const auto lensThrough = [&](const Gap& gap) {
    AutoLens chosen = choice;
    LensParams& lens = chosen.lens;
    chosen.gapOpacity = gap.opacity;
    lens.tMin = gap.gathered;
    if (gap.ray != 0) lens.gap = around[gap.ray];
    const Vec3d planeGap = rays.planePoint(around[gap.ray].x(), around[gap.ray].y());
    const Vec3d focus = eye + planeGap.unitSafe() * lens.tMin;
    // The fan turns from the gap towards the target's middle.
    lens.axisRotation = turning(planeGap.unitSafe(), (middle.world - focus).unitSafe()) * base.axisRotation;
    if (lens.localOpacity || lens.localLighting) lens.pulse = pulse;
    lens.blendPower = kAutoBlendPower;

    // The fan covers the target: its radius across the view, carried to its depth, reached at
    // the largest fraction of the lens radius whose gathered rays still reach t_min about as
    // clear as the axis.
    const double clear = clearReach(raycaster, camera, plain, lens, gap.opacity);
    // The ray at s (of the lens radius) reaches (1 - s^k) s beta D + s^(k+1) W sideways at the
    // depth D past t_min of the target's middle, W the lens radius carried there, k the blend
    // power: the fan, and the straight ray the border blend takes in. The fan's part peaks at
    // s = (k + 1)^(-1/k); the straight part alone reaches the target's edge at
    // s = (radius / W)^(1/(k+1)). The target fills the disc out to the reach s*: beta makes the
    // ray at s* meet its edge.
    const double k = lens.blendPower, lensAtTarget = lens.radius * worldPerPixelAtTarget;
    const double reach = std::min({clear, 0.95 * std::pow(targetRadius / lensAtTarget, 1.0 / (k + 1.0)), std::pow(k + 1.0, -1.0 / k)});
    const double behind = std::max((middle.world - focus).length(), voxelSize);
    lens.beta = std::clamp((targetRadius - std::pow(reach, k + 1.0) * lensAtTarget) / ((1.0 - std::pow(reach, k)) * reach * behind),
                           0.0, 50.0);

    // What the target gives the disc: the samples past t_min that lie behind its front, within
    // its radius of the clicked ray (values would miss a target whose density varies).
    const double margin = 2.0 * voxelSize;
    chosen.targetShare = shareInDisc(raycaster, camera, plain, lens, [&](const RaySample& s) {
      const Vec3d fromEye = s.world - eye;
      const double along = fromEye.dot(clicked), across = (fromEye - clicked * along).length();
      return s.depth >= lens.tMin && along >= front.depth - margin && across <= targetRadius + margin;
    });
    return chosen;
  };
  AutoLens chosen = lensThrough(atTarget);
  // A gap gathered less deep is kept only where its disc shows more of the target: its fan
  // starts further from the target and may meet more on its way than the one line its cost
  // follows (from a gap between the fibres' fascicles, 0.13 of the disc against 0.36).
  if (higher.cost < atTarget.cost) {
    AutoLens other = lensThrough(higher);
    if (other.targetShare > chosen.targetShare) chosen = std::move(other);
  }
  return chosen;
}

}  // namespace voxlens
