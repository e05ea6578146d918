#include "FrameTracer.h"

#include <openvdb/tools/Interpolation.h>

#include <random>

namespace voxlens::render_internal {

/// Mean and standard deviation of the values at 150 random points (fixed seed) of the half of a
/// world sphere that lies beyond its centre along `axis`, over the points visible under
/// `visibility`; none when no point is visible.
std::optional<std::pair<float, float>> focusStatistics(const openvdb::FloatGrid& grid, const TransferTable& visibility,
                                                       const Vec3d& center, double radius, const Vec3d& axis,
                                                       float valueSpan) {
  std::mt19937 random(150);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  // The sampler keeps a reference to its accessor: the accessor must outlive it.
  const openvdb::FloatGrid::ConstAccessor accessor = grid.getConstAccessor();
  openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler> sampler(accessor,
                                                                                                     grid.transform());
  std::vector<float> visible;
  for (int taken = 0; taken < 150;) {
    Vec3d q(unit(random), unit(random), unit(random));
    if (q.lengthSqr() > 1.0) continue;
    if (q.dot(axis) < 0.0) q = -q;
    ++taken;
    const float v = sampler.wsSample(center + q * radius);
    if (visibility(v).a > 0.0f) visible.push_back(v);
  }
  if (visible.empty()) return std::nullopt;
  double sum = 0.0, squares = 0.0;
  for (float v : visible) sum += v;
  const double mean = sum / double(visible.size());
  for (float v : visible) squares += (v - mean) * (v - mean);
  const double sigma = std::sqrt(squares / double(visible.size()));
  return std::pair{float(mean), float(std::max(sigma, 1e-3 * double(valueSpan)))};
}

FrameTracer::FrameTracer(const VolumeBlocks& impl, const TransferFunction& tf, const Camera& camera,
                         const RenderSettings& settings)
    : width(scaled(settings.width, settings.resolutionScale)), height(scaled(settings.height, settings.resolutionScale)),
      impl_(impl), settings_(settings), rays_(camera, width, height),
      indexMap_(impl.grid->transform()), toWorld_(gradientToWorld(impl.grid->transform())),
      table_(tf, impl.valueLo, impl.valueHi, settings.step), specularPower_(settings.shading.shininess) {
  blocksLeftOut_ = std::uint64_t(impl.skip.foundEmpty.load(std::memory_order_relaxed));
  // Skipping what the transfer function's map rules out is exact unless the background itself
  // is visible or a view's cut-away voxels could become visible; then every cell is marched.
  const bool skip = settings.skipEmptySpace && impl.skip.exactFor(viewCutsAway(settings));
  maps_.frame = skip ? &impl.skip : &impl.everyCellMap();
  maps_.frameEveryCell = !skip;
  maps_.frame->leaveOutFoundEmpty();
  if (settings.view.mask || settings.grey) views_ = std::make_unique<ViewMasks>(impl, settings);
  if (settings.behind && (settings.behind->width != width || settings.behind->height != height))
    throw Error("the layer behind the volume must have the frame's size");
  if (settings.startOpacity && settings.startOpacity->size() != size_t(width) * size_t(height))
    throw Error("the rays' start opacities must be one per pixel of the frame");
  boxOnImage_ = outlineOnImage(camera);
  if (skip) footprint_.emplace(camera, width, height).cover(impl, impl.skip);
  if (!settings.lens || settings.lens->openness <= 0.0) return;
  if (settings.behind) throw Error("the lens cannot be combined with a surface layer yet");
  if (camera.orthographic) throw Error("the lens needs a perspective camera");
  validateLens(*settings.lens, settings.width, settings.height);
  const LensParams& lens = *settings.lens;
  const double pixelScale = double(width) / double(settings.width);
  lens_.emplace(lens, rays_, camera.eye(), pixelScale);
  const Vec3d discCenter(lens.center.x() * pixelScale, lens.center.y() * pixelScale, 0.0);
  discOnImage_ = openvdb::BBoxd(discCenter - Vec3d(lens.radius * pixelScale + 1.0), discCenter + Vec3d(lens.radius * pixelScale + 1.0));
  if (lens_->focusRadius <= 0.0 || !(lens.localLighting || lens.localOpacity)) return;
  FocusEffects& focus = focus_.emplace();
  focus.indexToWorld = impl.grid->transform().baseMap()->getAffineMap()->getMat4();
  focus.center = lens_->focusCenter;
  focus.radius = lens_->focusRadius;
  focus.openness = float(lens.openness);
  focus.opacity = lens.localOpacity;
  focus.lighting = lens.localLighting && settings.shading.enabled;
  focus.unitTable = impl.skip.visibility.get();
  focus.step = float(settings.step);
  focus.opacityFrom = lens.tMin;
  focus.pulseLighting = lens.pulse.has_value() && focus.lighting;
  if (lens.pulse)
    focus.mean = lens.pulse->mean, focus.sigma = lens.pulse->sigma;
  else if (const auto pulse = focusStatistics(*impl.grid, *impl.skip.visibility, focus.center, focus.radius,
                                              lens.axisRotation.rotateVector(lens_->axis()), impl.valueHi - impl.valueLo))
    std::tie(focus.mean, focus.sigma) = *pulse;
  else
    focus.opacity = false;  // nothing in focus to make more opaque
  // The skip masks stay exact if the pulse only lifts values the transfer function already
  // shows. Otherwise the sphere gets a skip map of its own, over the blocks near it, where the
  // values the pulse lifts count as visible too.
  const float pulseLo = focus.mean - 3.0f * focus.sigma, pulseHi = focus.mean + 3.0f * focus.sigma;
  focusLifts_ = focus.opacity && !impl.skip.visibility->visibleThroughout(pulseLo, pulseHi);
  if (focusLifts_) {
    focusSkip_ = impl.sphereSkipMap(pulseLo, pulseHi, focusBlocks());
    const bool sphereSkip = skip && focusSkip_->exactFor(viewCutsAway(settings));
    // Straight rays through the sphere may see what it lifts.
    if (sphereSkip && footprint_)
      footprint_->cover(impl, *focusSkip_);
    else
      footprint_.reset();
    maps_.sphere = sphereSkip ? focusSkip_.get() : &impl.everyCellMap();
    maps_.sphereEveryCell = !sphereSkip;
    maps_.sphere->leaveOutFoundEmpty();
  }
  focus.phi = float(lens.focusSpecular);
  focus.globalSpecular = settings.shading.specular;
  const Vec3d headlight = -lens_->axis();
  const Vec3d lensLight = settings.shading.lightDirection ? settings.shading.lightDirection->unitSafe() : headlight;
  focus.lensLight = Vec3s(lens.lightRotation.rotateVector(lensLight).unitSafe());
}

openvdb::BBoxd FrameTracer::outlineOnImage(const Camera& camera) const {
  const openvdb::BBoxd everything(Vec3d(-1e300), Vec3d(1e300));
  // The sampled box of IndexPath, [0, dims - 1] in index space.
  const Vec3d hi = (impl_.dims - Coord(1)).asVec3d();
  openvdb::BBoxd outline;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3d index((corner & 1) ? hi.x() : 0.0, (corner & 2) ? hi.y() : 0.0, (corner & 4) ? hi.z() : 0.0);
    const Vec3d world = impl_.grid->transform().indexToWorld(index);
    if (!camera.orthographic && (world - camera.eye()).dot(camera.forward()) <= 0.0) return everything;
    const openvdb::Vec2d at = camera.project(world, width, height);
    outline.expand(Vec3d(at.x(), at.y(), 0.0));
  }
  outline.expand(1.0);  // a pixel to spare (and z in [-1, 1])
  return outline;
}

