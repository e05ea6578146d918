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

/// Samples outside the lens' focus sphere: the transfer function and shading as they are.
struct NoFocus {
  static constexpr bool kActive = false;
};

/// The lens' local lighting and opacity inside its focus sphere B(c, R_w) (Lens.h).
struct FocusEffects {
  static constexpr bool kActive = true;
  openvdb::Mat4d indexToWorld;
  Vec3d center;
  double radius = 0.0;
  float openness = 1.0f;
  bool opacity = false, lighting = false;
  const TransferTable* unitTable = nullptr;  // opacity per voxel, before step correction
  float step = 1.0f;
  float mean = 0.0f, sigma = 1.0f;           // the Gaussian pulse Gamma
  double opacityFrom = 0.0;                  // depth t_min: in front of it rays pass occluders
  float phi = 1.0f, globalSpecular = 0.0f;
  Vec3s lensLight;                           // world, unit, towards the light

  // Along one frame: |world(origin + direction t) - center|^2 = qa t^2 + qb t + qc (along()).
  double qa = 0.0, qb = 0.0, qc = 0.0;

  /// These effects along a frame's line, so that a sample's distance to the centre costs a
  /// quadratic instead of a transform.
  FocusEffects along(const RayFrame& f) const {
    FocusEffects on = *this;
    std::tie(on.qa, on.qb, on.qc) = quadraticAlong(f);
    return on;
  }
  std::tuple<double, double, double> quadraticAlong(const RayFrame& f) const {
    const Vec3d origin = indexToWorld.transform(f.origin) - center;
    const Vec3d direction = indexToWorld.transform3x3(f.direction);
    return {direction.lengthSqr(), 2.0 * origin.dot(direction), origin.lengthSqr()};
  }
  /// (1 - d_s) * openness: how much of the lens' local look the sample at parameter t gets.
  float nearness(double t) const {
    const double ds = std::sqrt(std::max(0.0, (qa * t + qb) * t + qc)) / radius;
    return ds < 1.0 ? float((1.0 - ds) * openness) : 0.0f;
  }
  float gamma(float value) const {
    const float z = (value - mean) / sigma;
    return std::abs(z) < 3.0f ? std::exp(-0.5f * z * z) : 0.0f;
  }
};

}  // namespace voxlens::render_internal
