// The viewer's measurements: rulers between two points picked on visible surfaces, and the
// probe's statistics of the values in a sphere about a picked point.
#include "ViewerSession.h"

#include <voxlens/render/Editing.h>

#include <iomanip>
#include <sstream>

namespace voxlens {

namespace {

std::string millimetres(const openvdb::Vec3d& p) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << p.x() << " " << p.y() << " " << p.z();
  return s.str();
}

}  // namespace

void ViewerSession::click(double x, double y, int mods) {
  if (mods & input::kShift) probeAt(x, y);
  else if (tool_ == Tool::Ruler) placeRulerPoint(x, y);
}

void ViewerSession::placeRulerPoint(double x, double y) {
  // A double-click's second press lands on the first point again: it places nothing.
  if (rulerStart_ && std::hypot(x - rulerStartPixel_.x(), y - rulerStartPixel_.y()) < input::kClickPixels) return;
  const auto hit = pick(raycaster_, camera_, settings(), x, y);
  if (!hit) {
    message_ = "ruler: nothing visible there to measure from";
    return;
  }
  if (!rulerStart_) {
    rulerStart_ = hit->world;
    rulerStartPixel_ = openvdb::Vec2d(x, y);
    message_ = "ruler from " + millimetres(hit->world) + " mm: click the second point";
    return;
  }
  rulers_.push_back(Ruler{*rulerStart_, hit->world});
  rulerStart_.reset();
  std::ostringstream s;
  s << "ruler " << rulers_.size() << ": " << std::fixed << std::setprecision(1) << rulers_.back().lengthMm() << " mm";
  message_ = s.str();
}

void ViewerSession::removeLastRuler() {
  if (rulerStart_) {
    rulerStart_.reset();
    message_ = "ruler cancelled";
  } else if (!rulers_.empty()) {
    rulers_.pop_back();
    message_ = "removed the last ruler";
  } else {
    message_ = "no ruler to remove";
  }
}

void ViewerSession::probeAt(double x, double y) {
  const auto hit = pick(raycaster_, camera_, settings(), x, y);
  if (!hit) {
    message_ = "probe: nothing visible there";
    return;
  }
  Probe probe;
  probe.centre = hit->world;
  probe.radiusMm = probeRadius_;
  try {
    probe.facts = selectionFacts(*volume_.grid, *sphereMask(volume_.grid->transform(), probe.centre, probeRadius_));
  } catch (const Error& error) {
    message_ = error.what();
    return;
  }
  probe_ = probe;
  const std::string& units = volume_.info.units;
  std::ostringstream s;
  s.precision(4);
  s << "probe " << probeRadius_ << " mm about " << millimetres(probe.centre) << " mm: mean " << probe.facts.mean << " " << units
    << ", sd " << probe.facts.standardDeviation << ", range " << probe.facts.min << " .. " << probe.facts.max << " ("
    << probe.facts.voxels << " voxels)";
  message_ = s.str();
}

}  // namespace voxlens
