/// @file Shading.h
/// @brief Blinn-Phong shading of samples from the gradient, in single precision, as both the
/// single-ray march and the packet kernel apply it.
#pragma once

#include <voxlens/render/Raycaster.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>

namespace voxlens::render_internal {

using openvdb::Vec3d;
using openvdb::Vec3s;

/// x^shininess for x in [0, 1], interpolated in a table made once per frame: a pow per shaded
/// sample was a tenth of the frame. Its error is under 1e-4 at the default shininess (24) and
/// 2e-3 at 128, before the specular coefficient.
class SpecularPower {
 public:
  static constexpr int kIntervals = 1024;
  explicit SpecularPower(float shininess) {
    for (int i = 0; i <= kIntervals; ++i) table_[i] = std::pow(float(i) / float(kIntervals), shininess);
    table_[kIntervals + 1] = table_[kIntervals];  // so that x = 1 interpolates inside the table
  }
  [[gnu::always_inline]] float operator()(float x) const {
    const float at = std::clamp(x, 0.0f, 1.0f) * float(kIntervals);
    const int i = int(at);
    return table_[i] + (table_[i + 1] - table_[i]) * (at - float(i));
  }
  const float* table() const { return table_; }

 private:
  float table_[kIntervals + 2];
};

/// What shading needs of a ray, in single precision: shading sets colours, which need no more,
/// and in double precision it cost 3% more of a 1280x720 frame at step 0.5.
struct ShadingFrame {
  openvdb::Mat3s gradientToWorld;  // index-space gradient -> world-space gradient
  Vec3s view;                      // world, unit, towards the eye
  Vec3s light, halfway;            // world, unit
  const SpecularPower* power = nullptr;

  /// gradientToWorld * g, written out: OpenVDB's operator is not inlined into the sample loop.
  [[gnu::always_inline]] Vec3s worldGradient(const Vec3s& g) const {
    const openvdb::Mat3s& m = gradientToWorld;
    return Vec3s(m(0, 0) * g[0] + m(0, 1) * g[1] + m(0, 2) * g[2], m(1, 0) * g[0] + m(1, 1) * g[1] + m(1, 2) * g[2],
                 m(2, 0) * g[0] + m(2, 1) * g[1] + m(2, 2) * g[2]);
  }
};

/// v / |v|, or +x for the zero vector: Vec3::unitSafe(), but with the kernel's rounding
/// (OpenVDB's can come out of line from a file compiled with contraction) and inline.
[[gnu::always_inline]] inline Vec3s unitOrX(const Vec3s& v) {
  const float lengthSquared = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
  if (lengthSquared == 0.0f) return Vec3s(1.0f, 0.0f, 0.0f);
  const float length = std::sqrt(lengthSquared);
  return Vec3s(v[0] / length, v[1] / length, v[2] / length);
}

/// Blinn-Phong with a two-sided normal, on a straight colour.
[[gnu::always_inline]] inline void shade(Rgba& c, const Vec3s& worldGradient, const Vec3s& light, const Vec3s& halfway,
                                         float specular, const Shading& shading, const SpecularPower& power) {
  const float lengthSquared = worldGradient.lengthSqr();
  if (lengthSquared <= 1e-12f) return;
  const float inverseLength = 1.0f / std::sqrt(lengthSquared);  // one division where normalising takes three
  const float diffuse = std::abs(worldGradient.dot(light)) * inverseLength;
  const float spec = specular * power(std::abs(worldGradient.dot(halfway)) * inverseLength);
  const float lit = shading.ambient + shading.diffuse * diffuse;
  c.r = c.r * lit + spec;
  c.g = c.g * lit + spec;
  c.b = c.b * lit + spec;
}

/// World gradient = (index-to-world Jacobian)^-T * index gradient.
inline openvdb::Mat3s gradientToWorld(const openvdb::math::Transform& xform) {
  const openvdb::Mat4d m = xform.baseMap()->getAffineMap()->getMat4();
  return openvdb::Mat3s(m.getMat3().inverse());  // OpenVDB's row-vector convention: this is J^-T
}

inline ShadingFrame shadingFrame(const openvdb::Mat3s& toWorld, const Vec3d& rayDirection, const Shading& shading,
                                 const SpecularPower& power) {
  ShadingFrame frame;
  frame.power = &power;
  frame.gradientToWorld = toWorld;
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
