/// @file FocusEffects.h
/// @brief The lens' local lighting and opacity inside its focus sphere (Lens.h), as samples
/// read them.
#pragma once

#include "RayGeometry.h"
#include "TransferTable.h"

#include <algorithm>
#include <cmath>

namespace voxlens::render_internal {

using openvdb::Vec3s;

/// The lens' local lighting and opacity inside its focus sphere B(c, R_w) (Lens.h).
struct FocusEffects {
  openvdb::Mat4d indexToWorld;
  Vec3d center;
  double radius = 0.0;
  float openness = 1.0f;
  bool opacity = false, lighting = false;
  const TransferTable* unitTable = nullptr;  // opacity per voxel, before step correction
  float step = 1.0f;
  float mean = 0.0f, sigma = 1.0f;           // the Gaussian pulse Gamma
  bool pulseLighting = false;                // the focus' shine only on the pulse's values (a given pulse)
  double opacityFrom = 0.0;                  // depth t_min: in front of it rays pass occluders
  float phi = 1.0f, globalSpecular = 0.0f;
  Vec3s lensLight;                           // world, unit, towards the light

  /// The focus along a march's lattice points k (at t = tStart + k * step) of a frame's line:
  /// the squared distance to the centre over the squared radius, a (k - k0)^2 + nearest, so
  /// that a sample's costs a quadratic in floats instead of a transform (centred on the nearest
  /// point, it keeps its precision far along the ray), and the first point at depth t_min or
  /// beyond, where local opacity acts.
  struct Along {
    float a = 0.0f, k0 = 0.0f, nearest = 0.0f;
    int opacityFrom = 0;
  };
  Along along(const RayFrame& f, double tStart, double step) const {
    const Vec3d origin = indexToWorld.transform(f.origin + f.direction * tStart) - center;
    const Vec3d direction = indexToWorld.transform3x3(f.direction * step);
    const double a = direction.lengthSqr(), k0 = -origin.dot(direction) / a;
    const double inverseRadius2 = 1.0 / (radius * radius);
    // Depth offset + t * worldPerIndex >= t_min from lattice point `from` on.
    const double from = std::ceil(((opacityFrom - f.depthOffset) / f.worldPerIndex - tStart) / step);
    return {float(a * inverseRadius2), float(k0), float((origin + direction * k0).lengthSqr() * inverseRadius2),
            int(std::clamp(from, -1e9, 1e9))};
  }
};

}  // namespace voxlens::render_internal
