/// @file FocusEffects.h
/// @brief The lens' local lighting and opacity inside its focus sphere (Lens.h), as samples
/// read them.
#pragma once

#include "RayGeometry.h"
#include "TransferTable.h"

#include <cmath>
#include <tuple>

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

  /// Along a frame's line: |world(origin + direction t) - center|^2 = qa t^2 + qb t + qc, so that
  /// a sample's distance to the centre costs a quadratic instead of a transform.
  std::tuple<double, double, double> quadraticAlong(const RayFrame& f) const {
    const Vec3d origin = indexToWorld.transform(f.origin) - center;
    const Vec3d direction = indexToWorld.transform3x3(f.direction);
    return {direction.lengthSqr(), 2.0 * origin.dot(direction), origin.lengthSqr()};
  }
};

}  // namespace voxlens::render_internal
