#include "ViewPanels.h"

#include <voxlens/render/Slice.h>

#include <algorithm>
#include <string>

namespace voxlens {

namespace {

constexpr int kThumbnailDivisor = 8;  // thumbnails are an eighth of the main view's sides
constexpr int kSliceSide = 256;  // the slice panel's side in pixels

}  // namespace

ViewPanels::ViewPanels(const Volume& volume, const ViewerSession& session, std::function<void()> onSecondFrame)
    : volume_(volume),
      onSecondFrame_(std::move(onSecondFrame)),
      thumbnails_(volume),
      thumbnailWidth_(std::max(8, session.settings().width / kThumbnailDivisor)),
      thumbnailHeight_(std::max(8, session.settings().height / kThumbnailDivisor)) {
  overview_ = thumbnail(session, {session.camera(), session.presetPosition()});
}

void ViewPanels::requestSecond(const ViewerSession& session) {
  const auto settings = session.secondSettings();
  if (!settings) return;
  FrameRequest request;
  request.camera = session.secondCamera();
  request.settings = *settings;
  request.tf = session.transferFunction();
  request.removed = session.secondMask();
  request.serial = ++secondRequested_;
  if (!second_) second_ = std::make_unique<FrameRenderer>(volume_, onSecondFrame_);
  second_->request(std::move(request));
}

void ViewPanels::waitSecond() {
  if (second_) second_->wait(secondRequested_);
}

bool ViewPanels::takeSecond(Image& image) {
  double ms = 0.0, scale = 1.0;
  return second_ && second_->take(secondShown_, image, ms, scale);
}

ViewPanels::Changes ViewPanels::update(const ViewerSession& session) {
  Changes changes;
  if (session.sliceView()) {
    const auto [point, normal] = session.slicePlane();
    std::string key;
    for (const double v : {point.x(), point.y(), point.z(), normal.x(), normal.y(), normal.z()}) key += std::to_string(v) + " ";
    if (key != sliceKey_) {
      slice_ = obliqueSlice(volume_, point, normal, defaultWindowLevel(session.info()), kSliceSide);
      sliceKey_ = key;
      changes.slice = true;
    }
  } else if (!sliceKey_.empty()) {
    slice_ = Image{};
    sliceKey_.clear();
    changes.slice = true;
  }
  if (session.snapshotsSerial() != snapshotsSerial_) {
    snapshots_.clear();
    for (const Snapshot& snap : session.snapshots()) snapshots_.push_back(thumbnail(session, {snap.camera, snap.preset}));
    snapshotsSerial_ = session.snapshotsSerial();
    changes.snapshots = true;
  }
  if (session.instances() && session.instancesSerial() != instantsSerial_) {
    instants_ = {thumbnail(session, session.instances()->first), thumbnail(session, session.instances()->second)};
    instantsSerial_ = session.instancesSerial();
    changes.instants = true;
  }
  return changes;
}

Image ViewPanels::thumbnail(const ViewerSession& session, const ViewInstance& view) {
  RenderSettings small = session.settings();
  small.width = thumbnailWidth_;
  small.height = thumbnailHeight_;
  small.lens.reset();
  thumbnails_.setTransferFunction(session.transferFunctionAt(view.preset));
  return thumbnails_.render(view.camera, small);
}

}  // namespace voxlens
