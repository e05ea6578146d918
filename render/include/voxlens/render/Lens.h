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
///   marched ray = (1 - g) p + g (e + d t), g = (|x - f| / R)^2       (smooth border)
/// With w in units of the lens radius, beta is how far rim rays spread sideways per unit depth
/// past t_min (beta = 1: 45 degrees), and enlarging R magnifies the target as in the thesis'
/// Figure 4.7i. Each marched ray is two straight pieces with a kink at t_min.
///
/// Readings where the thesis is open:
/// - The axis rotation turns the fanned part of the rays about the focus point c = e + t_min a,
///   so that rays still pass through the gap while they look at the target from other sides.
/// - Local specular: lerp(k_s, phi, 1 - d_s) in the focus sphere, the global k_s outside it. With
///   a global k_s of 0 this is the thesis' phi (1 - d_s) with purely diffuse context; with k_s > 0
///   the context keeps its look (requirement R3).
/// - Local opacity acts on the half of the focus sphere beyond t_min only: in front of it the
///   gathered rays are slipping past occluders, which more opacity would bring back. Its
///   Gaussian is fitted to that half's samples that are visible under the transfer function (air
///   would drag its mean off the target; no pulse when none is), and cut off at 3 standard
///   deviations so that empty space stays empty.
#pragma once

#include <openvdb/openvdb.h>
#include <openvdb/math/Quat.h>

namespace voxlens {

class Raycaster;
struct Camera;
struct RenderSettings;

struct LensParams {
  openvdb::Vec2d center{0.0, 0.0};  ///< f in pixels of the full-size image (x right, y down)
  double radius = 60.0;             ///< R in pixels
  double alpha = 0.0;               ///< gathering: 0 all rays follow the axis, 1 straight rays
  double beta = 1.0;                ///< scattering past t_min (see the file comment)
  double tMin = 0.0;                ///< world distance from the eye along the axis
  openvdb::math::Quatd axisRotation = openvdb::math::Quatd::identity();   ///< turns the fan about c
  openvdb::math::Quatd lightRotation = openvdb::math::Quatd::identity();  ///< turns l_lens from -a
  bool localLighting = true;        ///< specular and light vector vary in the focus sphere
  bool localOpacity = true;         ///< TF_o + (1 - d_s) Gamma in the focus sphere, beyond t_min
  double focusSpecular = 1.0;       ///< phi, the specular coefficient at the focus point
  double openness = 1.0;            ///< scales the local effects (animation); 0: no lens at all
};

/// @throw Error for radius <= 0, alpha outside [0, 1], beta < 0, t_min < 0, a centre off the
/// width x height image, or openness outside [0, 1].
void validateLens(const LensParams& lens, int width, int height);

/// The slow-in/slow-out easing of the opening animation: 0 at 0, 1 at 1, zero slope at both.
double slowInSlowOut(double u);

/// The lens `seconds` into its opening animation towards `target` (from alpha = 1, beta = 0 and
/// no local effects, i.e. plain DVR, at 0 to `target` at `duration`), or into its closing one.
LensParams lensAnimationFrame(const LensParams& target, double seconds, double duration = 0.8, bool closing = false);

/// @brief Lens parameters from the data for a double-click at `center` (pixels):
/// - t_min just in front of the target: of the centre ray's runs of contiguous visible samples,
///   the one that adds most to the pixel is what the user glimpses; t_min is where it begins,
///   less 1.5 voxels;
/// - beta so the fan covers the target: the visible structure grown (6-connected, within the
///   focus sphere's radius) from that run's strongest sample gives its extent across the axis and its depth
///   past t_min; the fan reaches
///   that extent at the largest fraction of the lens radius whose gathered rays still reach t_min
///   about as unobstructed as the centre ray (the border blend straightens the outer rays).
/// Other fields are taken from `base`. @throw Error if the centre ray meets nothing visible.
LensParams autoLens(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                    const openvdb::Vec2d& center, const LensParams& base);

}  // namespace voxlens
