#include <voxlens/render/Lens.h>

#include <voxlens/render/Raycaster.h>
#include <voxlens/sparse/CoordHash.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <sstream>
#include <unordered_set>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec3d;

void validateLens(const LensParams& lens, int width, int height) {
  auto refuse = [](const std::string& what) { throw Error("lens: " + what); };
  if (!(lens.radius > 0.0) || lens.radius > 16384.0) refuse("--radius must be in (0, 16384] pixels");
  if (!(lens.alpha >= 0.0 && lens.alpha <= 1.0)) refuse("--alpha (gathering) must be in [0, 1]");
  if (!(lens.beta >= 0.0) || !std::isfinite(lens.beta)) refuse("--beta (scattering) must be 0 or more");
  if (!(lens.tMin >= 0.0) || !std::isfinite(lens.tMin)) refuse("--tmin must be a depth of 0 or more");
  if (!(lens.focusSpecular >= 0.0) || !std::isfinite(lens.focusSpecular)) refuse("focus specular must be 0 or more");
  if (!(lens.openness >= 0.0 && lens.openness <= 1.0)) refuse("openness must be in [0, 1]");
  if (!(lens.center.x() >= 0.0 && lens.center.x() <= width && lens.center.y() >= 0.0 && lens.center.y() <= height)) {
    std::ostringstream out;
    out << "centre (" << lens.center.x() << ", " << lens.center.y() << ") is off the " << width << "x" << height
        << " image";
    refuse(out.str());
  }
}

double slowInSlowOut(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * (3.0 - 2.0 * u);
}

LensParams lensAnimationFrame(const LensParams& target, double seconds, double duration, bool closing) {
  double u = duration > 0.0 ? seconds / duration : 1.0;
  if (closing) u = 1.0 - u;
  const double e = slowInSlowOut(u);
  LensParams frame = target;
  frame.alpha = 1.0 + (target.alpha - 1.0) * e;
  frame.beta = target.beta * e;
  frame.openness = target.openness * e;
  return frame;
}

namespace {

/// The visible structure around a seed voxel: 6-connected voxels of non-zero opacity within
/// `limit` (world) of the seed. Of its voxels whose depth along the axis lies in [near, far]
/// (the slab the centre ray sees the target in: touching objects mostly lie outside it),
/// returns the extent across the axis (90th percentile of the distances to the axis line) and
/// the mean depth.
std::pair<double, double> visibleExtent(const openvdb::FloatGrid& grid, const TransferFunction& tf, const Coord& seed,
                                        const Vec3d& eye, const Vec3d& axis, double near, double far, double limit) {
  constexpr size_t kMaxVoxels = size_t(1) << 22;
  auto values = grid.getConstAccessor();
  const openvdb::math::Transform& xform = grid.transform();
  const Vec3d seedWorld = xform.indexToWorld(seed);
  std::unordered_set<Coord, CoordHash> seen{seed};
  std::deque<Coord> queue{seed};
  std::vector<double> across;
  double depthSum = 0.0;
  while (!queue.empty() && seen.size() < kMaxVoxels) {
    const Coord c = queue.front();
    queue.pop_front();
    const Vec3d q = xform.indexToWorld(c) - eye;
    const double depth = q.dot(axis);
    if (depth >= near && depth <= far) {
      across.push_back((q - axis * depth).length());
      depthSum += depth;
    }
    for (int n = 0; n < 6; ++n) {
      Coord next = c;
      next[n / 2] += n % 2 ? 1 : -1;
      if (seen.count(next) || tf.opacity(values.getValue(next)) <= 0.0f) continue;
      if ((xform.indexToWorld(next) - seedWorld).length() > limit) continue;
      seen.insert(next);
      queue.push_back(next);
    }
  }
  if (across.empty()) return {0.0, near};
  std::nth_element(across.begin(), across.begin() + long(across.size() * 3 / 4), across.end());
  return {across[across.size() * 3 / 4], depthSum / double(across.size())};
}

double opacityBefore(const std::vector<RaySample>& samples, double depth) {
  double opacity = 0.0;
  for (const RaySample& s : samples)
    if (s.depth < depth) opacity += s.weight;
  return opacity;
}

}  // namespace

