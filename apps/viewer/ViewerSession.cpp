#include "ViewerSession.h"

#include <voxlens/render/TransferFunction.h>

#include <openvdb/tools/LevelSetUtil.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <sstream>

namespace voxlens {

using openvdb::Vec2d;
using openvdb::Vec3d;
using openvdb::math::Quatd;

namespace {

constexpr double kPresetSeconds = 1.0, kLensSeconds = 0.8, kCameraSeconds = 1.0;
constexpr double kDegreesPerPixel = 0.4;

struct ToolEntry {
  Tool tool;
  const char* name;
  const char* does;  // for the help
};
const std::vector<ToolEntry> kTools = {
    {Tool::Navigate, "navigate", "turn, pan and zoom the view"},
    {Tool::Select, "select", "double-click an object: select it (grey) and fly to its best view"},
    {Tool::Eraser, "eraser", "double-click an object: erase it; in the second view, bring it back"},
    {Tool::RangeBrush, "range brush", "right drag: erase the voxels in the brush range under the brush"},
    {Tool::MagicBrush, "magic brush", "right drag: erase the front object under the brush"},
    {Tool::Restore, "restore", "right drag: bring erased voxels back under the brush"},
    {Tool::Lens, "lens", "double-click: open or close the lens; right drag: turn its axis (alt: its light)"},
    {Tool::DensityPicker, "density", "hover: read the value under the pointer"},
    {Tool::Ruler, "ruler", "click two points on visible surfaces: the distance between them in mm"}};
constexpr double kBrushRadius = 20.0;  // pixels


/// Whether two edit states hold the same masks (masks are never modified once made).
bool sameMasks(const EditState& a, const EditState& b) {
  return a.removed == b.removed && std::equal(a.selections.begin(), a.selections.end(), b.selections.begin(), b.selections.end(),
                                              [](const Selection& x, const Selection& y) { return x.mask == y.mask; });
}

double eased(double start, double duration, double now) {
  return slowInSlowOut(std::clamp((now - start) / duration, 0.0, 1.0));
}

}  // namespace

Camera cameraBetween(const Camera& a, const Camera& b, double u) {
  Camera c = b;
  c.target = a.target + (b.target - a.target) * u;
  c.distance = a.distance + (b.distance - a.distance) * u;
  c.pan = a.pan + (b.pan - a.pan) * u;
  c.orientation = openvdb::math::slerp(a.orientation, b.orientation, u);
  return c;
}

const char* toolName(Tool tool) {
  for (const ToolEntry& t : kTools)
    if (t.tool == tool) return t.name;
  return "?";
}

std::optional<Tool> toolNamed(const std::string& name) {
  for (const ToolEntry& t : kTools)
    if (name == t.name) return t.tool;
  return std::nullopt;
}

std::vector<std::pair<std::string, std::string>> ViewerSession::toolHelp() {
  std::vector<std::pair<std::string, std::string>> help;
  for (const ToolEntry& t : kTools) help.emplace_back(t.name, t.does);
  return help;
}

ViewerSession::ViewerSession(Volume volume, int width, int height, const std::string& view)
    : volume_(std::move(volume)), raycaster_(volume_), presets_(volume_.info), width_(width), height_(height) {
  home_ = camera_ = Camera::opening(raycaster_.worldBounds(), volume_.info.frame, view);
  preset_ = presets_.opening();
  raycaster_.setTransferFunction(transferFunction());
  status_ = std::string("tool: ") + toolName(tool_);
  updateSelectedVoxels();
  // The range brush starts on the lower half of the values (in a bag: organic matter, clothes).
  brushRange_ = {volume_.info.valueMin, 0.5f * (volume_.info.valueMin + volume_.info.valueMax)};
}

RenderSettings ViewerSession::settings(double resolutionScale) const {
  RenderSettings s;
  s.width = width_;
  s.height = height_;
  s.resolutionScale = resolutionScale;
  s.lens = stereo_ ? std::nullopt : lens_;  // the lens is placed in the mono view's pixels
  const auto& removed = edits_.state().removed;
  if (removed && removed->activeVoxelCount() > 0) s.view.mask = removed.get();
  if (selectedVoxels_ && selectedVoxels_->activeVoxelCount() > 0) s.grey = selectedVoxels_.get();
  return s;
}

std::optional<RenderSettings> ViewerSession::secondSettings() const {
  if (secondView_ == "off") return std::nullopt;
  RenderSettings s = settings();
  s.width = std::max(16, width_ / 3);
  s.height = std::max(16, height_ / 3);
  s.lens.reset();
  s.grey = nullptr;  // the second view shows the objects themselves, in their colours
  s.view.only = true;
  s.view.mask = secondMask().get();
  return s;
}

openvdb::MaskGrid::ConstPtr ViewerSession::secondMask() const {
  return secondView_ == "erased" ? edits_.state().removed : selectedVoxels_;  // the edit state's mask always exists
}

void ViewerSession::updateSelectedVoxels() {
  selectedVoxels_ = openvdb::MaskGrid::create();
  for (const auto& s : edits_.state().selections) selectedVoxels_->tree().topologyUnion(s.mask->tree());
}

void ViewerSession::startCameraTransition(const Camera& to, double duration) {
  cameraTransition_ = CameraTransition{camera_, to, now_, duration};
}

void ViewerSession::startPresetTransition(double to, double duration) {
  presetTransition_ = PresetTransition{preset_, to, now_, duration};
}

void ViewerSession::recordInstances(const ViewInstance& after) {
  instances_ = std::make_pair(ViewInstance{camera_, preset_}, after);
  ++instancesSerial_;
  instantPosition_ = 1.0;
}

std::pair<Vec3d, Vec3d> ViewerSession::slicePlane() const {
  if (!lens_) return {camera_.target, camera_.forward()};
  const RayGenerator rays(camera_, width_, height_);
  const Vec3d axis = rays.planePoint(lens_->center.x(), lens_->center.y()).unitSafe();
  return {camera_.eye() + axis * lens_->tMin, axis};
}

bool ViewerSession::animating() const { return presetTransition_ || lensAnimation_ || cameraTransition_; }

void ViewerSession::advance(double now) {
  now_ = std::max(now_, now);
  if (presetTransition_) {
    const auto& t = *presetTransition_;
    const double u = eased(t.start, t.duration, now_);
    const double previous = preset_;
    preset_ = t.from + (t.to - t.from) * u;
    if (u >= 1.0) presetTransition_.reset();
    if (preset_ != previous) raycaster_.setTransferFunction(transferFunction());
  }
  if (lensAnimation_) {
    const auto& a = *lensAnimation_;
    const double seconds = now_ - a.start;
    if (seconds >= kLensSeconds) {
      if (a.closing) lens_.reset();
      else lens_ = a.target;
      lensAnimation_.reset();
    } else {
      lens_ = lensAnimationFrame(a.target, seconds, kLensSeconds, a.closing);
    }
  }
  if (cameraTransition_) {
    const auto& c = *cameraTransition_;
    const double u = eased(c.start, c.duration, now_);
    camera_ = cameraBetween(c.from, c.to, u);
    if (u >= 1.0) cameraTransition_.reset();
  }
}

void ViewerSession::handle(const InputEvent& e) {
  advance(e.time);
  std::visit([this](const auto& action) { act(action); }, e.action);
}

void ViewerSession::act(const input::ChooseTool& e) {
  tool_ = e.tool;
  status_ = std::string("tool: ") + toolName(tool_);
}

void ViewerSession::act(const input::Preset& e) {
  const double to = std::clamp(e.position, 0.0, double(presetNames().size() - 1));
  startPresetTransition(presets_.blends() ? to : std::round(to), kPresetSeconds);
  recordInstances({camera_, presetTransition_->to});
}

void ViewerSession::act(const input::Blend& e) {
  presetTransition_.reset();
  preset_ = std::clamp(e.position, 0.0, double(presetNames().size() - 1));
  if (!presets_.blends()) preset_ = std::round(preset_);
  raycaster_.setTransferFunction(transferFunction());
}

void ViewerSession::act(const input::Release& e) {
  if (stroke_) finishStroke();
  if (drag_ && drag_->button == 0 && !drag_->inSecond && std::hypot(e.x - drag_->pressX, e.y - drag_->pressY) < input::kClickPixels)
    click(e.x, e.y, drag_->mods);
  drag_.reset();
}

void ViewerSession::act(const input::Instant& e) {
  if (!instances_) throw Error("instant: no automatic transition to move along yet");
  const auto& [before, after] = *instances_;
  cameraTransition_.reset();
  presetTransition_.reset();
  instantPosition_ = e.u;
  camera_ = cameraBetween(before.camera, after.camera, e.u);
  preset_ = before.preset + (after.preset - before.preset) * e.u;
  raycaster_.setTransferFunction(transferFunction());
}

void ViewerSession::act(const input::SecondView& e) {
  secondView_ = e.shows;
  updateSelectedVoxels();
}

void ViewerSession::act(const input::LinkSecondView& e) {
  if (e.linked) secondCamera_.reset();
  else if (!secondCamera_) secondCamera_ = camera_;
}

void ViewerSession::act(const input::Panel& e) {
  hiddenPanels_.erase(std::remove(hiddenPanels_.begin(), hiddenPanels_.end(), e.name), hiddenPanels_.end());
  if (!e.shown) hiddenPanels_.insert(std::lower_bound(hiddenPanels_.begin(), hiddenPanels_.end(), e.name), e.name);
}

void ViewerSession::act(const input::BrushRange& e) { brushRange_ = {e.lo, e.hi}; }

void ViewerSession::act(const input::Separate& e) { setSeparating(e.on); }

void ViewerSession::act(const input::ProbeRadius& e) { probeRadius_ = e.mm; }

std::size_t ViewerSession::snapshotAt(int index, const std::string& action) const {
  if (index < 0 || std::size_t(index) >= snapshots_.size()) throw Error(action + ": no snapshot " + std::to_string(index));
  return std::size_t(index);
}

void ViewerSession::act(const input::RenameSnapshot& e) {
  if (e.name.empty()) throw Error("rename: a snapshot's name cannot be empty");
  snapshots_[snapshotAt(e.index, "rename")].name = e.name;
  ++snapshotsSerial_;
}

void ViewerSession::act(const input::ForgetSnapshot& e) {
  const std::size_t index = snapshotAt(e.index, "forget");
  message_ = "deleted " + snapshots_[index].name;
  snapshots_.erase(snapshots_.begin() + std::ptrdiff_t(index));
  ++snapshotsSerial_;
}

void ViewerSession::act(const input::RestoreSnapshot& e) {
  const Snapshot& s = snapshots_[snapshotAt(e.index, "restore")];
  recordInstances({s.camera, s.preset});
  startCameraTransition(s.camera, kCameraSeconds);
  startPresetTransition(s.preset, kCameraSeconds);
  lens_ = s.lens;
  rulers_ = s.rulers;
  message_ = "restored " + s.name;
}

void ViewerSession::act(const input::Press& e) {
  drag_ = Drag{e.button, e.mods, e.x, e.y, e.x, e.y};
  if (e.inSecondView) {
    // Only an unlinked second view has a camera of its own to turn; brushes act on the main view.
    if (secondView_ == "off" || !secondCamera_) drag_.reset();
    else drag_->inSecond = true;
    return;
  }
  // Right drag with a brush: a stroke (shift: restore what was removed).
  if (e.button == 1 && (tool_ == Tool::RangeBrush || tool_ == Tool::MagicBrush || tool_ == Tool::Restore)) {
    BrushStroke stroke;
    stroke.mode = (e.mods & input::kShift) || tool_ == Tool::Restore ? BrushMode::Restore
                  : tool_ == Tool::MagicBrush                               ? BrushMode::Magic
                                                                            : BrushMode::Range;
    if (stroke.mode != BrushMode::Magic) stroke.lo = brushRange_.first, stroke.hi = brushRange_.second;
    stroke.radius = kBrushRadius;
    stroke.dabs.emplace_back(e.x, e.y);
    stroke_ = stroke;
  }
}

void ViewerSession::finishStroke() {
  const BrushStroke stroke = *stroke_;
  stroke_.reset();
  const auto& removed = edits_.state().removed;
  openvdb::MaskGrid::Ptr changed;
  try {
    changed = brushStroke(raycaster_, camera_, settings(), removed ? *removed : *openvdb::MaskGrid::create(), stroke);
  } catch (const Error& error) {
    message_ = error.what();
    return;
  }
  const std::uint64_t voxels = changed->activeVoxelCount();
  if (voxels == 0) {
    message_ = "the stroke met nothing to change";
    return;
  }
  if (stroke.mode == BrushMode::Restore) edits_.restoreVoxels(*changed);
  else edits_.removeVoxels(*changed);
  message_ = std::string(stroke.mode == BrushMode::Restore ? "restored " : "brushed away ") + std::to_string(voxels) + " voxels";
}

void ViewerSession::act(const input::Move& e) {
  if (!drag_) {
    pickUnder(e.x, e.y);
    return;
  }
  const double dx = e.x - drag_->x, dy = e.y - drag_->y;
  drag_->x = e.x;
  drag_->y = e.y;
  if (stroke_) {
    // A dab every half radius along the drag.
    const openvdb::Vec2d at(e.x, e.y);
    if ((at - stroke_->dabs.back()).length() >= 0.5 * stroke_->radius) stroke_->dabs.push_back(at);
    return;
  }
  if (drag_->inSecond) {
    // The second view is a third of the main view's size: the same turn per pixel there.
    if (drag_->button == 0) secondCamera_->orbit(-dx * kDegreesPerPixel, dy * kDegreesPerPixel);
    else if (drag_->button == 2) {
      const RayGenerator rays(*secondCamera_, std::max(16, width_ / 3), std::max(16, height_ / 3));
      secondCamera_->pan += Vec2d(-dx, dy) * (rays.planeUnitsPerPixel() * secondCamera_->distance);
    }
    return;
  }
  cameraTransition_.reset();
  if (drag_->button == 0) {
    camera_.orbit(-dx * kDegreesPerPixel, dy * kDegreesPerPixel);
  } else if (drag_->button == 2) {
    const RayGenerator rays(camera_, width_, height_);
    const double worldPerPixel = rays.planeUnitsPerPixel() * camera_.distance;
    camera_.pan += Vec2d(-dx, dy) * worldPerPixel;
  } else if (drag_->button == 1 && lens_) {
    // Right drag turns the lens axis (alt: the local light) as a trackball about the focus point.
    const Quatd turn = Quatd(camera_.up(), dx * kDegreesPerPixel * M_PI / 180.0) *
                       Quatd(camera_.right(), dy * kDegreesPerPixel * M_PI / 180.0);
    if (drag_->mods & input::kAlt) lens_->lightRotation = turn * lens_->lightRotation;
    else lens_->axisRotation = turn * lens_->axisRotation;
  }
}

void ViewerSession::pickUnder(double x, double y) {
  std::ostringstream s;
  s.precision(5);
  s << "(" << int(x) << ", " << int(y) << ") ";
  if (x < 0 || y < 0 || x >= width_ || y >= height_) {
    s << "outside the view";
  } else if (const auto hit = pick(raycaster_, camera_, settings(), x, y)) {
    s << hit->value << " " << volume_.info.units << " at voxel " << hit->voxel.x() << " " << hit->voxel.y() << " "
      << hit->voxel.z() << ", " << std::fixed << std::setprecision(1) << hit->world.x() << " " << hit->world.y() << " "
      << hit->world.z() << " mm" << (volume_.info.frame.empty() ? "" : " " + volume_.info.frame) << ", depth "
      << std::lround(hit->depth) << " mm";
  } else {
    s << "nothing visible";
  }
  status_ = s.str();
}

void ViewerSession::act(const input::DoubleClick& e) {
  if (tool_ == Tool::Lens) {
    if (lens_ && !lensAnimation_) lensAnimation_ = LensAnimation{*lens_, now_, true};
    else openLens(e.x, e.y, now_);
    return;
  }
  if (tool_ != Tool::Select && tool_ != Tool::Eraser) return;
  if (e.inSecondView) {
    if (tool_ == Tool::Eraser && secondView_ == "erased") moveBack(e.x, e.y);
    return;
  }
  growAt(e.x, e.y, camera_, tool_);
}

void ViewerSession::setSeparating(bool on) {
  if (on == separating_) return;
  separating_ = on;
  message_ = on ? "touching objects are separated" : "touching objects are kept together";
  // The last selection or erasure grows again from its pixel when nothing was edited since.
  if (!lastGrowth_ || !sameMasks(edits_.state(), lastGrowth_->after)) return;
  const Growth growth = *lastGrowth_;
  edits_.undo();
  updateSelectedVoxels();
  growAt(growth.x, growth.y, growth.camera, growth.tool);
}

void ViewerSession::growAt(double x, double y, const Camera& camera, Tool tool) {
  std::optional<PickHit> hit;
  openvdb::MaskGrid::Ptr mask;
  GrowOptions options = GrowOptions::forValueRange(volume_.info.valueMin, volume_.info.valueMax);
  if (!separating_) options.erosionSteps = 0;
  try {
    mask = selectAt(raycaster_, camera, settings(), x, y, options, &hit);
  } catch (const Error& error) {
    message_ = error.what();
    return;
  }
  if (!mask || mask->activeVoxelCount() == 0) {
    message_ = "nothing to select there";
    return;
  }
  const SelectionFacts facts = selectionFacts(*volume_.grid, *mask);
  std::ostringstream s;
  s.precision(4);
  if (tool == Tool::Eraser) {
    edits_.removeVoxels(*mask);
    s << "erased " << facts.voxels << " voxels (" << facts.volumeMl() << " ml)";
  } else {
    const int id = edits_.addSelection("object " + std::to_string(edits_.state().nextId), mask);
    updateSelectedVoxels();
    s << "object " << id << ": " << facts.voxels << " voxels, " << facts.volumeMl() << " ml, mean " << facts.mean << " "
      << volume_.info.units << " (" << facts.min << " .. " << facts.max << ")";
    // The camera moves to the viewpoint that shows the new selection best.
    const auto ranked = rankViewpoints(raycaster_, *mask, camera_, settings(), 26, 64);
    if (!ranked.empty()) {
      recordInstances({ranked.front().camera, preset_});
      startCameraTransition(ranked.front().camera, kCameraSeconds);
    }
  }
  if (!separating_) s << "; touching objects kept together";
  message_ = s.str();
  lastGrowth_ = Growth{x, y, camera, tool, edits_.state()};
}

void ViewerSession::moveBack(double x, double y) {
  // Erased objects come back whole: the connected piece of the erased voxels under the pointer.
  const auto hit = pick(raycaster_, camera_, *secondSettings(), x, y);
  if (!hit) {
    message_ = "nothing erased there";
    return;
  }
  std::vector<openvdb::MaskGrid::Ptr> pieces;
  openvdb::tools::segmentActiveVoxels(*edits_.state().removed, pieces);
  for (const auto& piece : pieces) {
    const auto acc = piece->getConstAccessor();
    const bool picked = acc.isValueOn(hit->voxel) ||
                        std::any_of(hit->shown.begin(), hit->shown.end(), [&](const openvdb::Coord& c) { return acc.isValueOn(c); });
    if (!picked) continue;
    const std::uint64_t voxels = piece->activeVoxelCount();
    edits_.restoreVoxels(*piece);
    updateSelectedVoxels();
    message_ = "moved " + std::to_string(voxels) + " voxels back to the main view";
    return;
  }
  message_ = "nothing erased there";
}

void ViewerSession::openLens(double x, double y, double now) {
  LensParams base;
  base.radius = std::min(width_, height_) / 6.0;
  try {
    const AutoLens chosen = autoLens(raycaster_, camera_, settings(), Vec2d(x, y), base);
    lensAnimation_ = LensAnimation{chosen.lens, now, false};
    lens_ = lensAnimationFrame(lensAnimation_->target, 0.0, kLensSeconds, false);
    message_ = "lens opened: " + describedLens(chosen);
  } catch (const Error& error) {
    message_ = error.what();
  }
}

void ViewerSession::act(const input::Wheel& e) {
  if (lens_ && tool_ == Tool::Lens) {
    if (e.mods & input::kCtrl) lens_->alpha = std::clamp(lens_->alpha + 0.05 * e.steps, 0.0, 1.0);
    else if (e.mods & input::kShift) lens_->beta = std::max(0.0, lens_->beta * std::pow(1.1, e.steps));
    else lens_->radius = std::clamp(lens_->radius * std::pow(1.1, e.steps), 4.0, double(std::max(width_, height_)));
    return;
  }
  // Zoom about the pointer: the point of the target plane under it stays where it is.
  const RayGenerator rays(camera_, width_, height_);
  const Vec3d offset = rays.planePoint(e.x, e.y) - camera_.forward();
  const Vec2d along(offset.dot(camera_.right()), offset.dot(camera_.up()));
  const double factor = std::pow(0.9, e.steps);
  cameraTransition_.reset();
  camera_.pan += along * camera_.distance * (1.0 - factor);
  camera_.distance *= factor;
}

void ViewerSession::takeSnapshot() {
  Snapshot s;
  s.name = "snapshot " + std::to_string(snapshots_.size() + 1);
  s.camera = camera_;
  s.preset = preset_;
  s.lens = lens_;
  s.edits = edits_.state();
  s.rulers = rulers_;
  snapshots_.push_back(s);
  ++snapshotsSerial_;
  message_ = "saved " + s.name;
}

void ViewerSession::closeLens() {
  if (lens_ && !lensAnimation_) lensAnimation_ = LensAnimation{*lens_, now_, true};
}

void ViewerSession::toggleLock() {
  const auto& selections = edits_.state().selections;
  if (locked_) {
    locked_.reset();
    message_ = "camera unlocked";
  } else if (selections.empty()) {
    message_ = "select an object to lock the camera on";
  } else {
    // Rotation about the object's centre: the target moves there, the eye stays where it was.
    const SelectionFacts facts = selectionFacts(*volume_.grid, *selections.back().mask);
    locked_ = facts.boundsMm;
    Camera to = camera_;
    const Vec3d eye = camera_.eye();
    to.pan = Vec2d(0.0, 0.0);
    to.target = facts.centroidMm;
    to.distance = (facts.centroidMm - eye).length();
    startCameraTransition(to, kCameraSeconds);
    message_ = "camera locked on " + selections.back().name;
  }
}

void ViewerSession::goHome() { startCameraTransition(home_, kCameraSeconds); }

const std::vector<std::string>& ViewerSession::panelNames() {
  static const std::vector<std::string> names = {"transfer-function", "snapshots", "overview", "before-after"};
  return names;
}

bool ViewerSession::panelShown(const std::string& name) const {
  return !std::binary_search(hiddenPanels_.begin(), hiddenPanels_.end(), name);
}

}  // namespace voxlens
