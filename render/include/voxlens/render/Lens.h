/// @file Lens.h
/// @brief The obstruction-free lens (Traoré 2018, sections 4.4-4.7): rays inside a screen disc
/// are gathered along the lens axis to slip through the gap the user glimpses a target through,
/// then fanned out past a depth t_min to magnify it, with local lighting and opacity in a focus
/// sphere. Pixels outside the disc are traced exactly as without the lens.
///
/// The geometry, per pixel x of the disc D (centre f, radius R), with x and f on the image plane
/// at unit distance from the eye e, d the pixel's straight direction and a the axis through f:
///   r(x) = (1 - alpha) a + alpha d                                   (gathering)
///   p(x,t) = e + r t + beta w (t - t_min) for t >= t_min, w = (x - f) / R   (scattering)
///   marched ray = (1 - g) p + g (e + d t), g = (|x - f| / R)^k       (smooth border)
/// With w in units of the lens radius, beta is how far rim rays spread sideways per unit depth
/// past t_min (beta = 1: 45 degrees), and enlarging R magnifies the target as in the thesis'
/// Figure 4.7i. Each marched ray is two straight pieces with a kink at t_min.
///
/// The border blend's power k (LensParams::blendPower) is the thesis' f(d) = d^2 at k = 2. The
/// fan's sideways reach, (1 - s^k) s beta, peaks at s = (k + 1)^(-1/k) of the radius (0.58 at
/// k = 2, 0.76 at k = 8): inside that the target is magnified, outside it the pushed-away
/// occluders are compressed into a band that meets the plain image at the rim. A higher k
/// gives more of the disc to the target and narrows that band (the thesis' section 4.7 notes
/// the compression).
///
/// Readings where the thesis is open:
/// - The axis rotation turns the fanned part of the rays about the focus point c = e + t_min a,
///   so that rays still pass through the gap while they look at the target from other sides.
/// - The axis may pass through another pixel than the disc's centre (LensParams::gap): the
///   gathered rays then slip through a gap beside the target, and the axis rotation turns the
///   fan from c towards the target. The disc, and what lies outside it, stay where they were.
/// - Local specular: lerp(k_s, phi, 1 - d_s) in the focus sphere, the global k_s outside it. With
///   a global k_s of 0 this is the thesis' phi (1 - d_s) with purely diffuse context; with k_s > 0
///   the context keeps its look (requirement R3). With a given pulse (LensParams::pulse, the
///   target's values), the shine is lerp(k_s, phi, (1 - d_s) Gamma) beyond t_min: only the
///   target's values shine, so that the sphere's other matter is not drawn as a bright ball, and
///   the lens' light turns the light of samples beyond t_min only, as local opacity acts: in
///   front of it lie the occluders the gathered rays slip past (lit in the sphere's front half,
///   they made the fibres' lens frame 1.24x the plain one on scalar, 1.10x now).
/// - Local opacity acts on the half of the focus sphere beyond t_min only: in front of it the
///   gathered rays are slipping past occluders, which more opacity would bring back. Its
///   Gaussian, unless given (autoLens gives the target's values), is fitted to that half's
///   samples that are visible under the transfer function (air
///   would drag its mean off the target; no pulse when none is), and cut off at 3 standard
///   deviations so that empty space stays empty.
#pragma once

#include <openvdb/openvdb.h>
#include <openvdb/math/Quat.h>

#include <optional>
#include <string>