LensParams autoLens(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                    const openvdb::Vec2d& center, const LensParams& base) {
  LensParams lens = base;
  lens.center = center;
  lens.openness = 1.0;
  validateLens(lens, settings.width, settings.height);
  if (camera.orthographic) throw Error("the lens needs a perspective camera");
  RenderSettings plain = settings;
  plain.lens.reset();
  plain.resolutionScale = 1.0;
  const std::vector<RaySample> samples = raycaster.probe(camera, plain, center.x(), center.y());
  if (samples.empty()) {
    std::ostringstream out;
    out << "lens --auto: the ray through (" << center.x() << ", " << center.y()
        << ") meets nothing visible; put the lens on a target you can glimpse";
    throw Error(out.str());
  }
  // What the user glimpses: the run of contiguous visible samples that adds most to the pixel.
  const openvdb::FloatGrid& grid = raycaster.grid();
  const Vec3d voxel = grid.voxelSize();
  const double voxelSize = (voxel.x() + voxel.y() + voxel.z()) / 3.0;
  const double contiguous = 2.0 * settings.step * std::max({voxel.x(), voxel.y(), voxel.z()});
  auto front = samples.begin(), back = samples.begin();
  double bestWeight = -1.0;
  for (auto runBegin = samples.begin(); runBegin != samples.end();) {
    auto runEnd = std::next(runBegin);
    double weight = runBegin->weight;
    while (runEnd != samples.end() && runEnd->depth - std::prev(runEnd)->depth <= contiguous) weight += (runEnd++)->weight;
    if (weight > bestWeight) {
      bestWeight = weight;
      front = runBegin;
      back = std::prev(runEnd);
    }
    runBegin = runEnd;
  }
  const auto strongest = std::max_element(front, std::next(back),
                                          [](const RaySample& a, const RaySample& b) { return a.weight < b.weight; });
  lens.tMin = std::max(0.0, front->depth - 1.5 * voxelSize);

  const RayGenerator rays(camera, settings.width, settings.height);
  const Vec3d planeCenter = rays.planePoint(center.x(), center.y());
  const Vec3d axis = planeCenter.unitSafe();
  const double focusRadius = lens.tMin * lens.radius * rays.planeUnitsPerPixel() / planeCenter.length();
  const Coord seed = grid.transform().worldToIndexCellCentered(strongest->world);
  const auto [extent, depth] =
      visibleExtent(grid, raycaster.transferFunction(), seed, camera.eye(), axis, front->depth - voxelSize,
                    back->depth + voxelSize, std::max(focusRadius, voxelSize));

  // The largest fraction of the lens radius whose gathered rays reach t_min about as clear as
  // the centre ray (8 directions per radius, 16 radii).
  LensParams gathered = lens;
  gathered.beta = 0.0;
  gathered.localLighting = gathered.localOpacity = false;
  RenderSettings probing = plain;
  probing.lens = gathered;
  const double centreOpacity = opacityBefore(samples, lens.tMin);
  double clear = 0.25;
  for (int k = 1; k <= 16; ++k) {
    const double s = k / 16.0;
    double blocked = 0.0;
    for (int direction = 0; direction < 8; ++direction) {
      const double angle = direction * M_PI / 4.0;
      const openvdb::Vec2d at = center + openvdb::Vec2d(std::cos(angle), std::sin(angle)) * (s * lens.radius * 0.999);
      blocked += opacityBefore(raycaster.probe(camera, probing, at.x(), at.y()), lens.tMin) / 8.0;
    }
    if (blocked > centreOpacity + 0.3 * (1.0 - centreOpacity)) break;
    clear = std::max(clear, s);
  }
  // The border blend straightens the outer rays: the fan's sideways reach (1 - s^2) s peaks at
  // s = 1/sqrt(3), so the target's extent is reached there at the latest.
  const double reach = std::min(clear, 1.0 / std::sqrt(3.0));
  const double behind = std::max(depth - lens.tMin, voxelSize);
  lens.beta = std::clamp(extent / ((1.0 - reach * reach) * reach * behind), 0.0, 50.0);
  return lens;
}

}  // namespace voxlens