bool FrameTracer::packetRay(double px, double py, double jitter, PacketRay& packet) const {
  packet.count = 0;
  packet.startOpacity = startOpacityAt(px, py);
  if (packet.startOpacity >= settings_.earlyTermination) return false;  // ended in front of it: nothing to march
  const Ray ray = rays_(px, py);
  const IndexPath path(lens_ ? lens_->path(ray, px, py) : RayPath::straight(ray), indexMap_, impl_.dims);
  if (path.missesTheBox()) return false;
  forEachStretch(path, surfaceDepthAt(px, py), jitter, packet.tStart,
                 [&](bool inSphereMap, const RayFrame& f, double t0, double t1, bool inFocus) {
                   const RayFrame piece = inSphereMap ? stretch(f, t0, t1, *maps_.sphere, maps_.sphereEveryCell)
                                                      : stretch(f, t0, t1, *maps_.frame, maps_.frameEveryCell);
                   if (piece.tExit < piece.tEnter) return;
                   PacketRay::Stretch& s = packet.stretches[packet.count++];
                   s.frame = piece;
                   s.sphereMap = inSphereMap;
                   s.focus = inFocus;
                   if (inFocus) s.focusAlong = focus_->along(f, packet.tStart, settings_.step);
                 });
  packet.light = shadingFrame(ray.direction, settings_.shading);
  return packet.count > 0;
}

bool FrameTracer::focusInterval(const RayFrame& f, double& b0, double& b1) const {
  const Vec3d origin = focus_->indexToWorld.transform(f.origin) - focus_->center;
  const Vec3d direction = focus_->indexToWorld.transform3x3(f.direction);
  const double a = direction.lengthSqr(), b = origin.dot(direction), c = origin.lengthSqr() - focus_->radius * focus_->radius;
  const double discriminant = b * b - a * c;
  if (discriminant <= 0.0) return false;
  const double root = std::sqrt(discriminant);
  b0 = (-b - root) / a;
  b1 = (-b + root) / a;
  return b1 >= f.tEnter && b0 <= f.tExit;
}

openvdb::CoordBBox FrameTracer::focusBlocks() const {
  openvdb::BBoxd box;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3d offset((corner & 1) ? 1.0 : -1.0, (corner & 2) ? 1.0 : -1.0, (corner & 4) ? 1.0 : -1.0);
    box.expand(indexMap_.worldToIndex.transform(focus_->center + offset * focus_->radius));
  }
  return openvdb::CoordBBox(Coord::floor(box.min()).offsetBy(-1), Coord::ceil(box.max()).offsetBy(1));
}

}  // namespace voxlens::render_internal
