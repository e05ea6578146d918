#include <voxlens/render/RenderJob.h>

#include <voxlens/render/Lens.h>
#include <voxlens/sparse/Error.h>

#include <algorithm>
#include <cmath>

namespace voxlens {

namespace {

/// One view of the volume: alone, drawn into the surface layer, or the layer alone.
void renderView(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                const SurfaceLayer* layer, Image& image, const std::atomic<bool>* cancel, RenderStats* stats) {
  if (!layer) return raycaster.render(camera, settings, image, cancel, stats);
  Image surface = layer->surface.render(camera, settings, layer->colour);
  if (layer->alone) {
    image = std::move(surface);
    return;
  }
  RenderSettings into = settings;
  into.behind = &surface;
  raycaster.render(camera, into, image, cancel, stats);
}

/// A turn of azimuth, elevation degrees in the camera's frame: about its up, then its right axis.
openvdb::math::Quatd turnInView(const Camera& camera, const openvdb::Vec2d& degrees) {
  const double toRadians = M_PI / 180.0;
  const openvdb::math::Quatd azimuth(camera.up(), degrees[0] * toRadians);
  const openvdb::math::Quatd elevation(camera.right(), degrees[1] * toRadians);
  return elevation * azimuth;
}

/// The lens is placed in the pixels of one mono volume view.
void refuseLensWith(bool lens, bool stereo, bool surface) {
  if (lens && stereo) throw Error("the lens cannot be combined with a stereo pair: it is placed in one view's pixels");
  if (lens && surface) throw Error("the lens cannot be combined with a surface yet");
}

/// The opened lens at the request's moment of its opening animation, if it names one.
LensParams atItsMoment(const LensRequest& request, const LensParams& opened) {
  return request.animationSeconds ? lensAnimationFrame(opened, *request.animationSeconds, request.animationDuration) : opened;
}

void addStats(RenderStats& total, const RenderStats& eye) {
  total.samples += eye.samples;
  total.blocksLeftOut += eye.blocksLeftOut;
  total.cancelled = total.cancelled || eye.cancelled;
}

}  // namespace

std::pair<Camera, Camera> stereoEyes(const Camera& camera, const StereoPair& pair) {
  const double separation = pair.eyeSeparation > 0.0 ? pair.eyeSeparation : camera.distance / 30.0;
  return {camera.shiftedSideways(-separation / 2), camera.shiftedSideways(separation / 2)};
}

void renderFrame(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                 const FrameLayout& layout, Image& image, const std::atomic<bool>* cancel, RenderStats* stats) {
  refuseLensWith(settings.lens.has_value(), layout.stereo.has_value(), layout.surface != nullptr);
  if (!layout.stereo) return renderView(raycaster, camera, settings, layout.surface, image, cancel, stats);
  if (settings.width < 2) throw Error("a stereo pair needs a frame at least 2 pixels wide");
  // The left eye takes the first half of the width, the right eye the rest.
  const auto [leftCamera, rightCamera] = stereoEyes(camera, *layout.stereo);
  RenderSettings left = settings, right = settings;
  left.width = settings.width / 2;
  right.width = settings.width - left.width;
  Image leftEye, rightEye;
  RenderStats leftStats, rightStats;
  renderView(raycaster, leftCamera, left, layout.surface, leftEye, cancel, &leftStats);
  renderView(raycaster, rightCamera, right, layout.surface, rightEye, cancel, &rightStats);
  image = sideBySide(leftEye, rightEye);
  if (!stats) return;
  *stats = RenderStats{};
  addStats(*stats, leftStats);
  addStats(*stats, rightStats);
}

RenderView::RenderView(const Volume& volume, const Raycaster& raycaster, RenderJob job, const Progress& progress)
    : raycaster_(raycaster), job_(std::move(job)), camera_(job_.camera), settings_(job_.settings) {
  validateRenderSettings(settings_);
  if (!job_.voxels.hidden) job_.voxels.hidden = openvdb::MaskGrid::create();
  refuseLensWith(job_.lens.has_value(), job_.stereo.has_value(), job_.surfaceIso.has_value());  // before the costly steps
  if (job_.surfaceAlone && !job_.surfaceIso) throw Error("the surface alone needs an iso-value");

  openvdb::MaskGrid& hidden = *job_.voxels.hidden;
  for (const BrushStroke& stroke : job_.brushes) {
    if (job_.voxels.kept) throw Error("a brush works on the main view; it cannot be combined with --only (voxels kept alone)");
    const openvdb::MaskGrid::Ptr changed = brushStroke(raycaster_, camera_, settings_, hidden, stroke);
    if (stroke.mode == BrushMode::Restore) hidden.topologyDifference(*changed);
    else hidden.topologyUnion(*changed);
    brushResults_.push_back(BrushResult{stroke.mode, changed->activeVoxelCount()});
  }
  settings_.view = job_.voxels.view();

  if (job_.bestViewOf) {
    BestViewResult result;
    const std::vector<Viewpoint> ranked = rankViewpoints(raycaster_, *job_.bestViewOf, camera_, settings_, 26, result.resolution, progress);
    // The ranking includes the given camera's own direction.
    const auto given = std::find_if(ranked.begin(), ranked.end(), [&](const Viewpoint& v) {
      return (v.direction + camera_.forward()).length() < 1e-9;
    });
    result.best = ranked.front();
    result.pixelsFromGivenView = given == ranked.end() ? 0 : given->visiblePixels;
    camera_ = result.best.camera;
    bestView_ = result;
  }

  if (job_.lens) {
    job_.lens->params.axisRotation = job_.lens->axisRotation.value_or(turnInView(camera_, job_.lens->axisTurn));
    job_.lens->params.lightRotation = turnInView(camera_, job_.lens->lightTurn);
    openedLens_ = job_.lens->automatic ? autoLens(raycaster_, camera_, settings_, job_.lens->params.center, job_.lens->params).lens
                                       : job_.lens->params;
    settings_.lens = atItsMoment(*job_.lens, *openedLens_);
    validateLens(*settings_.lens, settings_.width, settings_.height);
  }

  if (job_.surfaceIso) {
    mesh_ = extractIsosurface(raycaster_.grid(), *job_.surfaceIso);
    if (mesh_->triangles.empty()) throw Error(emptySurfaceMessage(volume.info, *job_.surfaceIso));
    surface_ = std::make_unique<SurfaceRenderer>(*mesh_);
    const Rgba colour = raycaster_.transferFunction().evaluate(*job_.surfaceIso);
    layer_.emplace(SurfaceLayer{*surface_, Rgba{colour.r, colour.g, colour.b, 1.0f}, job_.surfaceAlone});
  }
}

RenderView::~RenderView() = default;

Image RenderView::frameAt(const Camera& camera, const RenderSettings& settings) const {
  Image image;
  renderFrame(raycaster_, camera, settings, FrameLayout{job_.stereo, layer_ ? &*layer_ : nullptr}, image);
  return image;
}

Image RenderView::frame() const { return frameAt(camera_, settings_); }

Image RenderView::turntableFrame(int k, int count, FrameView* seen) {
  if (count < 1 || k < 0 || k >= count) throw Error("turntable frame " + std::to_string(k) + " of " + std::to_string(count) + " does not exist");
  if (!turnCentre_) turnCentre_ = raycaster_.worldBounds().getCenter();
  if (!turnOpenedLens_) turnOpenedLens_ = openedLens_;
  const Camera turned = camera_.turnedAbout(*turnCentre_, camera_.vertical(), 360.0 * k / count);
  if (job_.lens && job_.lens->automatic) {
    // Each view has its own occluders in front of what the lens looks for.
    RenderSettings plain = settings_;
    plain.lens.reset();
    try {
      turnOpenedLens_ = autoLens(raycaster_, turned, plain, job_.lens->params.center, job_.lens->params).lens;
      settings_.lens = atItsMoment(*job_.lens, *turnOpenedLens_);
    } catch (const Error&) {
    }
  }
  if (seen) *seen = FrameView{turned, turnOpenedLens_};
  return frameAt(turned, settings_);
}

}  // namespace voxlens
