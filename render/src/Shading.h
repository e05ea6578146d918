/// @file Shading.h
/// @brief What the packet kernel's Blinn-Phong shading reads: each ray's light, halfway and view
/// vectors, the gradient's map to world space, and the specular power's table.
#pragma once

#include <voxlens/render/Raycaster.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>

namespace voxlens::render_internal {

using openvdb::Vec3d;
using openvdb::Vec3s;

/// x^shininess for x in [0, 1] as a table made once per frame, which the kernel interpolates: a
/// pow per shaded sample was a tenth of the frame. Its error is under 1e-4 at the default
/// shininess (24) and 2e-3 at 128, before the specular coefficient.
class SpecularPower {
 public:
  static constexpr int kIntervals = 1024;
  explicit SpecularPower(float shininess) {
    for (int i = 0; i <= kIntervals; ++i) table_[i] = std::pow(float(i) / float(kIntervals), shininess);
    table_[kIntervals + 1] = table_[kIntervals];  // so that x = 1 interpolates inside the table
  }
  const float* table() const { return table_; }

 private:
  float table_[kIntervals + 2];
};

/// What shading needs of a ray, in single precision: shading sets colours, which need no more,
/// and in double precision it cost 3% more of a 1280x720 frame at step 0.5.
struct ShadingFrame {
  Vec3s view;            // world, unit, towards the eye
  Vec3s light, halfway;  // world, unit
};

/// World gradient = (index-to-world Jacobian)^-T * index gradient.
inline openvdb::Mat3s gradientToWorld(const openvdb::math::Transform& xform) {
  const openvdb::Mat4d m = xform.baseMap()->getAffineMap()->getMat4();
  return openvdb::Mat3s(m.getMat3().inverse());  // OpenVDB's row-vector convention: this is J^-T
}

inline ShadingFrame shadingFrame(const Vec3d& rayDirection, const Shading& shading) {
  ShadingFrame frame;
  frame.view = Vec3s(-rayDirection);
  if (shading.lightDirection) {
    frame.light = Vec3s(shading.lightDirection->unitSafe());
    frame.halfway = (frame.light + frame.view).unitSafe();
  } else {
    frame.light = frame.halfway = frame.view;  // the headlight
  }
  return frame;
}

}  // namespace voxlens::render_internal