namespace voxlens {

class Raycaster;
struct Camera;
struct RenderSettings;

/// The Gaussian pulse Gamma of the lens' local opacity: the target's values.
struct ValuePulse {
  float mean = 0.0f, sigma = 1.0f;
};

struct LensParams {
  openvdb::Vec2d center{0.0, 0.0};  ///< f in pixels of the full-size image (x right, y down)
  /// The pixel whose straight ray the gathered rays follow to t_min: the gap they slip through.
  /// Unset, it is the centre (the thesis' axis a = (f - e) / |f - e|). The focus point c lies on it.
  std::optional<openvdb::Vec2d> gap;
  double radius = 60.0;             ///< R in pixels
  double alpha = 0.0;               ///< gathering: 0 all rays follow the axis, 1 straight rays
  double beta = 1.0;                ///< scattering past t_min (see the file comment)
  double tMin = 0.0;                ///< world distance from the eye along the axis
  double blendPower = 2.0;          ///< k of the border blend g = s^k, in [1, 64] (see the file comment)
  openvdb::math::Quatd axisRotation = openvdb::math::Quatd::identity();   ///< turns the fan about c
  openvdb::math::Quatd lightRotation = openvdb::math::Quatd::identity();  ///< turns l_lens from -a
  bool localLighting = true;        ///< specular and light vector vary in the focus sphere
  bool localOpacity = true;         ///< TF_o + (1 - d_s) Gamma in the focus sphere, beyond t_min
  double focusSpecular = 1.0;       ///< phi, the specular coefficient at the focus point
  /// Local opacity's pulse; unset, it is fitted to the focus sphere's visible values (below).
  std::optional<ValuePulse> pulse;
  double openness = 1.0;            ///< scales the local effects (animation); 0: no lens at all
};

/// @throw Error for radius <= 0, alpha outside [0, 1], beta < 0, t_min < 0, a blend power outside
/// [1, 64], a centre or gap off the width x height image, openness outside [0, 1], or a pulse of
/// sigma <= 0.
void validateLens(const LensParams& lens, int width, int height);

/// One line for people: "centre 320 180, radius 60 px, alpha 0, beta 1.2, t_min 298 mm", then
/// where the axis passes when it goes through a gap, and how far the fan is turned.
std::string describedLens(const LensParams& lens);

/// The slow-in/slow-out easing of the opening animation: 0 at 0, 1 at 1, zero slope at both.
double slowInSlowOut(double u);

/// The lens `seconds` into its opening animation towards `target` (from alpha = 1, beta = 0 and
/// no local effects, i.e. plain DVR, at 0 to `target` at `duration`), or into its closing one.
LensParams lensAnimationFrame(const LensParams& target, double seconds, double duration = 0.8, bool closing = false);

/// What autoLens chose, and what it found.
struct AutoLens {
  LensParams lens;
  double targetFrom = 0.0, targetTo = 0.0;  ///< where the clicked ray meets the target (depths)
  double gapOpacity = 0.0;                  ///< opacity the axis meets on its way to the target
  /// Of the disc's opacity, the mean share that samples past t_min in the target's place give
  /// (behind its front, within its radius of the clicked ray; over a 16 x 16 grid of the disc's
  /// rays): what the target gives the disc.
  double targetShare = 0.0;
};

/// @brief Lens parameters from the data for a double-click at `center` (pixels), for any volume:
/// - the target: the clicked ray's visible samples, front to back, are cut where clear space
///   lies between them and, within each stretch, where their values change level (into two or
///   three parts by least squares); the target is the segment that would add most to the pixel
///   if the nearest segment that hides anything (opacity 0.02 or more) were clear;
/// - the axis through the gap: of the plain rays on rings out to the lens radius, the one that
///   meets least opacity up to t_min and from there across to the clicked ray's t_min (a little
///   less for rays nearer the click). t_min lies 1.5 voxels in front of the target, or higher
///   up on a gap's ray where the fan would otherwise turn more than 45 degrees to face the
///   target (beside a thin target); a gap gathered higher up is taken only where its disc shows
///   more of the target (targetShare) than the best gathered to the target's depth. The fan
///   turns from the gap towards the target's middle (axisRotation);
/// - the local opacity's pulse and the focus' shine fitted to the target's values (their mean
///   and standard deviation), not to everything in the focus sphere, the pulse narrowed so that
///   its 3 sigma stay within the values the transfer function shows: it lifts no empty space;
/// - the border blend's power 8 (the fan's reach peaks at 0.76 of the radius), which left the
///   targets of the use-cases (tests/render/test_lens_cases.cpp) 1.6x to 2.5x the share of the
///   disc that the thesis' 2 gave them at the same radii;
/// - beta from the target's radius on screen (the last ring most of whose rays meet the
///   target's values at its depth), so that the target fills the disc as far out as the border
///   blend lets it (see the comment in AutoLens.cpp) and the gathered rays get through clear.
/// Other fields are taken from `base`. A few milliseconds (voxlens_bench_lens).
/// @throw Error if the centre ray meets nothing visible.
AutoLens autoLens(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                  const openvdb::Vec2d& center, const LensParams& base);

/// What autoLens found and chose, the most telling first (a status line may cut the end):
/// "target at 280-300 mm gives 0.35 of the disc; t_min 278 mm, beta 1.2, axis through the gap
/// at 330 200 (fan turned 12 deg), meeting opacity 0.03".
std::string describedLens(const AutoLens& chosen);

}  // namespace voxlens
