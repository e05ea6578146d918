#include <voxlens/render/Lens.h>

#include <voxlens/render/Raycaster.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace voxlens {

void validateLens(const LensParams& lens, int width, int height) {
  auto refuse = [](const std::string& what) { throw Error("lens: " + what); };
  if (!(lens.radius > 0.0) || lens.radius > 16384.0) refuse("--radius must be in (0, 16384] pixels");
  if (!(lens.alpha >= 0.0 && lens.alpha <= 1.0)) refuse("--alpha (gathering) must be in [0, 1]");
  if (!(lens.beta >= 0.0) || !std::isfinite(lens.beta)) refuse("--beta (scattering) must be 0 or more");
  if (!(lens.tMin >= 0.0) || !std::isfinite(lens.tMin)) refuse("--tmin must be a depth of 0 or more");
  if (!(lens.blendPower >= 1.0 && lens.blendPower <= 64.0)) refuse("--lens-blend (the border blend's power) must be in [1, 64]");
  if (!(lens.focusSpecular >= 0.0) || !std::isfinite(lens.focusSpecular)) refuse("focus specular must be 0 or more");
  if (!(lens.openness >= 0.0 && lens.openness <= 1.0)) refuse("openness must be in [0, 1]");
  if (lens.pulse && !(lens.pulse->sigma > 0.0f && std::isfinite(lens.pulse->sigma) && std::isfinite(lens.pulse->mean)))
    refuse("the local opacity's pulse needs a finite mean and a sigma over 0");
  auto refuseOff = [&](const char* what, const openvdb::Vec2d& at) {
    if (at.x() >= 0.0 && at.x() <= width && at.y() >= 0.0 && at.y() <= height) return;
    std::ostringstream out;
    out << what << " (" << at.x() << ", " << at.y() << ") is off the " << width << "x" << height << " image";
    refuse(out.str());
  };
  refuseOff("centre", lens.center);
  if (lens.gap) refuseOff("gap", *lens.gap);
}

namespace {

/// How far the axis rotation turns the fan, in degrees.
double fanTurnDegrees(const LensParams& lens) {
  return 2.0 * std::acos(std::clamp(std::abs(lens.axisRotation.w()), 0.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace

std::string describedLens(const LensParams& lens) {
  std::ostringstream out;
  out << std::setprecision(4) << "centre " << lens.center.x() << " " << lens.center.y() << ", radius " << lens.radius
      << " px, alpha " << lens.alpha << ", beta " << lens.beta << ", t_min " << lens.tMin << " mm";
  if (lens.blendPower != 2.0) out << ", border blend s^" << lens.blendPower;
  if (lens.gap) out << ", axis through the gap at " << lens.gap->x() << " " << lens.gap->y();
  const double turned = fanTurnDegrees(lens);
  if (turned >= 0.05) out << std::setprecision(3) << ", fan turned " << turned << " deg";
  return out.str();
}

std::string describedLens(const AutoLens& chosen) {
  const LensParams& lens = chosen.lens;
  std::ostringstream out;
  out << std::setprecision(4) << "target at " << chosen.targetFrom << "-" << chosen.targetTo << " mm gives "
      << std::setprecision(2) << chosen.targetShare << " of the disc; t_min " << std::setprecision(4) << lens.tMin
      << " mm, beta " << std::setprecision(3) << lens.beta << ", axis through ";
  if (lens.gap)
    out << "the gap at " << std::setprecision(4) << lens.gap->x() << " " << lens.gap->y();
  else
    out << "the click";
  const double turned = fanTurnDegrees(lens);
  if (turned >= 0.05) out << std::setprecision(3) << " (fan turned " << turned << " deg)";
  out << std::setprecision(2) << ", meeting opacity " << chosen.gapOpacity;
  return out.str();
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

}  // namespace voxlens
