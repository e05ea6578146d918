/// @file Marcher.h
/// @brief One ray's front-to-back march over its frame: the lattice, leaps over what the
/// sampler rules out, the transfer function, the lens' focus effects, shading and compositing,
/// with an observer that sees each visible sample (picking, brushes, selections).
#pragma once

#include "FocusEffects.h"
#include "RayGeometry.h"
#include "Shading.h"
#include "TransferTable.h"

#include <voxlens/render/Raycaster.h>

#include <cmath>
#include <limits>

namespace voxlens::render_internal {

/// What a ray has composited so far; it carries over from one piece of a ray to the next.
struct Composite {
  Rgba out;
  float depth = std::numeric_limits<float>::infinity();
  long lastSample = -1;  // lattice index of the last sample taken
  bool done = false;     // early termination
  std::uint64_t samples = 0;
};

/// Observes each visible sample (index position, depth, value, opacity, the weight it would add)
/// and says what to do with it.
struct NoObserver {
  SampleUse operator()(const Vec3d&, double, float, float, float) { return SampleUse::Composite; }
};

/// Front-to-back compositing of the lattice samples tStart + k * step that lie in a frame, one
/// lattice point per step(); the packet kernel (RayPackets) takes the same steps for a vector of rays.
/// sampler.at(p, value) gives the value at index position p, or false for a cell known to be
/// invisible, after which sampler.emptyRegionExit(f) says where the ray leaves the empty region
/// around that cell (or -1: only the cell is known); sampler.gradient() gives the gradient of
/// the last value.
template <typename Sampler, typename Focus, typename Observer>
class Marcher {
 public:
  Marcher(const RayFrame& f, double tStart, const TransferTable& tf, const RenderSettings& s, const ShadingFrame& light,
          Sampler& sampler, const Focus& focus, Observer& observe, const Composite& acc)
      : acc(acc), f_(f), light_(light), tf_(&tf), s_(&s), sampler_(&sampler), focus_(&focus), observe_(&observe),
        tStart_(tStart), step_(s.step), inverseStep_(1.0 / s.step) {
    std::tie(k_, kEnd_) = latticeRange(f, tStart, inverseStep_, acc.lastSample + 1);
    if (acc.done) kEnd_ = k_ - 1;
  }

  /// Takes the next lattice point, or leaps over the empty region it lies in; false once the
  /// ray has left the frame or is opaque.
  [[gnu::always_inline]] bool step() {
    if (k_ > kEnd_) return false;
    const long k = k_++;
    const double t = tStart_ + double(k) * step_;
    if (t > f_.tExit + 1e-9) return false;
    acc.lastSample = k;
    const Vec3d p = f_.origin + f_.direction * t;
    float value;
    if (!sampler_->at(p, value)) {
      // Every lattice point before the first one past the region's exit lies inside it.
      const double exit = sampler_->emptyRegionExit(f_);
      if (exit > t) k_ = std::max(k_, long(std::ceil((exit - tStart_) * inverseStep_ - 1e-9)));
      return true;
    }
    ++acc.samples;
    const RenderSettings& s = *s_;
    Rgba c = (*tf_)(value);
    if (sampler_->grey()) c.r = c.g = c.b = kSelectionGrey;
    // Outside the focus sphere these stay the frame's; plain rays never copy them.
    [[maybe_unused]] float specular = s.shading.specular;
    [[maybe_unused]] Vec3s lightDirection, halfway;
    if constexpr (Focus::kActive) {
      const Focus& focus = *focus_;
      lightDirection = light_.light;
      halfway = light_.halfway;
      const float near = focus.nearness(t);
      if (near > 0.0f) {
        if (focus.opacity && f_.depthOffset + t * f_.worldPerIndex >= focus.opacityFrom) {
          const float a = std::min(focus.unitTable->operator()(value).a + near * focus.gamma(value), 0.999999f);
          c.a = a > 0.0f ? 1.0f - std::pow(1.0f - a, focus.step) : 0.0f;
        }
        if (focus.lighting) {
          specular = s.shading.specular + (focus.phi - s.shading.specular) * near;
          lightDirection = unitOrX(focus.lensLight * near + light_.light * (1.0f - near));
          halfway = unitOrX(lightDirection + light_.view);
        }
      }
    }
    if (c.a <= 0.0f) return true;
    if (std::isinf(acc.depth)) acc.depth = float(f_.depthOffset + t * f_.worldPerIndex);
    if (s.shading.enabled) {
      if constexpr (Focus::kActive)
        shade(c, light_.worldGradient(sampler_->gradient()), lightDirection, halfway, specular, s.shading, *light_.power);
      else
        shade(c, light_.worldGradient(sampler_->gradient()), light_.light, light_.halfway, s.shading.specular, s.shading,
              *light_.power);
    }
    const float w = (1.0f - acc.out.a) * c.a;
    const SampleUse use = (*observe_)(p, f_.depthOffset + t * f_.worldPerIndex, value, c.a, w);
    if (use == SampleUse::Pass) return true;
    if (use == SampleUse::Stop) return stop();
    acc.out.r += w * c.r;
    acc.out.g += w * c.g;
    acc.out.b += w * c.b;
    acc.out.a += w;
    return acc.out.a < s.earlyTermination || stop();
  }

  Composite acc;

 private:
  bool stop() {
    acc.done = true;
    kEnd_ = k_ - 1;
    return false;
  }
  RayFrame f_;
  ShadingFrame light_;
  const TransferTable* tf_ = nullptr;
  const RenderSettings* s_ = nullptr;
  Sampler* sampler_ = nullptr;
  const Focus* focus_ = nullptr;
  Observer* observe_ = nullptr;
  double tStart_ = 0.0, step_ = 1.0, inverseStep_ = 1.0;
  long k_ = 0, kEnd_ = -1;  // the next lattice point, and the last one in the frame
};

/// Composites one ray's frame into acc.
template <typename Sampler, typename Focus, typename Observer>
void marchRay(const RayFrame& f, double tStart, const TransferTable& tf, const RenderSettings& s,
              const ShadingFrame& light, Sampler& sampler, const Focus& focus, Observer& observe, Composite& acc) {
  Marcher<Sampler, Focus, Observer> march(f, tStart, tf, s, light, sampler, focus, observe, acc);
  while (march.step()) {
  }
  acc = march.acc;
}

}  // namespace voxlens::render_internal
