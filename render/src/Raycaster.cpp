#include <voxlens/render/Raycaster.h>

#include <voxlens/sparse/CoordHash.h>

#include "TransferTable.h"

#include <openvdb/tools/Interpolation.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <mutex>
#include <optional>
#include <random>
#include <thread>
#include <tuple>
#include <unordered_map>

#if defined(__AVX512F__) && defined(__AVX512DQ__)
#include <immintrin.h>
#define VOXLENS_RAY_PACKETS  // rays marched 16 to an AVX-512 vector (RayPackets)
#endif

namespace voxlens {

using openvdb::Coord;
using render_internal::TransferTable;
using openvdb::Vec3d;
using openvdb::Vec3s;

namespace {

constexpr int kBlock = 8;
constexpr int kTile = 16;

struct Range {
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  void add(float v) { lo = std::min(lo, v); hi = std::max(hi, v); }
  void add(const Range& r) { lo = std::min(lo, r.lo); hi = std::max(hi, r.hi); }
};

/// A straight ray, or a straight piece of a bent one, in the volume's index space: positions
/// origin + direction * t for t in [tEnter, tExit], where it is inside the sampled box
/// [0, dims-1]^3 (and inside its piece). t is index-space arc length along the whole ray, so
/// one sample lattice runs across the pieces; depthOffset + t * worldPerIndex is the depth.
struct RayFrame {
  Vec3d origin, direction;  // index space, unit direction
  Vec3d inverseDirection;   // 1 / direction per axis (infinite along axes the ray does not move)
  double worldPerIndex = 1.0;
  double depthOffset = 0.0;
  double tEnter = 0.0, tExit = -1.0;
};

/// The world-to-index map as one matrix, applied inline (the Transform's virtual maps cost more
/// per ray than the rest of the ray setup).
struct IndexMap {
  openvdb::Mat4d worldToIndex;
  explicit IndexMap(const openvdb::math::Transform& xform)
      : worldToIndex(xform.baseMap()->getAffineMap()->getMat4().inverse()) {}
};

/// The frame of the straight line origin + direction * t (index space, unit direction), clipped
/// to the box and to t in [tBegin, tEnd].
/// Narrows [t0, t1] to the parameters where the frame's line lies in the box [lo, hi]; t1 < t0
/// when it misses.
[[gnu::always_inline]] inline void clipToBox(const RayFrame& f, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1) {
  for (int a = 0; a < 3; ++a) {
    if (std::abs(f.direction[a]) < 1e-12) {
      if (f.origin[a] < lo[a] || f.origin[a] > hi[a]) t1 = -std::numeric_limits<double>::infinity();
      continue;
    }
    double ta = (lo[a] - f.origin[a]) * f.inverseDirection[a], tb = (hi[a] - f.origin[a]) * f.inverseDirection[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
}

[[gnu::always_inline]] inline RayFrame clippedFrame(const Vec3d& origin, const Vec3d& direction, double tBegin, double tEnd,
                                                   const Coord& dims) {
  RayFrame f;
  f.origin = origin;
  f.direction = direction;
  for (int a = 0; a < 3; ++a) f.inverseDirection[a] = 1.0 / f.direction[a];
  f.tEnter = tBegin;
  f.tExit = tEnd;
  clipToBox(f, Vec3d(0.0), (dims - Coord(1)).asVec3d(), f.tEnter, f.tExit);
  return f;
}

/// The lattice points k (at t = tStart + k * step) a march takes in a frame: [first, last], from
/// `from` on. The frame's ends are widened by a hair: an extra sample is exact, a lost one is not.
std::pair<long, long> latticeRange(const RayFrame& f, double tStart, double inverseStep, long from) {
  return {std::max({0L, from, long(std::ceil((f.tEnter - tStart) * inverseStep - 1e-6))}),
          long(std::floor((f.tExit - tStart) * inverseStep + 1e-6))};
}

/// A ray as the pieces render() marches: the straight ray of a pixel, or a lens ray bent at
/// t_min. Piece i holds the world points start + direction * (t - tFrom) for world parameter t
/// in [tFrom, tTo]; directions need not be unit.
struct RayPath {
  struct Piece {
    Vec3d start, direction;
    double tFrom, tTo;
  };
  Piece pieces[2];
  int count = 1;
  static RayPath straight(const Ray& ray) {
    RayPath path;
    path.pieces[0] = {ray.origin, ray.direction, 0.0, std::numeric_limits<double>::infinity()};
    return path;
  }
};

/// The index-space frames of a path's pieces, with one arc-length parameter over the whole path.
struct IndexPath {
  RayFrame frames[2];
  int count = 0;
  bool missesTheBox() const {
    for (int i = 0; i < count; ++i)
      if (frames[i].tExit >= frames[i].tEnter) return false;
    return true;
  }
  [[gnu::always_inline]] IndexPath(const RayPath& path, const IndexMap& map, const Coord& dims) : count(path.count) {
    double arc = 0.0;  // index arc length at the start of the piece
    for (int i = 0; i < count; ++i) {
      const RayPath::Piece& piece = path.pieces[i];
      const Vec3d start = map.worldToIndex.transform(piece.start);
      const Vec3d ahead = map.worldToIndex.transform3x3(piece.direction);
      const double length = ahead.length();  // index arc length per unit of t
      const double inverseLength = 1.0 / length;
      const Vec3d unit = ahead * inverseLength;
      const double arcEnd = arc + (piece.tTo - piece.tFrom) * length;
      frames[i] = clippedFrame(start - unit * arc, unit, arc, arcEnd, dims);
      frames[i].worldPerIndex = inverseLength;
      frames[i].depthOffset = piece.tFrom - arc * inverseLength;
      arc = arcEnd;
    }
  }
};

/// Deterministic per-pixel offset in [0, 1) for jittered first samples.
double pixelJitter(int x, int y) {
  std::uint32_t h = std::uint32_t(x) * 0x9E3779B1u ^ std::uint32_t(y) * 0x85EBCA77u;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  return double(h & 0xffffff) / double(0x1000000);
}

/// The 8 corner values of a trilinear cell (bit 0: +x, 1: +y, 2: +z) and a position in it.
struct Cell {
  float v[8];
  float ux = 0, uy = 0, uz = 0;

  static float lerp(float a, float b, float t) { return a + (b - a) * t; }
  [[gnu::always_inline]] float value() const {
    const float c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
    const float c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
    return lerp(lerp(c00, c10, uy), lerp(c01, c11, uy), uz);
  }
  /// The exact gradient of the trilinear interpolant (index space): it comes with the corners the
  /// value used, where central differences would need six more samples.
  [[gnu::always_inline]] Vec3s gradient() const {
    const float c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
    const float c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
    return Vec3s(lerp(lerp(v[1] - v[0], v[3] - v[2], uy), lerp(v[5] - v[4], v[7] - v[6], uy), uz),
                 lerp(c10 - c00, c11 - c01, uz), lerp(c01, c11, uy) - lerp(c00, c10, uy));
  }
  void setPosition(const Vec3d& p, int i, int j, int k) {
    ux = float(p.x() - i);
    uy = float(p.y() - j);
    uz = float(p.z() - k);
  }
};

/// A copy of the 9^3 values the cells of a candidate 8^3 block interpolate (the block and the
/// first layer of its upper neighbours), so samples need no tree lookups. Made when a ray first
/// needs it, in the candidate's place of one arena (Impl::valueArena), and kept for every later
/// transfer function: fresh memory costs page faults, and a preset animation changes the
/// transfer function every frame.
struct BlockValues {
  static constexpr int kSide = 9;
  static constexpr int kCount = kSide * kSide * kSide;  // index (x * 9 + y) * 9 + z
  std::atomic<int> state{0};  // 0 empty, 1 being filled, 2 ready
};

/// What rays need of a visible 8^3 block under the current transfer function, made on first
/// use: which of its 512 cells can be visible (bit y*8 + z of word x), and its values.
/// Ray packets gather its fields as 32-bit words.
struct VisibleBlock {
  static constexpr int kSide = BlockValues::kSide;
  std::atomic<int> state{0};  // 0 empty, 1 being filled, 2 ready
  int candidate = -1;         // which candidate block (Impl::candidates) it is
  std::uint64_t bits[8] = {};
  const float* values = nullptr;
  int valuesAt = 0;  // values - Impl::valueArena
  bool visible(int x, int y, int z) const { return (bits[x] >> ((y << 3) | z)) & 1u; }
  std::uint32_t groups = 0;  // bit (x/4)*4 + (y/4)*2 + z/4: some cell of that 4^3 group is visible
  bool groupEmpty(int x, int y, int z) const { return !((groups >> (((x >> 2) << 2) | ((y >> 2) << 1) | (z >> 2))) & 1u); }
  bool empty() const { return groups == 0; }
  const float* at(int x, int y, int z) const { return values + (x * kSide + y) * kSide + z; }
};

/// Ray parameter at which the ray leaves the box [lo, lo + size)^3 it is in.
double exitOfBox(const RayFrame& f, const Coord& lo, int size) {
  double exit = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (f.direction[a] == 0.0) continue;
    const double plane = f.direction[a] > 0.0 ? double(lo[a] + size) : double(lo[a]);
    exit = std::min(exit, (plane - f.origin[a]) * f.inverseDirection[a]);
  }
  return exit;
}

/// x^shininess for x in [0, 1], interpolated in a table made once per frame: a pow per shaded
/// sample was a tenth of the frame. Its error is under 1e-4 at the default shininess (24) and
/// 2e-3 at 128, before the specular coefficient; the reference shades through the same table.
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

/// v / |v|, or +x for the zero vector: Vec3::unitSafe(), but with this file's rounding (OpenVDB's
/// can come out of line from a file compiled with contraction) and inline.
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

/// What a ray has composited so far; it carries over from one piece of a ray to the next.
struct Composite {
  Rgba out;
  float depth = std::numeric_limits<float>::infinity();
  long lastSample = -1;  // lattice index of the last sample taken
  bool done = false;     // early termination
  std::uint64_t samples = 0;
};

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

/// Observes each visible sample (index position, depth, value, opacity, the weight it would add)
/// and says what to do with it.
struct NoObserver {
  SampleUse operator()(const Vec3d&, double, float, float, float) { return SampleUse::Composite; }
};

/// Front-to-back compositing of the lattice samples tStart + k * step that lie in a frame, one
/// lattice point per step(); RayPackets takes the same steps for 16 plain rays at once.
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

/// World gradient = (index-to-world Jacobian)^-T * index gradient.
openvdb::Mat3s gradientToWorld(const openvdb::math::Transform& xform) {
  const openvdb::Mat4d m = xform.baseMap()->getAffineMap()->getMat4();
  return openvdb::Mat3s(m.getMat3().inverse());  // OpenVDB's row-vector convention: this is J^-T
}

ShadingFrame shadingFrame(const openvdb::Mat3s& toWorld, const Vec3d& rayDirection, const Shading& shading,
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

/// Renders every pixel over 16x16 screen tiles in parallel: each tile makes its own state once
/// (samplers, accessors, counters) and calls shadeTile(state, x0, y0, x1, y1) for its pixels
/// [x0, x1) x [y0, y1), so that neighbouring rays share warm caches.
template <typename MakeState, typename ShadeTile>
bool forEachTile(int width, int height, const std::atomic<bool>* cancel, const MakeState& makeState,
                 const ShadeTile& shadeTile) {
  const int tilesX = (width + kTile - 1) / kTile, tilesY = (height + kTile - 1) / kTile;
  std::atomic<bool> stopped{false};
  tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
    if (cancel && cancel->load(std::memory_order_relaxed)) {
      stopped = true;
      return;
    }
    auto state = makeState();
    const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
    shadeTile(state, x0, y0, std::min(x0 + kTile, width), std::min(y0 + kTile, height));
  });
  return !stopped;
}

/// The tile shader of forEachTile that calls shadePixel(state, x, y) for each pixel.
template <typename ShadePixel>
auto eachPixel(const ShadePixel& shadePixel) {
  return [&shadePixel](auto& state, int x0, int y0, int x1, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) shadePixel(state, x, y);
  };
}

int scaled(int size, double scale) { return std::max(1, int(std::lround(size * scale))); }

}  // namespace

void validateRenderSettings(const RenderSettings& s) {
  if (s.width <= 0 || s.height <= 0 || s.width > 16384 || s.height > 16384)
    throw Error("--size " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                ": image sides must be 1..16384 pixels");
  if (!(s.step > 0.0) || s.step > 16.0) throw Error("--step must be in (0, 16] voxels");
  if (!(s.resolutionScale > 0.0) || s.resolutionScale > 1.0) throw Error("resolution scale must be in (0, 1]");
  if (!(s.earlyTermination > 0.0f) || s.earlyTermination > 1.0f) throw Error("early termination must be in (0, 1]");
}

/// The 8^3 blocks of a skip map's box, which rays leap through. Entry e >= 0 is the slot of a
/// block that can be visible. Entry -d (d >= 1) says that no such block lies within Chebyshev
/// distance d - 1 of this one, so a ray in it can leap to the exit of that cube of blocks. Dense
/// over the box of the visible blocks: 4 bytes per 512 voxels. A block later found empty
/// becomes -1 in place; the distances around it then understate the empty space, which stays
/// exact. Visible blocks spread over a box of more than kMostEntries blocks (a 2048^3 voxel
/// cube) get only a table of their slots, and rays step block by block between them.
class BlockField {
 public:
  static constexpr std::size_t kMostEntries = std::size_t(1) << 24;

  /// The field of `blocks` (block coordinates: voxel / 8), block i holding slot i.
  void build(const std::vector<Coord>& blocks) {
    openvdb::CoordBBox box;
    for (const Coord& b : blocks) box.expand(b);
    lo_ = box.min();
    size_ = blocks.empty() ? Coord(0) : box.dim();
    const std::size_t count = std::size_t(size_.x()) * std::size_t(size_.y()) * std::size_t(size_.z());
    sparseSlots_.clear();
    sparse_ = count > kMostEntries;
    if (sparse_) {
      for (std::size_t slot = 0; slot < blocks.size(); ++slot) sparseSlots_.emplace(blocks[slot], int(slot));
      return;
    }
    distance_.assign(count, std::numeric_limits<int>::max() / 2);
    for (const Coord& b : blocks) distance_[index(b)] = 0;
    chessboardDistances();
    if (count > capacity_) {  // reused: fresh memory costs page faults on every transfer function
      entries_ = std::make_unique<std::atomic<int>[]>(count);
      capacity_ = count;
    }
    for (std::size_t i = 0; i < count; ++i) entries_[i].store(-distance_[i], std::memory_order_relaxed);
    for (std::size_t slot = 0; slot < blocks.size(); ++slot) entries_[index(blocks[slot])].store(int(slot), std::memory_order_relaxed);
  }

  /// The entry of a block; blocks outside the box are -1 (empty, nothing known beyond).
  [[gnu::always_inline]] int entry(const Coord& block) const {
    if (!inside(block)) return -1;
    if (__builtin_expect(sparse_, false)) return sparseEntry(block);
    return entries_[index(block)].load(std::memory_order_relaxed);
  }
  /// Const: frames change what rays leap over, not what they show.
  void markEmpty(const Coord& block) const {
    if (!sparse()) entries_[index(block)].store(-1, std::memory_order_relaxed);
  }

  /// The box in index space: [lo, hi) voxels.
  Vec3d voxelLo() const { return Vec3d(lo_.asVec3d()) * double(kBlock); }
  Vec3d voxelHi() const { return Vec3d((lo_ + size_).asVec3d()) * double(kBlock); }

  /// Whether only a table of slots is kept (the entries below do not exist).
  bool sparse() const { return sparse_; }
  /// The dense entries for lookups many at a time: block lo + (x, y, z) at (x * size.y + y) *
  /// size.z + z.
  const std::atomic<int>* entryData() const { return entries_.get(); }
  const Coord& blockLo() const { return lo_; }
  const Coord& blockSize() const { return size_; }

 private:
  /// Out of line: inlined, the table's lookup slows every frame by 5 to 10%.
  [[gnu::noinline]] int sparseEntry(const Coord& block) const {
    const auto it = sparseSlots_.find(block);
    return it == sparseSlots_.end() ? -1 : it->second;
  }
  bool inside(const Coord& block) const {
    const Coord at = block - lo_;
    return unsigned(at.x()) < unsigned(size_.x()) && unsigned(at.y()) < unsigned(size_.y()) &&
           unsigned(at.z()) < unsigned(size_.z());
  }
  std::size_t index(const Coord& block) const {
    const Coord at = block - lo_;
    return (std::size_t(at.x()) * std::size_t(size_.y()) + std::size_t(at.y())) * std::size_t(size_.z()) + std::size_t(at.z());
  }
  /// Chessboard distances to the zero entries: the two-pass chamfer over the 26 neighbours is
  /// exact for this metric. Each pass takes a row's 9 neighbours in the previous rows at once
  /// (independent, so vectorised), then sweeps the row for its own neighbour.
  void chessboardDistances() {
    const int nx = size_.x(), ny = size_.y(), nz = size_.z();
    int* d = distance_.data();
    const auto relaxFrom = [nz](int* row, const int* from) {
      for (int z = 0; z < nz; ++z) {
        int nearest = from[z];
        if (z > 0) nearest = std::min(nearest, from[z - 1]);
        if (z + 1 < nz) nearest = std::min(nearest, from[z + 1]);
        row[z] = std::min(row[z], nearest + 1);
      }
    };
    const auto rowAt = [&](int x, int y) { return d + (std::size_t(x) * std::size_t(ny) + std::size_t(y)) * std::size_t(nz); };
    for (int x = 0; x < nx; ++x)
      for (int y = 0; y < ny; ++y) {
        int* row = rowAt(x, y);
        if (x > 0)
          for (int dy = -1; dy <= 1; ++dy)
            if (y + dy >= 0 && y + dy < ny) relaxFrom(row, rowAt(x - 1, y + dy));
        if (y > 0) relaxFrom(row, rowAt(x, y - 1));
        for (int z = 1; z < nz; ++z) row[z] = std::min(row[z], row[z - 1] + 1);
      }
    for (int x = nx - 1; x >= 0; --x)
      for (int y = ny - 1; y >= 0; --y) {
        int* row = rowAt(x, y);
        if (x + 1 < nx)
          for (int dy = -1; dy <= 1; ++dy)
            if (y + dy >= 0 && y + dy < ny) relaxFrom(row, rowAt(x + 1, y + dy));
        if (y + 1 < ny) relaxFrom(row, rowAt(x, y + 1));
        for (int z = nz - 2; z >= 0; --z) row[z] = std::min(row[z], row[z + 1] + 1);
      }
  }

  Coord lo_{0}, size_{0};
  bool sparse_ = false;  // the box is too large: sparseSlots_ instead of the entries
  std::unordered_map<Coord, int, CoordHash> sparseSlots_;
  std::vector<int> distance_;  // scratch of build(), kept for its memory
  std::unique_ptr<std::atomic<int>[]> entries_;
  std::size_t capacity_ = 0;
};

/// Empty-space skipping under one visibility table: the 8^3 blocks that can be visible (their
/// field, for leaping and slot lookups) and each slot's cell mask, made when a ray first needs
/// it. A third of the blocks the value ranges let through turn out to have no visible cell once
/// their masks are made; they leave the field then, which saved 6 to 14% of a 1280x720 frame of
/// the bag.
struct SkipMap {
  std::unique_ptr<TransferTable> visibility;  // step 1: whether an opacity is zero does not depend on the step
  BlockField field;
  std::unique_ptr<VisibleBlock[]> visibleBlocks;
  std::size_t slots = 0;            // visible blocks: the first `slots` of visibleBlocks
  std::size_t visibleCapacity = 0;  // size of visibleBlocks' allocation, reused while it suffices
  mutable std::atomic<int> foundEmpty{0};  // masks made that have no visible cell
  bool skipAll = false;   // nothing visible at all
  bool skipNone = false;  // the background itself is visible: march everything
  /// Whether the cells it rules out stay clear when a view hides some of their voxels (they
  /// then hold the background): TransferTable::clearTowards.
  bool exactUnderViews = true;

  /// Whether skipping what it rules out is exact for a frame with these settings.
  bool exactFor(const RenderSettings& settings) const {
    return !skipNone && (!settings.view.mask || !settings.view.cutAway || exactUnderViews);
  }
};

struct Raycaster::Impl {
  openvdb::FloatGrid::ConstPtr grid;
  Coord dims;
  float background;
  float valueLo, valueHi;  // range of every value a sample can interpolate
  /// Every block whose samples can see a stored value, with the range of values they interpolate.
  std::vector<std::pair<Coord, Range>> candidates;
  SkipMap skip;  // under the current transfer function

  /// Fills a skip map for a visibility table, over the candidate blocks that meet `within`
  /// (index space; none: all of them).
  void buildSkipMap(SkipMap& map, std::unique_ptr<TransferTable> visibility,
                    const std::optional<openvdb::CoordBBox>& within = std::nullopt) const {
    map.visibility = std::move(visibility);
    map.skipNone = (*map.visibility)(background).a > 0.0f;
    map.exactUnderViews = map.visibility->clearTowards(background);
    std::vector<int> visible;
    std::vector<Coord> visibleBlocks;
    for (size_t i = 0; i < candidates.size(); ++i) {
      const auto& [origin, range] = candidates[i];
      if (within && !within->hasOverlap(openvdb::CoordBBox::createCube(origin, kBlock))) continue;
      if (map.visibility->maxOpacity(range.lo, range.hi) > 0.0f) {
        visible.push_back(int(i));
        visibleBlocks.push_back(blockOf(origin));
      }
    }
    map.field.build(visibleBlocks);
    if (visible.size() > map.visibleCapacity) {
      map.visibleBlocks = std::make_unique<VisibleBlock[]>(visible.size());
      map.visibleCapacity = visible.size();
    }
    for (size_t slot = 0; slot < visible.size(); ++slot) {
      VisibleBlock& block = map.visibleBlocks[slot];
      block.state.store(0, std::memory_order_relaxed);
      block.candidate = visible[slot];
      std::fill(std::begin(block.bits), std::end(block.bits), 0);
      block.groups = 0;
      block.values = nullptr;
    }
    map.slots = visible.size();
    map.skipAll = !map.skipNone && visible.empty();
    map.foundEmpty = 0;
  }
  /// The skip map of a lens' focus sphere (FrameTracer): visible values and those in (lo, hi)
  /// over the candidate blocks that meet `within`. Kept for the next frame whose sphere lifts the
  /// same values over the same blocks, so that the masks its rays made serve a lens at rest,
  /// its refinement and its opening animation (they were 3% of a lens frame of the bag).
  std::shared_ptr<SkipMap> sphereSkipMap(float lo, float hi, const openvdb::CoordBBox& within) const {
    const std::lock_guard<std::mutex> lock(sphereMutex);
    if (!sphere.map || sphere.lo != lo || sphere.hi != hi || sphere.within != within) {
      auto map = std::make_shared<SkipMap>();
      buildSkipMap(*map, std::make_unique<TransferTable>(skip.visibility->liftedOver(lo, hi)), within);
      sphere = SphereMap{std::move(map), lo, hi, within};
    }
    return sphere.map;
  }
  struct SphereMap {
    std::shared_ptr<SkipMap> map;
    float lo = 0.0f, hi = 0.0f;
    openvdb::CoordBBox within;
  };
  mutable SphereMap sphere;  // the last one made; dropped with the transfer function
  mutable std::mutex sphereMutex;

  /// The block (voxel / 8) a voxel lies in.
  static Coord blockOf(const Coord& voxel) { return Coord(voxel.x() >> 3, voxel.y() >> 3, voxel.z() >> 3); }

  /// Values of every candidate block, made on first use (BlockValues): candidate c's lie at
  /// valueArena + c * BlockValues::kCount. The arena is left uninitialised, so only the pages of
  /// blocks that rays have read take memory.
  std::unique_ptr<BlockValues[]> candidateValues;
  std::unique_ptr<float[]> valueArena;
  bool arenaIndexFits = false;  // whether offsets into the arena fit 32 bits (RayPackets gathers)

  /// Waits for or claims the making of a lazily made record: true if the caller makes it.
  static bool claim(std::atomic<int>& state) {
    if (state.load(std::memory_order_acquire) == 2) return false;
    int expected = 0;
    if (state.compare_exchange_strong(expected, 1)) return true;
    while (state.load(std::memory_order_acquire) != 2) std::this_thread::yield();
    return false;
  }

  const float* valuesOf(int candidate) const {
    BlockValues& block = candidateValues[size_t(candidate)];
    float* values = valueArena.get() + size_t(candidate) * BlockValues::kCount;
    if (claim(block.state)) {
      copyValues(candidates[size_t(candidate)].first, values);
      block.state.store(2, std::memory_order_release);
    }
    return values;
  }

  /// A visible block's cells and values: a cell is visible iff the table gives some opacity to
  /// the range of its 8 corners, which holds every value interpolated in it.
  [[gnu::always_inline]] const VisibleBlock& visibleBlock(const SkipMap& map, int slot) const {
    VisibleBlock& block = map.visibleBlocks[size_t(slot)];
    if (block.state.load(std::memory_order_acquire) != 2) make(block, map);
    return block;
  }
  [[gnu::noinline]] void make(VisibleBlock& block, const SkipMap& map) const {
    if (!claim(block.state)) return;
    const TransferTable& visibility = *map.visibility;
    constexpr int n = VisibleBlock::kSide;
    block.values = valuesOf(block.candidate);
    if (arenaIndexFits) block.valuesAt = int(block.values - valueArena.get());
    // Corner ranges of the 8^3 cells, one axis at a time (a cell's range is that of its 2^3 corners).
    const float* v = block.values;
    float lo[8 * 9 * 9], hi[8 * 9 * 9];  // reduced along x: index (x * 9 + y) * 9 + z
    for (int x = 0; x < 8; ++x)
      for (int yz = 0; yz < n * n; ++yz) {
        const float a = v[x * n * n + yz], b = v[(x + 1) * n * n + yz];
        lo[x * n * n + yz] = std::min(a, b);
        hi[x * n * n + yz] = std::max(a, b);
      }
    for (int x = 0; x < 8; ++x)
      for (int y = 0; y < 8; ++y)
        for (int z = 0; z < 8; ++z) {
          const int at = (x * n + y) * n + z;
          const float cellLo = std::min({lo[at], lo[at + 1], lo[at + n], lo[at + n + 1]});
          const float cellHi = std::max({hi[at], hi[at + 1], hi[at + n], hi[at + n + 1]});
          if (visibility.maxOpacity(cellLo, cellHi) > 0.0f) {
            block.bits[x] |= std::uint64_t(1) << ((y << 3) | z);
            block.groups |= (1u << (((x >> 2) << 2) | ((y >> 2) << 1) | (z >> 2)));
          }
        }
    block.state.store(2, std::memory_order_release);
    if (block.empty()) {
      map.field.markEmpty(blockOf(candidates[size_t(block.candidate)].first));
      map.foundEmpty.fetch_add(1, std::memory_order_relaxed);
    }
  }
  /// Offsets of a cell's corners (bit 0: +x, 1: +y, 2: +z) in a block's 9^3 values.
  static constexpr int kBrickCorner[8] = {0, 81, 9, 90, 1, 82, 10, 91};

  /// The 9^3 values from `origin` (index (x * 9 + y) * 9 + z): the block and the first layer of
  /// its upper neighbours, read from the 8 leaves (or tiles) they lie in.
  void copyValues(const Coord& origin, float* values) const {
    using LeafT = openvdb::FloatTree::LeafNodeType;
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(grid->tree());
    const float* leafValues[8];
    float tileValue[8];
    for (int c = 0; c < 8; ++c) {
      const Coord corner = origin.offsetBy((c & 1) * kBlock, ((c >> 1) & 1) * kBlock, ((c >> 2) & 1) * kBlock);
      const LeafT* leaf = acc.probeConstLeaf(corner);
      leafValues[c] = leaf ? leaf->buffer().data() : nullptr;
      tileValue[c] = leaf ? 0.0f : acc.getValue(corner);
    }
    constexpr int n = VisibleBlock::kSide;
    for (int x = 0; x < n; ++x)
      for (int y = 0; y < n; ++y)
        for (int z = 0; z < n; ++z) {
          const int c = (x >> 3) | ((y >> 3) << 1) | ((z >> 3) << 2);
          values[(x * n + y) * n + z] =
              leafValues[c] ? leafValues[c][LeafT::coordToOffset(Coord(x & 7, y & 7, z & 7))] : tileValue[c];
        }
  }
};

namespace {

/// Trilinear samples of the sparse grid. With a skip map, cells its visible blocks rule out are
/// skipped and corners come from the blocks' copies; without, from one leaf lookup when the cell
/// lies inside a leaf. Corners are kept while samples stay in the same cell.
class GridSampler {
 public:
  using LeafT = openvdb::FloatTree::LeafNodeType;
  using MaskAccessor = openvdb::tree::ValueAccessor<const openvdb::MaskTree, false>;
  GridSampler(const Raycaster::Impl& impl, const SkipMap* skip, const RenderSettings& settings)
      : impl_(impl), skip_(skip), useMasks_(skip != nullptr), values_(impl.grid->tree()) {
    if (settings.view.mask) {
      view_.emplace(settings.view.mask->tree());
      viewOnly_ = settings.view.only;
      cutAway_ = settings.view.cutAway;
    }
    if (settings.grey) grey_.emplace(settings.grey->tree());
  }

  [[gnu::always_inline]] bool at(const Vec3d& p, float& value) {
    const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
    if (i != cellIjk_[0] || j != cellIjk_[1] || k != cellIjk_[2]) {
      cellIjk_[0] = i;
      cellIjk_[1] = j;
      cellIjk_[2] = k;
      if (useMasks_) {
        visible_ = maskOf(i, j, k);
        if (visible_) {
          const float* corner = block_->at(i & 7, j & 7, k & 7);
          for (int c = 0; c < 8; ++c) cell_.v[c] = corner[Raycaster::Impl::kBrickCorner[c]];
        }
      } else {
        visible_ = true;
        fetchCorners(Coord(i, j, k));
      }
      if (visible_ && view_) {
        shownCorners_ = cornersOn(*view_, Coord(i, j, k), viewOnly_);
        visible_ = shownCorners_ != 0;
        // Hidden voxels hold the background, as if cut away: with their own values, the cells
        // round an erased object would still draw its outline.
        if (cutAway_)
          for (int c = 0; c < 8; ++c)
            if (!((shownCorners_ >> c) & 1u)) cell_.v[c] = impl_.background;
      }
      if (visible_ && grey_) greyCorners_ = cornersOn(*grey_, Coord(i, j, k), true);
    }
    if (!visible_) return false;
    cell_.setPosition(p, i, j, k);
    if ((view_ && shownCorners_ != 0xff) || greyCorners_) {
      // The view keeps or drops a sample, and the grey mask colours it, with its nearest voxel,
      // a corner of the cell.
      const int nearest = (cell_.ux >= 0.5f ? 1 : 0) | (cell_.uy >= 0.5f ? 2 : 0) | (cell_.uz >= 0.5f ? 4 : 0);
      if (!((shownCorners_ >> nearest) & 1u)) return false;
      greySample_ = (greyCorners_ >> nearest) & 1u;
    } else {
      greySample_ = false;
    }
    value = cell_.value();
    return true;
  }
  [[gnu::always_inline]] Vec3s gradient() const { return cell_.gradient(); }
  /// Whether the last sample at() gave is drawn grey.
  bool grey() const { return greySample_; }
  /// After at() returned false: where the ray leaves the empty region around that cell (an
  /// empty cube of blocks, block or 4^3 group), or -1 for a lone empty cell: stepping over it is
  /// cheaper than computing its exit. Inline for lone cells, the most frequent case.
  [[gnu::always_inline]] double emptyRegionExit(const RayFrame& f) const {
    if (block_ && !block_->groupEmpty(cellIjk_[0] & 7, cellIjk_[1] & 7, cellIjk_[2] & 7)) return -1.0;
    return emptyRegionExitOutOfLine(f);
  }

 private:
  [[gnu::noinline]] double emptyRegionExitOutOfLine(const RayFrame& f) const {
    if (!useMasks_) return -1.0;
    if (!block_) {
      // The cube of blocks around this one that the field says is empty (BlockField).
      const int radius = entry_ < 0 ? -entry_ - 1 : 0;
      return exitOfBox(f, blockOrigin_ - Coord(radius * kBlock), (2 * radius + 1) * kBlock);
    }
    if (block_->empty()) return exitOfBox(f, blockOrigin_, kBlock);
    return exitOfBox(f, Coord(cellIjk_[0] & ~3, cellIjk_[1] & ~3, cellIjk_[2] & ~3), 4);  // its empty 4^3 group
  }

  [[gnu::always_inline]] bool maskOf(int i, int j, int k) {
    const Coord origin(i & ~7, j & ~7, k & ~7);
    if (origin != blockOrigin_) {
      blockOrigin_ = origin;
      entry_ = skip_->field.entry(Raycaster::Impl::blockOf(origin));
      block_ = entry_ >= 0 ? &impl_.visibleBlock(*skip_, entry_) : nullptr;
    }
    return block_ && block_->visible(i & 7, j & 7, k & 7);
  }
  /// Bit c: whether corner c of the cell at ijk is on (on = true) or off (on = false) in a mask.
  static std::uint8_t cornersOn(MaskAccessor& mask, const Coord& ijk, bool on) {
    std::uint8_t corners = 0;
    if ((ijk.x() & 7) < 7 && (ijk.y() & 7) < 7 && (ijk.z() & 7) < 7) {
      // All 8 corners lie in one leaf or tile of the mask: one lookup, then its bits.
      using MaskLeaf = openvdb::MaskTree::LeafNodeType;
      if (const MaskLeaf* leaf = mask.probeConstLeaf(ijk)) {
        const auto& bits = leaf->getValueMask();
        const openvdb::Index at = MaskLeaf::coordToOffset(ijk);
        for (int c = 0; c < 8; ++c)
          if (bits.isOn(at + kLeafCorner[c]) == on) corners |= std::uint8_t(1u << c);
        return corners;
      }
      return mask.isValueOn(ijk) == on ? 0xff : 0;
    }
    for (int c = 0; c < 8; ++c)
      if (mask.isValueOn(ijk.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1)) == on) corners |= std::uint8_t(1u << c);
    return corners;
  }
  /// Offsets of a cell's corners (bit 0: +x, 1: +y, 2: +z) in a leaf: strides x 64, y 8, z 1.
  static constexpr openvdb::Index kLeafCorner[8] = {0, 64, 8, 72, 1, 65, 9, 73};
  void fetchCorners(const Coord& ijk) {
    const LeafT* leaf = values_.probeConstLeaf(ijk);
    if (leaf && (ijk.x() & 7) < 7 && (ijk.y() & 7) < 7 && (ijk.z() & 7) < 7) {
      const float* data = leaf->buffer().data() + LeafT::coordToOffset(ijk);
      for (int c = 0; c < 8; ++c) cell_.v[c] = data[kLeafCorner[c]];
    } else {
      for (int c = 0; c < 8; ++c) cell_.v[c] = values_.getValue(ijk.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
    }
  }

  const Raycaster::Impl& impl_;
  const SkipMap* skip_;
  bool useMasks_;
  // Unregistered accessors: registering one with the tree per ray costs a lock and an allocation.
  openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> values_;
  int cellIjk_[3] = {std::numeric_limits<int>::min(), 0, 0};
  bool visible_ = false;
  Cell cell_;
  Coord blockOrigin_{std::numeric_limits<int>::min()};
  int entry_ = -1;  // the block's BlockField entry
  const VisibleBlock* block_ = nullptr;
  std::optional<MaskAccessor> view_, grey_;
  bool viewOnly_ = false, cutAway_ = true;
  std::uint8_t shownCorners_ = 0xff, greyCorners_ = 0;
  bool greySample_ = false;
};

/// Trilinear samples of a dense array (x fastest), the brute-force reference.
class DenseSampler {
 public:
  DenseSampler(const std::vector<float>& dense, const Coord& dims, float background)
      : dense_(dense), dims_(dims), background_(background) {}
  bool at(const Vec3d& p, float& value) {
    const int i = int(std::floor(p.x())), j = int(std::floor(p.y())), k = int(std::floor(p.z()));
    for (int c = 0; c < 8; ++c) cell_.v[c] = voxel(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
    cell_.setPosition(p, i, j, k);
    value = cell_.value();
    return true;
  }
  Vec3s gradient() const { return cell_.gradient(); }
  bool grey() const { return false; }
  double emptyRegionExit(const RayFrame&) const { return -1.0; }  // the reference never skips

 private:
  float voxel(int i, int j, int k) const {
    if (i < 0 || j < 0 || k < 0 || i >= dims_.x() || j >= dims_.y() || k >= dims_.z()) return background_;
    return dense_[size_t(i) + size_t(dims_.x()) * (size_t(j) + size_t(dims_.y()) * size_t(k))];
  }
  const std::vector<float>& dense_;
  Coord dims_;
  float background_;
  Cell cell_;
};

#ifdef VOXLENS_RAY_PACKETS
// GCC 12 warns about its own intrinsics' deliberately undefined vectors (its bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

/// A ray as RayPackets marches it: the stretches of FrameTracer::forEachStretch() that it
/// marches, clipped to their skip maps' boxes, with one lattice from tStart over all of them.
struct PacketRay {
  struct Stretch {
    RayFrame frame;
    bool sphereMap = false;    // marched with the focus sphere's skip map, not the frame's
    bool focus = false;        // the lens' focus effects act on it
    double qa = 0, qb = 0, qc = 0;  // FocusEffects::along(): the squared distance to the centre
  };
  static constexpr int kMostStretches = 8;  // two pieces, each split into four by the sphere
  Stretch stretches[kMostStretches];
  int count = 0;
  double tStart = 0.0;
  ShadingFrame light;
};

/// Rays marched 16 at a time, one per lane of AVX-512 vectors. Each iteration takes one lattice
/// point of every live lane: the lanes whose cell is visible sample, shade and composite it,
/// the others leap out of their empty region, all without branches. One ray's march is a chain
/// of dependent, unpredictable steps that left the processor mostly idle; here each load is a
/// gather over 16 rays. A lane whose stretch ends takes the ray's next stretch, and then the
/// tile's next ray, so lanes do not wait for the longest ray of a packet.
///
/// Every lane computes what Marcher::step() computes, in the same precision and order: its
/// positions and leaps in double precision, its samples and shading in single, the focus
/// effects' exp and pow through the same library calls. Raycaster.cpp is compiled without
/// floating-point contraction, so the two round alike and a ray composites the same bits in a
/// packet as alone.
class RayPackets {
 public:
  static constexpr int kLanes = 16;

  /// Whether frames over these skip maps can be marched in packets: views and grey masks are
  /// left to GridSampler, and gathers address the values with 32-bit offsets.
  static bool handles(const Raycaster::Impl& impl, const SkipMap& map, const SkipMap* sphereMap,
                      const RenderSettings& settings) {
    return !map.field.sparse() && !(sphereMap && sphereMap->field.sparse()) && impl.arenaIndexFits &&
           !settings.view.mask && !settings.grey;
  }

  RayPackets(const Raycaster::Impl& impl, const SkipMap& map, const SkipMap* sphereMap, const TransferTable& table,
             const SpecularPower& power, const RenderSettings& settings, const openvdb::Mat3s& gradientToWorld,
             const FocusEffects* focus)
      : impl_(impl), maps_{&map, sphereMap}, table_(table), power_(power), settings_(settings),
        toWorld_(gradientToWorld), focus_(focus) {}

  /// Where a free lane's next ray is made (kept, so that rays need no fresh memory).
  PacketRay& ray(int lane) { return rays_[lane]; }
  /// Starts the ray made in a free lane at its first stretch with a lattice point; false if it
  /// has none (the lane stays free).
  bool start(int lane, int pixel) {
    const PacketRay& ray = rays_[lane];
    next_[lane] = 0;
    Lanes& l = lanes_;
    for (int a = 0; a < 3; ++a) {
      l.light[a][lane] = ray.light.light[a];
      l.halfway[a][lane] = ray.light.halfway[a];
      l.view[a][lane] = ray.light.view[a];
    }
    l.taken[lane] = -1;
    l.r[lane] = l.g[lane] = l.b[lane] = l.a[lane] = 0.0f;
    l.depth[lane] = std::numeric_limits<float>::infinity();
    l.samples[lane] = 0;
    pixel_[lane] = pixel;
    return resume(lane);
  }

  /// Moves a lane whose stretch ended to its ray's next stretch with a lattice point; false
  /// when the ray is done (opaque, or out of stretches).
  bool resume(int lane) {
    Lanes& l = lanes_;
    if (l.a[lane] >= settings_.earlyTermination) return false;
    const PacketRay& ray = rays_[lane];
    const double step = settings_.step;
    for (; next_[lane] < ray.count; ++next_[lane]) {
      const PacketRay::Stretch& s = ray.stretches[next_[lane]];
      const RayFrame& f = s.frame;
      auto [first, last] = latticeRange(f, ray.tStart, 1.0 / step, long(l.taken[lane]) + 1);
      // Marcher::step() also ends a march at the first point past tExit.
      while (last >= first && ray.tStart + double(last) * step > f.tExit + 1e-9) --last;
      if (last < first) continue;
      for (int a = 0; a < 3; ++a) {
        l.origin[a][lane] = f.origin[a];
        l.direction[a][lane] = f.direction[a];
        l.inverse[a][lane] = f.inverseDirection[a];
      }
      l.tStart[lane] = ray.tStart;
      l.depthOffset[lane] = f.depthOffset;
      l.worldPerIndex[lane] = f.worldPerIndex;
      l.qa[lane] = s.qa;
      l.qb[lane] = s.qb;
      l.qc[lane] = s.qc;
      l.k[lane] = int(first);
      l.last[lane] = int(last);
      const __mmask16 bit = __mmask16(1u << lane);
      sphereLanes_ = s.sphereMap ? sphereLanes_ | bit : sphereLanes_ & ~bit;
      focusLanes_ = s.focus ? focusLanes_ | bit : focusLanes_ & ~bit;
      ++next_[lane];
      return true;
    }
    return false;
  }

  /// What the ray in a lane composited.
  Composite result(int lane) const {
    const Lanes& l = lanes_;
    Composite acc;
    acc.out = Rgba{l.r[lane], l.g[lane], l.b[lane], l.a[lane]};
    acc.depth = l.depth[lane];
    acc.samples = std::uint64_t(l.samples[lane]);
    return acc;
  }
  int pixel(int lane) const { return pixel_[lane]; }

  /// Marches the `live` lanes until the stretches of kRefillAt of them (or of all) end; returns
  /// those. Lanes that end before wait idle: refilling one at a time, the calls cost more than
  /// the idle lanes (A/B at 1280x720: 185-189 ms with 8 at a time, 195-210 with one).
  static constexpr int kRefillAt = 8;
  __mmask16 march(__mmask16 live);

 private:
  /// The lanes' state, a vector of 16 per quantity.
  struct alignas(64) Lanes {
    double origin[3][kLanes], direction[3][kLanes], inverse[3][kLanes];  // the stretch's RayFrame
    double tStart[kLanes], depthOffset[kLanes], worldPerIndex[kLanes];
    double qa[kLanes], qb[kLanes], qc[kLanes];
    float light[3][kLanes], halfway[3][kLanes], view[3][kLanes];  // ShadingFrame
    int k[kLanes], last[kLanes];  // the lattice point to take, and the stretch's last one
    int taken[kLanes];            // the last lattice point taken (Composite::lastSample)
    float r[kLanes], g[kLanes], b[kLanes], a[kLanes], depth[kLanes];
    int samples[kLanes];
  };

  /// Makes the masks of the blocks that lanes `unmade` entered before any ray had used them.
  [[gnu::noinline]] void makeBlocks(const SkipMap& map, __m512i slots, __mmask16 unmade) const {
    alignas(64) int slot[kLanes];
    _mm512_store_si512(slot, slots);
    for (int lane = 0; lane < kLanes; ++lane)
      if ((unmade >> lane) & 1u) impl_.visibleBlock(map, slot[lane]);
  }

  /// f(x) for the lanes `lanes` of x, by the library call the single-ray march makes.
  template <typename F>
  [[gnu::noinline]] static __m512 eachLane(__m512 x, __mmask16 lanes, F f) {
    alignas(64) float v[kLanes];
    _mm512_store_ps(v, x);
    for (int lane = 0; lane < kLanes; ++lane)
      if ((lanes >> lane) & 1u) v[lane] = f(v[lane]);
    return _mm512_load_ps(v);
  }

  const Raycaster::Impl& impl_;
  const SkipMap* maps_[2];  // the frame's, and the focus sphere's (or none)
  const TransferTable& table_;
  const SpecularPower& power_;
  const RenderSettings& settings_;
  const openvdb::Mat3s toWorld_;
  const FocusEffects* focus_;
  Lanes lanes_;
  __mmask16 sphereLanes_ = 0, focusLanes_ = 0;  // lanes whose stretch has the sphere's map, its effects
  PacketRay rays_[kLanes];
  int next_[kLanes] = {};  // each lane's next stretch
  int pixel_[kLanes] = {};
};

namespace packet {

/// 16 doubles: lanes 0-7, then 8-15.
struct Doubles {
  __m512d lo, hi;
};
inline Doubles doublesAt(const double* p) { return {_mm512_load_pd(p), _mm512_load_pd(p + 8)}; }
inline Doubles broadcast(double v) { return {_mm512_set1_pd(v), _mm512_set1_pd(v)}; }
inline Doubles operator+(Doubles a, Doubles b) { return {_mm512_add_pd(a.lo, b.lo), _mm512_add_pd(a.hi, b.hi)}; }
inline Doubles operator-(Doubles a, Doubles b) { return {_mm512_sub_pd(a.lo, b.lo), _mm512_sub_pd(a.hi, b.hi)}; }
inline Doubles operator*(Doubles a, Doubles b) { return {_mm512_mul_pd(a.lo, b.lo), _mm512_mul_pd(a.hi, b.hi)}; }
inline Doubles operator/(Doubles a, Doubles b) { return {_mm512_div_pd(a.lo, b.lo), _mm512_div_pd(a.hi, b.hi)}; }
inline Doubles min(Doubles a, Doubles b) { return {_mm512_min_pd(a.lo, b.lo), _mm512_min_pd(a.hi, b.hi)}; }
inline Doubles max(Doubles a, Doubles b) { return {_mm512_max_pd(a.lo, b.lo), _mm512_max_pd(a.hi, b.hi)}; }
inline Doubles sqrt(Doubles a) { return {_mm512_sqrt_pd(a.lo), _mm512_sqrt_pd(a.hi)}; }
inline Doubles toDoubles(__m512i v) {
  return {_mm512_cvtepi32_pd(_mm512_castsi512_si256(v)), _mm512_cvtepi32_pd(_mm512_extracti64x4_epi64(v, 1))};
}
inline Doubles toDoubles(__m512 v) {
  return {_mm512_cvtps_pd(_mm512_castps512_ps256(v)), _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(v), 1)))};
}
inline Doubles floor(Doubles a) {
  return {_mm512_roundscale_pd(a.lo, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC),
          _mm512_roundscale_pd(a.hi, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC)};
}
inline Doubles ceil(Doubles a) {
  return {_mm512_roundscale_pd(a.lo, _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC),
          _mm512_roundscale_pd(a.hi, _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC)};
}
/// Integral doubles to ints (truncating), and doubles to floats (rounding to nearest).
inline __m512i toInts(Doubles a) {
  return _mm512_inserti64x4(_mm512_castsi256_si512(_mm512_cvttpd_epi32(a.lo)), _mm512_cvttpd_epi32(a.hi), 1);
}
inline __m512 toFloats(Doubles a) {
  return _mm512_insertf32x8(_mm512_castps256_ps512(_mm512_cvtpd_ps(a.lo)), _mm512_cvtpd_ps(a.hi), 1);
}
template <int Compare>
inline __mmask16 compare(Doubles a, Doubles b) {
  return __mmask16(_mm512_cmp_pd_mask(a.lo, b.lo, Compare) | (unsigned(_mm512_cmp_pd_mask(a.hi, b.hi, Compare)) << 8));
}
inline Doubles select(__mmask16 m, Doubles a, Doubles b) {  // m ? b : a
  return {_mm512_mask_mov_pd(a.lo, __mmask8(m), b.lo), _mm512_mask_mov_pd(a.hi, __mmask8(m >> 8), b.hi)};
}

inline __m512 lerp(__m512 a, __m512 b, __m512 t) { return _mm512_add_ps(a, _mm512_mul_ps(_mm512_sub_ps(b, a), t)); }
/// a0 * b0 + a1 * b1 + a2 * b2, in that order.
inline __m512 dot(__m512 a0, __m512 a1, __m512 a2, __m512 b0, __m512 b1, __m512 b2) {
  return _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(a0, b0), _mm512_mul_ps(a1, b1)), _mm512_mul_ps(a2, b2));
}
/// unitOrX() of the vectors (x, y, z), in place.
inline void unitOrX(__m512& x, __m512& y, __m512& z) {
  const __m512 lengthSquared = dot(x, y, z, x, y, z);
  const __mmask16 zero = _mm512_cmp_ps_mask(lengthSquared, _mm512_setzero_ps(), _CMP_EQ_OQ);
  const __m512 length = _mm512_sqrt_ps(lengthSquared);
  x = _mm512_mask_mov_ps(_mm512_div_ps(x, length), zero, _mm512_set1_ps(1.0f));
  y = _mm512_mask_mov_ps(_mm512_div_ps(y, length), zero, _mm512_setzero_ps());
  z = _mm512_mask_mov_ps(_mm512_div_ps(z, length), zero, _mm512_setzero_ps());
}

/// A skip map as gathers read it.
struct MapView {
  const void* entries = nullptr;  // BlockField::entryData()
  const void* blocks = nullptr;   // SkipMap::visibleBlocks
  __m512i lo[3], size[3], strideX, strideY;
  explicit MapView(const SkipMap& map) : entries(map.field.entryData()), blocks(map.visibleBlocks.get()) {
    const Coord fieldLo = map.field.blockLo(), fieldSize = map.field.blockSize();
    for (int a = 0; a < 3; ++a) {
      lo[a] = _mm512_set1_epi32(fieldLo[a]);
      size[a] = _mm512_set1_epi32(fieldSize[a]);
    }
    strideX = _mm512_set1_epi32(fieldSize.y() * fieldSize.z());
    strideY = _mm512_set1_epi32(fieldSize.z());
  }
};

/// What lanes found of their cells in a skip map: the field entry of the cell's block (-1
/// outside the field), whether it is a slot, the cell's visibility, and, where asked, the
/// block's 4^3 groups and where its values lie in the arena.
struct Cells {
  __m512i entry, groups, valuesAt;
  __mmask16 hasBlock, visible;
};

}  // namespace packet

__mmask16 RayPackets::march(__mmask16 live) {
  using namespace packet;
  // A VisibleBlock's fields as 32-bit words from the start of slot s's record, s * stride.
  constexpr int kWord = 4;
  static_assert(sizeof(VisibleBlock) % kWord == 0);
  const __m512i recordStride = _mm512_set1_epi32(int(sizeof(VisibleBlock) / kWord));
  const __m512i stateWord = _mm512_set1_epi32(int(offsetof(VisibleBlock, state) / kWord));
  const __m512i bitsWord = _mm512_set1_epi32(int(offsetof(VisibleBlock, bits) / kWord));
  const __m512i groupsWord = _mm512_set1_epi32(int(offsetof(VisibleBlock, groups) / kWord));
  const __m512i valuesWord = _mm512_set1_epi32(int(offsetof(VisibleBlock, valuesAt) / kWord));
  const MapView frameMap(*maps_[0]);
  const std::optional<MapView> sphereMap = maps_[1] ? std::optional<MapView>(*maps_[1]) : std::nullopt;
  const float* arena = impl_.valueArena.get();
  const __m512i one = _mm512_set1_epi32(1), three = _mm512_set1_epi32(3), seven = _mm512_set1_epi32(7);
  const __m512i zero = _mm512_setzero_si512(), minusOne = _mm512_set1_epi32(-1);
  const __m512 zerof = _mm512_setzero_ps(), onef = _mm512_set1_ps(1.0f);
  const Doubles step = broadcast(settings_.step), inverseStep = broadcast(1.0 / settings_.step);
  const Doubles leapSlack = broadcast(1e-9), infinity = broadcast(std::numeric_limits<double>::infinity());
  const __m512 earlyTermination = _mm512_set1_ps(settings_.earlyTermination);
  const __m512 tableLo = _mm512_set1_ps(table_.lo()), tableScale = _mm512_set1_ps(table_.scale());
  const __m512i tableLast = _mm512_set1_epi32(TransferTable::kEntries);
  const float* tableData = table_.data();
  const Shading& shading = settings_.shading;
  const __m512 ambient = _mm512_set1_ps(shading.ambient), diffuseK = _mm512_set1_ps(shading.diffuse),
               specularK = _mm512_set1_ps(shading.specular);
  const __m512 powerIntervals = _mm512_set1_ps(float(SpecularPower::kIntervals));
  const float* powerTable = power_.table();
  __m512 m[9];
  for (int i = 0; i < 9; ++i) m[i] = _mm512_set1_ps(toWorld_(i / 3, i % 3));

  Lanes& l = lanes_;
  const Doubles ox = doublesAt(l.origin[0]), oy = doublesAt(l.origin[1]), oz = doublesAt(l.origin[2]);
  const Doubles dx = doublesAt(l.direction[0]), dy = doublesAt(l.direction[1]), dz = doublesAt(l.direction[2]);
  const Doubles tStart = doublesAt(l.tStart);
  // Axes along which a ray moves (the others have no exit plane) and those it climbs.
  const Doubles zerod = broadcast(0.0);
  const __mmask16 movesX = compare<_CMP_NEQ_OQ>(dx, zerod), movesY = compare<_CMP_NEQ_OQ>(dy, zerod),
                  movesZ = compare<_CMP_NEQ_OQ>(dz, zerod);
  const __mmask16 upX = compare<_CMP_GT_OQ>(dx, zerod), upY = compare<_CMP_GT_OQ>(dy, zerod),
                  upZ = compare<_CMP_GT_OQ>(dz, zerod);
  const __m512i last = _mm512_load_si512(l.last);
  __m512i k = _mm512_load_si512(l.k), taken = _mm512_load_si512(l.taken), samples = _mm512_load_si512(l.samples);
  __m512 r = _mm512_load_ps(l.r), g = _mm512_load_ps(l.g), b = _mm512_load_ps(l.b), a = _mm512_load_ps(l.a);
  __m512 depth = _mm512_load_ps(l.depth);
  const __mmask16 sphereLanes = sphereLanes_, focusLanes = focus_ ? focusLanes_ : 0;

  __mmask16 ended = 0;
  while (live && __builtin_popcount(ended) < kRefillAt) {
    // The lattice point, its cell and the cell's block (GridSampler::at).
    const Doubles t = tStart + toDoubles(k) * step;
    const Doubles px = ox + dx * t, py = oy + dy * t, pz = oz + dz * t;
    const Doubles fx = floor(px), fy = floor(py), fz = floor(pz);
    const __m512i ix = toInts(fx), iy = toInts(fy), iz = toInts(fz);
    const __m512i cx = _mm512_srai_epi32(ix, 3), cy = _mm512_srai_epi32(iy, 3), cz = _mm512_srai_epi32(iz, 3);
    const __m512i bx = _mm512_and_si512(ix, seven), by = _mm512_and_si512(iy, seven), bz = _mm512_and_si512(iz, seven);
    const auto cellsIn = [&](const SkipMap& map, const MapView& view, __mmask16 lanes) {
      Cells c;
      const __m512i ax = _mm512_sub_epi32(cx, view.lo[0]), ay = _mm512_sub_epi32(cy, view.lo[1]),
                    az = _mm512_sub_epi32(cz, view.lo[2]);
      const __mmask16 inField = lanes & _mm512_cmplt_epu32_mask(ax, view.size[0]) &
                                _mm512_cmplt_epu32_mask(ay, view.size[1]) & _mm512_cmplt_epu32_mask(az, view.size[2]);
      const __m512i fieldIndex = _mm512_add_epi32(_mm512_mullo_epi32(ax, view.strideX),
                                                  _mm512_add_epi32(_mm512_mullo_epi32(ay, view.strideY), az));
      c.entry = _mm512_mask_i32gather_epi32(minusOne, inField, fieldIndex, view.entries, 4);
      c.hasBlock = _mm512_mask_cmpge_epi32_mask(inField, c.entry, zero);
      const __m512i record = _mm512_mullo_epi32(c.entry, recordStride);
      const __m512i state = _mm512_mask_i32gather_epi32(zero, c.hasBlock, _mm512_add_epi32(record, stateWord), view.blocks, 4);
      const __mmask16 unmade = _mm512_mask_cmpneq_epi32_mask(c.hasBlock, state, _mm512_set1_epi32(2));
      if (unmade) makeBlocks(map, c.entry, unmade);
      std::atomic_thread_fence(std::memory_order_acquire);  // a block's fields after its state
      // Cell (x, y, z) of a block is bit ((y & 3) << 3) | z of word 2x + y / 4 of its bits.
      const __m512i cellWord = _mm512_add_epi32(_mm512_add_epi32(record, bitsWord),
                                                _mm512_add_epi32(_mm512_slli_epi32(bx, 1), _mm512_srli_epi32(by, 2)));
      const __m512i cellBits = _mm512_mask_i32gather_epi32(zero, c.hasBlock, cellWord, view.blocks, 4);
      const __m512i cellBit = _mm512_or_si512(_mm512_slli_epi32(_mm512_and_si512(by, three), 3), bz);
      c.visible = _mm512_mask_test_epi32_mask(c.hasBlock, _mm512_srlv_epi32(cellBits, cellBit), one);
      c.valuesAt = c.visible ? _mm512_mask_i32gather_epi32(zero, c.visible, _mm512_add_epi32(record, valuesWord), view.blocks, 4)
                             : zero;
      const __mmask16 blankBlocks = c.hasBlock & ~c.visible;
      c.groups = blankBlocks ? _mm512_mask_i32gather_epi32(zero, blankBlocks, _mm512_add_epi32(record, groupsWord), view.blocks, 4)
                             : zero;
      return c;
    };
    Cells cells = cellsIn(*maps_[0], frameMap, live & ~sphereLanes);
    if (live & sphereLanes) {
      const __mmask16 in = live & sphereLanes;
      const Cells sphere = cellsIn(*maps_[1], *sphereMap, in);
      cells.entry = _mm512_mask_mov_epi32(cells.entry, in, sphere.entry);
      cells.groups = _mm512_mask_mov_epi32(cells.groups, in, sphere.groups);
      cells.valuesAt = _mm512_mask_mov_epi32(cells.valuesAt, in, sphere.valuesAt);
      cells.hasBlock = (cells.hasBlock & ~in) | sphere.hasBlock;
      cells.visible = (cells.visible & ~in) | sphere.visible;
    }
    const __mmask16 visible = cells.visible, hasBlock = cells.hasBlock;
    taken = _mm512_mask_mov_epi32(taken, live, k);
    __m512i next = _mm512_add_epi32(k, one);

    if (visible) {
      // The trilinear sample (Cell), its colour and opacity (TransferTable), the focus effects,
      // its shading (shade()) and compositing (Marcher::step()).
      const __m512i cellAt = _mm512_add_epi32(
          cells.valuesAt, _mm512_add_epi32(_mm512_mullo_epi32(bx, _mm512_set1_epi32(81)),
                                           _mm512_add_epi32(_mm512_mullo_epi32(by, _mm512_set1_epi32(9)), bz)));
      __m512 v[8];
      for (int c = 0; c < 8; ++c)
        v[c] = _mm512_mask_i32gather_ps(zerof, visible, _mm512_add_epi32(cellAt, _mm512_set1_epi32(Raycaster::Impl::kBrickCorner[c])),
                                        arena, 4);
      const __m512 ux = toFloats(px - fx), uy = toFloats(py - fy), uz = toFloats(pz - fz);
      const __m512 c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
      const __m512 c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
      const __m512 c0 = lerp(c00, c10, uy), c1 = lerp(c01, c11, uy);
      const __m512 value = lerp(c0, c1, uz);
      const __m512i entryIndex = _mm512_min_epi32(
          _mm512_max_epi32(_mm512_cvttps_epi32(_mm512_add_ps(_mm512_mul_ps(_mm512_sub_ps(value, tableLo), tableScale),
                                                              _mm512_set1_ps(0.5f))),
                           zero),
          tableLast);
      const __m512i entryAt = _mm512_slli_epi32(entryIndex, 2);
      __m512 cr = _mm512_mask_i32gather_ps(zerof, visible, entryAt, tableData, 4);
      __m512 cg = _mm512_mask_i32gather_ps(zerof, visible, _mm512_add_epi32(entryAt, one), tableData, 4);
      __m512 cb = _mm512_mask_i32gather_ps(zerof, visible, _mm512_add_epi32(entryAt, _mm512_set1_epi32(2)), tableData, 4);
      __m512 ca = _mm512_mask_i32gather_ps(zerof, visible, _mm512_add_epi32(entryAt, three), tableData, 4);
      __m512 lx = _mm512_load_ps(l.light[0]), ly = _mm512_load_ps(l.light[1]), lz = _mm512_load_ps(l.light[2]);
      __m512 hx = _mm512_load_ps(l.halfway[0]), hy = _mm512_load_ps(l.halfway[1]), hz = _mm512_load_ps(l.halfway[2]);
      __m512 specular = specularK;
      if (visible & focusLanes) {
        // FocusEffects: (1 - d_s) * openness of the sphere's look, by the distance to its centre.
        const FocusEffects& focus = *focus_;
        const Doubles ds = sqrt(max((doublesAt(l.qa) * t + doublesAt(l.qb)) * t + doublesAt(l.qc), zerod)) / broadcast(focus.radius);
        const __mmask16 inside = visible & focusLanes & compare<_CMP_LT_OQ>(ds, broadcast(1.0));
        const __m512 nearness = _mm512_maskz_mov_ps(inside, toFloats((broadcast(1.0) - ds) * broadcast(double(focus.openness))));
        const __mmask16 near = _mm512_mask_cmp_ps_mask(inside, nearness, zerof, _CMP_GT_OQ);
        const Doubles depthHere = doublesAt(l.depthOffset) + t * doublesAt(l.worldPerIndex);
        const __mmask16 lifted = focus.opacity ? near & compare<_CMP_GE_OQ>(depthHere, broadcast(focus.opacityFrom)) : 0;
        if (lifted) {
          // The opacity pulse Gamma around the focus' mean value, step-corrected.
          const __m512 unitAlpha = _mm512_mask_i32gather_ps(zerof, lifted, _mm512_add_epi32(entryAt, three),
                                                            focus.unitTable->data(), 4);
          const __m512 z = _mm512_div_ps(_mm512_sub_ps(value, _mm512_set1_ps(focus.mean)), _mm512_set1_ps(focus.sigma));
          const __mmask16 pulsed = _mm512_mask_cmp_ps_mask(lifted, _mm512_abs_ps(z), _mm512_set1_ps(3.0f), _CMP_LT_OQ);
          const __m512 exponent = _mm512_mul_ps(_mm512_mul_ps(_mm512_set1_ps(-0.5f), z), z);
          const __m512 pulse = _mm512_maskz_mov_ps(pulsed, eachLane(exponent, pulsed, [](float e) { return std::exp(e); }));
          const __m512 raised = _mm512_min_ps(_mm512_add_ps(unitAlpha, _mm512_mul_ps(nearness, pulse)), _mm512_set1_ps(0.999999f));
          const __mmask16 opaque = _mm512_mask_cmp_ps_mask(lifted, raised, zerof, _CMP_GT_OQ);
          const float stepPower = focus.step;
          const __m512 corrected = _mm512_sub_ps(
              onef, eachLane(_mm512_sub_ps(onef, raised), opaque, [stepPower](float x) { return std::pow(x, stepPower); }));
          ca = _mm512_mask_mov_ps(ca, lifted, _mm512_maskz_mov_ps(opaque, corrected));
        }
        if (focus.lighting && near) {
          // The lens' own light, blended in by nearness.
          const __m512 phi = _mm512_set1_ps(focus.phi);
          specular = _mm512_mask_add_ps(specular, near, specularK, _mm512_mul_ps(_mm512_sub_ps(phi, specularK), nearness));
          const __m512 far = _mm512_sub_ps(onef, nearness);
          __m512 nx = _mm512_add_ps(_mm512_mul_ps(_mm512_set1_ps(focus.lensLight[0]), nearness), _mm512_mul_ps(lx, far));
          __m512 ny = _mm512_add_ps(_mm512_mul_ps(_mm512_set1_ps(focus.lensLight[1]), nearness), _mm512_mul_ps(ly, far));
          __m512 nz = _mm512_add_ps(_mm512_mul_ps(_mm512_set1_ps(focus.lensLight[2]), nearness), _mm512_mul_ps(lz, far));
          unitOrX(nx, ny, nz);
          __m512 mx = _mm512_add_ps(nx, _mm512_load_ps(l.view[0]));
          __m512 my = _mm512_add_ps(ny, _mm512_load_ps(l.view[1]));
          __m512 mz = _mm512_add_ps(nz, _mm512_load_ps(l.view[2]));
          unitOrX(mx, my, mz);
          lx = _mm512_mask_mov_ps(lx, near, nx);
          ly = _mm512_mask_mov_ps(ly, near, ny);
          lz = _mm512_mask_mov_ps(lz, near, nz);
          hx = _mm512_mask_mov_ps(hx, near, mx);
          hy = _mm512_mask_mov_ps(hy, near, my);
          hz = _mm512_mask_mov_ps(hz, near, mz);
        }
      }
      const __mmask16 seen = _mm512_mask_cmp_ps_mask(visible, ca, zerof, _CMP_GT_OQ);
      const __mmask16 firstSeen = _mm512_mask_cmp_ps_mask(seen, depth, _mm512_set1_ps(std::numeric_limits<float>::infinity()),
                                                          _CMP_EQ_OQ);
      if (firstSeen)
        depth = _mm512_mask_mov_ps(depth, firstSeen, toFloats(doublesAt(l.depthOffset) + t * doublesAt(l.worldPerIndex)));
      if (shading.enabled && seen) {
        const __m512 gx = lerp(lerp(_mm512_sub_ps(v[1], v[0]), _mm512_sub_ps(v[3], v[2]), uy),
                               lerp(_mm512_sub_ps(v[5], v[4]), _mm512_sub_ps(v[7], v[6]), uy), uz);
        const __m512 gy = lerp(_mm512_sub_ps(c10, c00), _mm512_sub_ps(c11, c01), uz);
        const __m512 gz = _mm512_sub_ps(c1, c0);
        const __m512 wx = dot(m[0], m[1], m[2], gx, gy, gz), wy = dot(m[3], m[4], m[5], gx, gy, gz),
                     wz = dot(m[6], m[7], m[8], gx, gy, gz);
        const __m512 lengthSquared = dot(wx, wy, wz, wx, wy, wz);
        const __mmask16 shaded = _mm512_mask_cmp_ps_mask(seen, lengthSquared, _mm512_set1_ps(1e-12f), _CMP_GT_OQ);
        const __m512 inverseLength = _mm512_div_ps(onef, _mm512_sqrt_ps(lengthSquared));
        const __m512 diffuse = _mm512_mul_ps(_mm512_abs_ps(dot(wx, wy, wz, lx, ly, lz)), inverseLength);
        // SpecularPower's table.
        const __m512 cosine = _mm512_mul_ps(_mm512_abs_ps(dot(wx, wy, wz, hx, hy, hz)), inverseLength);
        const __m512 powerAt = _mm512_mul_ps(_mm512_min_ps(_mm512_max_ps(cosine, zerof), onef), powerIntervals);
        const __m512i powerIndex = _mm512_cvttps_epi32(powerAt);
        const __m512 p0 = _mm512_mask_i32gather_ps(zerof, shaded, powerIndex, powerTable, 4);
        const __m512 p1 = _mm512_mask_i32gather_ps(zerof, shaded, _mm512_add_epi32(powerIndex, one), powerTable, 4);
        const __m512 power =
            _mm512_add_ps(p0, _mm512_mul_ps(_mm512_sub_ps(p1, p0), _mm512_sub_ps(powerAt, _mm512_cvtepi32_ps(powerIndex))));
        const __m512 highlight = _mm512_mul_ps(specular, power);
        const __m512 lit = _mm512_add_ps(ambient, _mm512_mul_ps(diffuseK, diffuse));
        cr = _mm512_mask_add_ps(cr, shaded, _mm512_mul_ps(cr, lit), highlight);
        cg = _mm512_mask_add_ps(cg, shaded, _mm512_mul_ps(cg, lit), highlight);
        cb = _mm512_mask_add_ps(cb, shaded, _mm512_mul_ps(cb, lit), highlight);
      }
      const __m512 w = _mm512_mul_ps(_mm512_sub_ps(onef, a), ca);
      r = _mm512_mask_add_ps(r, seen, r, _mm512_mul_ps(w, cr));
      g = _mm512_mask_add_ps(g, seen, g, _mm512_mul_ps(w, cg));
      b = _mm512_mask_add_ps(b, seen, b, _mm512_mul_ps(w, cb));
      a = _mm512_mask_add_ps(a, seen, a, w);
      samples = _mm512_mask_add_epi32(samples, visible, samples, one);
    }

    // Lanes in an invisible cell leap out of its empty region: the empty cube of blocks around
    // a block without a slot, a block found empty, or the cell's empty 4^3 group; a lone empty
    // cell is only stepped over (GridSampler::emptyRegionExit).
    const __mmask16 blank = live & ~visible;
    if (blank) {
      const __mmask16 noBlock = blank & ~hasBlock;
      const __mmask16 emptyBlock = _mm512_mask_cmpeq_epi32_mask(blank & hasBlock, cells.groups, zero);
      const __m512i groupBit = _mm512_or_si512(
          _mm512_slli_epi32(_mm512_srli_epi32(bx, 2), 2),
          _mm512_or_si512(_mm512_slli_epi32(_mm512_srli_epi32(by, 2), 1), _mm512_srli_epi32(bz, 2)));
      const __mmask16 emptyGroup =
          _mm512_mask_testn_epi32_mask(blank & hasBlock & ~emptyBlock, _mm512_srlv_epi32(cells.groups, groupBit), one);
      const __mmask16 leaps = noBlock | emptyBlock | emptyGroup;
      if (leaps) {
        // Boxes [lo, lo + size)^3 (exitOfBox): groups of 4, blocks of 8, cubes of 2r + 1 blocks.
        const __mmask16 ofBlocks = noBlock | emptyBlock;
        const __m512i radius = _mm512_maskz_max_epi32(noBlock, _mm512_sub_epi32(minusOne, cells.entry), zero);
        const __m512i size = _mm512_mask_mov_epi32(_mm512_set1_epi32(4), ofBlocks,
                                                   _mm512_slli_epi32(_mm512_add_epi32(_mm512_slli_epi32(radius, 1), one), 3));
        const auto axisExit = [&](__m512i i, __m512i c, __mmask16 up, __mmask16 moves, Doubles origin, const double* inverse) {
          const __m512i lo = _mm512_mask_mov_epi32(_mm512_andnot_si512(three, i), ofBlocks,
                                                   _mm512_slli_epi32(_mm512_sub_epi32(c, radius), 3));
          const Doubles plane = toDoubles(_mm512_mask_add_epi32(lo, up, lo, size));
          return select(moves, infinity, (plane - origin) * doublesAt(inverse));
        };
        const Doubles exit = min(min(min(infinity, axisExit(ix, cx, upX, movesX, ox, l.inverse[0])),
                                     axisExit(iy, cy, upY, movesY, oy, l.inverse[1])),
                                 axisExit(iz, cz, upZ, movesZ, oz, l.inverse[2]));
        // The first lattice point past the exit; past the stretch's last one is as good as any.
        const Doubles beyond = min(ceil((exit - tStart) * inverseStep - leapSlack), toDoubles(_mm512_add_epi32(last, one)));
        const __mmask16 ahead = leaps & compare<_CMP_GT_OQ>(exit, t);
        next = _mm512_mask_max_epi32(next, ahead, next, toInts(beyond));
      }
    }
    k = _mm512_mask_mov_epi32(k, live, next);
    const __mmask16 ending =
        _mm512_mask_cmpgt_epi32_mask(live, k, last) | _mm512_mask_cmp_ps_mask(live, a, earlyTermination, _CMP_GE_OQ);
    ended |= ending;
    live &= __mmask16(~ending);
  }
  _mm512_store_si512(l.k, k);
  _mm512_store_si512(l.taken, taken);
  _mm512_store_si512(l.samples, samples);
  _mm512_store_ps(l.r, r);
  _mm512_store_ps(l.g, g);
  _mm512_store_ps(l.b, b);
  _mm512_store_ps(l.a, a);
  _mm512_store_ps(l.depth, depth);
  return ended;
}
#pragma GCC diagnostic pop
#endif

/// The lens for one frame (Lens.h): the bent rays of its disc and its focus sphere.
class LensFrame {
 public:
  LensFrame(const LensParams& lens, const RayGenerator& rays, const Vec3d& eye, double pixelScale)
      : rays_(rays), eye_(eye), alpha_(lens.alpha), beta_(lens.beta), tMin_(lens.tMin), rotation_(lens.axisRotation) {
    planeCenter_ = rays.planePoint(lens.center.x() * pixelScale, lens.center.y() * pixelScale);
    axis_ = planeCenter_.unitSafe();
    radius_ = lens.radius * pixelScale * rays.planeUnitsPerPixel();
    focusCenter = eye + axis_ * tMin_;
    focusRadius = tMin_ * radius_ / planeCenter_.length();  // the lens radius carried to depth t_min
  }

  const Vec3d& axis() const { return axis_; }

  /// Whether the lens bends the ray of pixel (px, py): whether it lies inside the disc.
  bool bends(double px, double py) const { return discOffset(px, py).lengthSqr() < 1.0; }

  RayPath path(const Ray& straight, double px, double py) const {
    const Vec3d w = discOffset(px, py);
    const double g = w.lengthSqr();  // s^2, the border blend
    if (g >= 1.0) return RayPath::straight(straight);
    const Vec3d& d = straight.direction;
    const Vec3d gathered = axis_ * (1.0 - alpha_) + d * alpha_;
    const Vec3d before = gathered * (1.0 - g) + d * g;
    const Vec3d fan = rotation_.rotateVector(gathered + w * beta_);
    const Vec3d after = fan * (1.0 - g) + d * g;
    RayPath path;
    path.count = 2;
    path.pieces[0] = {eye_, before, 0.0, tMin_};
    path.pieces[1] = {eye_ + before * tMin_, after, tMin_, std::numeric_limits<double>::infinity()};
    return path;
  }

  Vec3d focusCenter;
  double focusRadius = 0.0;

 private:
  /// Pixel (px, py) on the image plane, from the disc's centre, of unit length at the rim.
  Vec3d discOffset(double px, double py) const { return (rays_.planePoint(px, py) - planeCenter_) / radius_; }

  const RayGenerator& rays_;
  Vec3d eye_, planeCenter_, axis_;
  double radius_ = 0.0;  // on the image plane at unit distance
  double alpha_, beta_, tMin_;
  openvdb::math::Quatd rotation_;
};

/// Mean and standard deviation of the values at 150 random points (fixed seed) of the half of a
/// world sphere that lies beyond its centre along `axis`, over the points visible under
/// `visibility`; none when no point is visible.
std::optional<std::pair<float, float>> focusStatistics(const openvdb::FloatGrid& grid, const TransferTable& visibility,
                                                       const Vec3d& center, double radius, const Vec3d& axis,
                                                       float valueSpan) {
  std::mt19937 random(150);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  // The sampler keeps a reference to its accessor: the accessor must outlive it.
  const openvdb::FloatGrid::ConstAccessor accessor = grid.getConstAccessor();
  openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler> sampler(accessor,
                                                                                                     grid.transform());
  std::vector<float> visible;
  for (int taken = 0; taken < 150;) {
    Vec3d q(unit(random), unit(random), unit(random));
    if (q.lengthSqr() > 1.0) continue;
    if (q.dot(axis) < 0.0) q = -q;
    ++taken;
    const float v = sampler.wsSample(center + q * radius);
    if (visibility(v).a > 0.0f) visible.push_back(v);
  }
  if (visible.empty()) return std::nullopt;
  double sum = 0.0, squares = 0.0;
  for (float v : visible) sum += v;
  const double mean = sum / double(visible.size());
  for (float v : visible) squares += (v - mean) * (v - mean);
  const double sigma = std::sqrt(squares / double(visible.size()));
  return std::pair{float(mean), float(std::max(sigma, 1e-3 * double(valueSpan)))};
}

/// Everything one frame's rays share, and the tracing of one pixel's ray: its pieces (bent
/// inside the lens), each split where it crosses the lens' focus sphere, whose part is marched
/// without skipping because local opacity can make skipped cells visible.
class FrameTracer {
  const Raycaster::Impl& impl_;
  const RenderSettings& settings_;

 public:
  const int width, height;  // of the image, after the resolution scale

  FrameTracer(const Raycaster::Impl& impl, const TransferFunction& tf, const Camera& camera,
              const RenderSettings& settings)
      : impl_(impl), settings_(settings), width(scaled(settings.width, settings.resolutionScale)),
        height(scaled(settings.height, settings.resolutionScale)), rays_(camera, width, height),
        indexMap_(impl.grid->transform()), toWorld_(gradientToWorld(impl.grid->transform())),
        table_(tf, impl.valueLo, impl.valueHi, settings.step), specularPower_(settings.shading.shininess),
        skip_(settings.skipEmptySpace && impl.skip.exactFor(settings)) {
    blocksLeftOut_ = std::uint64_t(impl.skip.foundEmpty.load(std::memory_order_relaxed));
    if (settings.behind && (settings.behind->width != width || settings.behind->height != height))
      throw Error("the layer behind the volume must have the frame's size");
    if (!settings.lens || settings.lens->openness <= 0.0) return;
    if (settings.behind) throw Error("the lens cannot be combined with a surface layer yet");
    if (camera.orthographic) throw Error("the lens needs a perspective camera");
    validateLens(*settings.lens, settings.width, settings.height);
    const LensParams& lens = *settings.lens;
    lens_.emplace(lens, rays_, camera.eye(), double(width) / double(settings.width));
    if (lens_->focusRadius <= 0.0 || !(lens.localLighting || lens.localOpacity)) return;
    FocusEffects& focus = focus_.emplace();
    focus.indexToWorld = impl.grid->transform().baseMap()->getAffineMap()->getMat4();
    focus.center = lens_->focusCenter;
    focus.radius = lens_->focusRadius;
    focus.openness = float(lens.openness);
    focus.opacity = lens.localOpacity;
    focus.lighting = lens.localLighting && settings.shading.enabled;
    focus.unitTable = impl.skip.visibility.get();
    focus.step = float(settings.step);
    focus.opacityFrom = lens.tMin;
    if (const auto pulse = focusStatistics(*impl.grid, *impl.skip.visibility, focus.center, focus.radius, lens_->axis(),
                                           impl.valueHi - impl.valueLo))
      std::tie(focus.mean, focus.sigma) = *pulse;
    else
      focus.opacity = false;  // nothing in focus to make more opaque
    // The skip masks stay exact if the pulse only lifts values the transfer function already
    // shows. Otherwise the sphere gets a skip map of its own, over the blocks near it, where the
    // values the pulse lifts count as visible too.
    const float pulseLo = focus.mean - 3.0f * focus.sigma, pulseHi = focus.mean + 3.0f * focus.sigma;
    focusLifts_ = focus.opacity && !impl.skip.visibility->visibleThroughout(pulseLo, pulseHi);
    if (focusLifts_ && skip_) {
      focusSkip_ = impl.sphereSkipMap(pulseLo, pulseHi, focusBlocks());
      if (!focusSkip_->exactFor(settings)) focusSkip_.reset();  // march every cell of the sphere
    }
    focus.phi = float(lens.focusSpecular);
    focus.globalSpecular = settings.shading.specular;
    const Vec3d headlight = -lens_->axis();
    const Vec3d lensLight = settings.shading.lightDirection ? settings.shading.lightDirection->unitSafe() : headlight;
    focus.lensLight = Vec3s(lens.lightRotation.rotateVector(lensLight).unitSafe());
  }

  std::uint64_t blocksLeftOut() const { return blocksLeftOut_; }

  /// Whether no ray can see anything (nothing visible, no focus sphere to make it so).
  bool blank() const { return impl_.skip.skipAll && !(focus_ && focus_->opacity) && !settings_.behind; }

  /// A sampler over one skip map.
  struct Skipper {
    const SkipMap* map;
    GridSampler sampler;
  };
  struct Tile {
    Skipper plain, focus;  // focus: the focus sphere's own map, where it has one
    GridSampler unmasked;
  };
  Tile makeTile() {
    const SkipMap* focusMap = focusSkip_.get();
    return Tile{Skipper{&impl_.skip, GridSampler(impl_, &impl_.skip, settings_)},
                Skipper{focusMap, GridSampler(impl_, focusMap, settings_)},
                GridSampler(impl_, nullptr, settings_)};
  }

  template <typename Observer>
  Composite trace(Tile& tile, double px, double py, double jitter, Observer& observe) const {
    Composite acc;
    const Ray ray = rays_(px, py);
    const IndexPath path(lens_ ? lens_->path(ray, px, py) : RayPath::straight(ray), indexMap_, impl_.dims);
    if (path.missesTheBox() && !settings_.behind) return acc;  // rays around the volume: no shading frame
    const ShadingFrame light = shadingFrame(toWorld_, ray.direction, settings_.shading, specularPower_);
    double tStart;
    const bool onLayer = settings_.behind && px >= 0.0 && py >= 0.0 && px < width && py < height;
    const size_t pixel = onLayer ? size_t(py) * size_t(width) + size_t(px) : 0;
    const float surfaceDepth = onLayer ? settings_.behind->depth[pixel] : std::numeric_limits<float>::infinity();
    forEachStretch(path, surfaceDepth, jitter, tStart, [&](bool inSphereMap, const RayFrame& f, double t0, double t1, bool inFocus) {
      Skipper& skipper = inSphereMap ? tile.focus : tile.plain;
      if (inFocus)
        march(skipper, tile, f, t0, t1, tStart, light, focus_->along(f), observe, acc);
      else
        march(skipper, tile, f, t0, t1, tStart, light, NoFocus{}, observe, acc);
    });
    if (onLayer && !acc.done && std::isfinite(surfaceDepth)) {
      const Rgba& surface = settings_.behind->pixels[pixel];
      const float w = 1.0f - acc.out.a;
      acc.out = Rgba{acc.out.r + w * surface.r, acc.out.g + w * surface.g, acc.out.b + w * surface.b, acc.out.a + w * surface.a};
      if (std::isinf(acc.depth)) acc.depth = surfaceDepth;
    }
    return acc;
  }

  /// Traces the pixels [x0, x1) x [y0, y1), handing each composite to write(x, y, acc): in
  /// packets where the frame allows (inPackets()), else one ray after the other.
  template <typename Jitter, typename Write>
  void traceTile(Tile& tile, int x0, int y0, int x1, int y1, const Jitter& jitter, const Write& write) const {
#ifdef VOXLENS_RAY_PACKETS
    if (inPackets()) {
      std::unique_ptr<RayPackets>& packets = packets_.local();  // a thread's, for its tiles
      if (!packets)
        packets = std::make_unique<RayPackets>(impl_, impl_.skip, focusSkip_.get(), table_, specularPower_, settings_,
                                               toWorld_, focus_ ? &*focus_ : nullptr);
      return tracePackets(tile, *packets, x0, y0, x1, y1, jitter, write);
    }
#endif
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        NoObserver none;
        write(x, y, trace(tile, x + 0.5, y + 0.5, jitter(x, y), none));
      }
  }

 private:
#ifdef VOXLENS_RAY_PACKETS
  /// Whether rays are marched in packets: they skip empty space, no layer lies behind the
  /// volume, and RayPackets handles the frame.
  bool inPackets() const {
    return !settings_.behind && skip_ && !impl_.skip.skipAll &&
           RayPackets::handles(impl_, impl_.skip, focusSkip_.get(), settings_);
  }

  /// The ray of pixel (x, y) as a PacketRay: true, or false when some stretch of it is marched
  /// without a skip map (it is then traced alone).
  bool packetRay(int x, int y, double jitter, PacketRay& packet) const {
    const double px = x + 0.5, py = y + 0.5;
    const Ray ray = rays_(px, py);
    const IndexPath path(lens_ ? lens_->path(ray, px, py) : RayPath::straight(ray), indexMap_, impl_.dims);
    packet.count = 0;
    if (path.missesTheBox()) return true;
    bool alone = false;
    forEachStretch(path, std::numeric_limits<float>::infinity(), jitter, packet.tStart,
                   [&](bool inSphereMap, const RayFrame& f, double t0, double t1, bool inFocus) {
                     const SkipMap* map = inSphereMap ? focusSkip_.get() : &impl_.skip;
                     if (!map) {
                       alone = alone || std::min(f.tExit, t1) >= std::max(f.tEnter, t0);
                       return;
                     }
                     const RayFrame piece = stretch(f, t0, t1, *map);
                     if (piece.tExit < piece.tEnter) return;
                     PacketRay::Stretch& s = packet.stretches[packet.count++];
                     s.frame = piece;
                     s.sphereMap = inSphereMap;
                     s.focus = inFocus;
                     if (inFocus) std::tie(s.qa, s.qb, s.qc) = focus_->quadraticAlong(f);
                   });
    if (alone) return false;
    packet.light = shadingFrame(toWorld_, ray.direction, settings_.shading, specularPower_);
    return true;
  }

  /// traceTile() with RayPackets: the tile's pixels, row by row, go to the packet's lanes as
  /// they free up; those that must be traced alone are traced as they come.
  template <typename Jitter, typename Write>
  void tracePackets(Tile& tile, RayPackets& packets, int x0, int y0, int x1, int y1, const Jitter& jitter,
                    const Write& write) const {
    const int width = x1 - x0, count = width * (y1 - y0);
    int next = 0;  // the next pixel of the tile, row-major
    // Starts the tile's next ray that has a lattice point in a lane, writing those before it;
    // false when the tile has none left.
    const auto refill = [&](int lane) {
      for (; next < count; ++next) {
        const int x = x0 + next % width, y = y0 + next / width;
        const bool packed = packetRay(x, y, jitter(x, y), packets.ray(lane));
        if (packed && packets.start(lane, next)) {
          ++next;
          return true;
        }
        NoObserver none;
        write(x, y, packed ? Composite{} : trace(tile, x + 0.5, y + 0.5, jitter(x, y), none));
      }
      return false;
    };
    __mmask16 live = 0;
    for (int lane = 0; lane < RayPackets::kLanes; ++lane)
      if (refill(lane)) live |= __mmask16(1u << lane);
    while (live) {
      const __mmask16 ended = packets.march(live);
      for (int lane = 0; lane < RayPackets::kLanes; ++lane) {
        if (!((ended >> lane) & 1u) || packets.resume(lane)) continue;
        const int pixel = packets.pixel(lane);
        write(x0 + pixel % width, y0 + pixel / width, packets.result(lane));
        if (!refill(lane)) live &= __mmask16(~(1u << lane));
      }
    }
  }
#endif

  /// Where the frame's line crosses the focus sphere (world space), within the frame.
  bool focusInterval(const RayFrame& f, double& b0, double& b1) const {
    const Vec3d origin = focus_->indexToWorld.transform(f.origin) - focus_->center;
    const Vec3d direction = focus_->indexToWorld.transform3x3(f.direction);
    const double a = direction.lengthSqr(), b = origin.dot(direction), c = origin.lengthSqr() - focus_->radius * focus_->radius;
    const double discriminant = b * b - a * c;
    if (discriminant <= 0.0) return false;
    const double root = std::sqrt(discriminant);
    b0 = (-b - root) / a;
    b1 = (-b + root) / a;
    return b1 >= f.tEnter && b0 <= f.tExit;
  }

  /// Calls visit(inSphereMap, f, t0, t1, inFocus) for the stretches of a ray, in order: each
  /// piece, ended at a layer behind the volume (surfaceDepth), and split where it crosses the
  /// lens' focus sphere. A stretch [t0, t1] of frame f is marched with the sphere's skip map or
  /// the frame's, and with or without the focus effects. Sets tStart, where the lattice starts:
  /// where the ray enters, plus its jitter.
  template <typename Visit>
  void forEachStretch(const IndexPath& path, float surfaceDepth, double jitter, double& tStart, const Visit& visit) const {
    tStart = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < path.count; ++i) {
      RayFrame f = path.frames[i];
      if (std::isfinite(surfaceDepth)) f.tExit = std::min(f.tExit, (double(surfaceDepth) - f.depthOffset) / f.worldPerIndex);
      if (f.tExit < f.tEnter) continue;
      if (std::isnan(tStart)) tStart = f.tEnter + jitter * settings_.step;
      double b0, b1;
      if (focus_ && focusInterval(f, b0, b1)) {
        visit(false, f, f.tEnter, b0, false);
        // Local opacity acts from t_min on; where it can lift cells the skip masks rule out,
        // that part of the sphere is marched with the sphere's own skip map.
        const double opacityFrom = focusLifts_ ? (focus_->opacityFrom - f.depthOffset) / f.worldPerIndex : b1;
        visit(false, f, b0, std::min(b1, opacityFrom), true);
        if (opacityFrom < b1) visit(true, f, std::max(b0, opacityFrom), b1, true);
        visit(false, f, b1, f.tExit, false);
      } else {
        visit(false, f, f.tEnter, f.tExit, false);
      }
    }
  }

  /// The part [t0, t1] of frame f that a march over `map` covers (marching nothing outside
  /// its field's box); empty (tExit < tEnter) when it covers none.
  [[gnu::always_inline]] static RayFrame stretch(const RayFrame& f, double t0, double t1, const SkipMap& map) {
    RayFrame piece = f;
    piece.tEnter = std::max(f.tEnter, t0);
    piece.tExit = std::min(f.tExit, t1);
    if (map.skipAll) piece.tExit = -std::numeric_limits<double>::infinity();
    if (piece.tExit >= piece.tEnter) clipToBox(piece, map.field.voxelLo(), map.field.voxelHi(), piece.tEnter, piece.tExit);
    return piece;
  }

  /// Marches the frame's piece [t0, t1], skipping what the skipper's map rules out (without
  /// one, or with skipping off, every sample).
  template <typename Focus, typename Observer>
  void march(Skipper& skipper, Tile& tile, const RayFrame& f, double t0, double t1, double tStart,
             const ShadingFrame& light, const Focus& focus, Observer& observe, Composite& acc) const {
    RayFrame piece = f;
    piece.tEnter = std::max(f.tEnter, t0);
    piece.tExit = std::min(f.tExit, t1);
    if (acc.done || piece.tExit < piece.tEnter) return;
    if (!skip_ || !skipper.map) {
      marchRay(piece, tStart, table_, settings_, light, tile.unmasked, focus, observe, acc);
      return;
    }
    const RayFrame skipped = stretch(f, t0, t1, *skipper.map);
    if (skipped.tExit >= skipped.tEnter)
      marchRay(skipped, tStart, table_, settings_, light, skipper.sampler, focus, observe, acc);
  }

  /// The candidate blocks the focus sphere can sample: those meeting its index-space bounds.
  openvdb::CoordBBox focusBlocks() const {
    openvdb::BBoxd box;
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3d offset((corner & 1) ? 1.0 : -1.0, (corner & 2) ? 1.0 : -1.0, (corner & 4) ? 1.0 : -1.0);
      box.expand(indexMap_.worldToIndex.transform(focus_->center + offset * focus_->radius));
    }
    return openvdb::CoordBBox(Coord::floor(box.min()).offsetBy(-1), Coord::ceil(box.max()).offsetBy(1));
  }

  const RayGenerator rays_;
  const IndexMap indexMap_;
  const openvdb::Mat3s toWorld_;
  const TransferTable table_;
  const SpecularPower specularPower_;
  const bool skip_;
  std::uint64_t blocksLeftOut_ = 0;  // blocks of the main skip map found empty before this frame
  std::optional<LensFrame> lens_;
  std::optional<FocusEffects> focus_;
  bool focusLifts_ = false;  // the opacity pulse lifts values the transfer function hides
  std::shared_ptr<SkipMap> focusSkip_;
#ifdef VOXLENS_RAY_PACKETS
  mutable tbb::enumerable_thread_specific<std::unique_ptr<RayPackets>> packets_;
#endif
};

}  // namespace

Raycaster::Raycaster(const Volume& volume) : impl_(std::make_unique<Impl>()) {
  impl_->grid = volume.grid;
  impl_->dims = volume.info.dims;
  impl_->background = volume.grid->background();
  // Value range of every stored 8^3 block (leaves and tiles).
  std::unordered_map<Coord, Range, CoordHash> blocks;
  const auto& tree = volume.grid->tree();
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
    Range r;
    for (auto v = leaf->cbeginValueAll(); v; ++v) r.add(*v);
    blocks[leaf->origin()] = r;
  }
  forEachTileBlock(tree, [&](const Coord& origin, float value) { blocks[origin].add(value); });
  // A sample in block B interpolates voxels of B and of its upper neighbours; so every block
  // whose upper neighbourhood holds a stored block is a candidate, with the union of ranges.
  std::unordered_map<Coord, Range, CoordHash> hulls;
  for (const auto& [origin, range] : blocks)
    for (int dz = 0; dz <= 1; ++dz)
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) hulls[origin - Coord(dx * kBlock, dy * kBlock, dz * kBlock)];
  for (auto& [origin, hull] : hulls)
    for (int dz = 0; dz <= 1; ++dz)
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) {
          const auto it = blocks.find(origin + Coord(dx * kBlock, dy * kBlock, dz * kBlock));
          if (it != blocks.end()) hull.add(it->second);
          else hull.add(impl_->background);
        }
  Range all;
  all.add(impl_->background);
  for (const auto& [origin, range] : blocks) all.add(range);
  impl_->valueLo = all.lo;
  impl_->valueHi = all.hi;
  impl_->candidates.assign(hulls.begin(), hulls.end());
  std::sort(impl_->candidates.begin(), impl_->candidates.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  impl_->candidateValues = std::make_unique<BlockValues[]>(impl_->candidates.size());
  impl_->valueArena.reset(new float[impl_->candidates.size() * BlockValues::kCount]);
  impl_->arenaIndexFits = impl_->candidates.size() * BlockValues::kCount <= std::size_t(std::numeric_limits<int>::max());
  setTransferFunction(baggagePreset(0.0));
}

Raycaster::~Raycaster() = default;

void Raycaster::setTransferFunction(const TransferFunction& tf) {
  const auto start = std::chrono::steady_clock::now();
  tf_ = tf;
  impl_->buildSkipMap(impl_->skip, std::make_unique<TransferTable>(tf, impl_->valueLo, impl_->valueHi, 1.0));
  impl_->sphere = {};
  maskBuildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::size_t Raycaster::visibleBlocks() const { return impl_->skip.slots; }

openvdb::BBoxd Raycaster::worldBounds() const {
  // The active voxels (what can be seen), or the whole volume when none is active.
  openvdb::CoordBBox active = impl_->grid->evalActiveVoxelBoundingBox();
  if (active.empty()) active = openvdb::CoordBBox(Coord(0), impl_->dims - Coord(1));
  openvdb::BBoxd box;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3d ijk(corner & 1 ? active.max().x() : active.min().x(), corner & 2 ? active.max().y() : active.min().y(),
                    corner & 4 ? active.max().z() : active.min().z());
    box.expand(impl_->grid->indexToWorld(ijk));
  }
  return box;
}

Image Raycaster::render(const Camera& camera, const RenderSettings& settings, const std::atomic<bool>* cancel,
                        RenderStats* stats) const {
  Image image;
  render(camera, settings, image, cancel, stats);
  return image;
}

void Raycaster::render(const Camera& camera, const RenderSettings& settings, Image& image,
                       const std::atomic<bool>* cancel, RenderStats* stats) const {
  validateRenderSettings(settings);
  FrameTracer tracer(*impl_, tf_, camera, settings);
  image.resize(tracer.width, tracer.height);
  if (tracer.blank()) {
    std::fill(image.pixels.begin(), image.pixels.end(), Rgba{});
    std::fill(image.depth.begin(), image.depth.end(), std::numeric_limits<float>::infinity());
    if (stats) *stats = RenderStats{};
    return;
  }
  tbb::enumerable_thread_specific<std::uint64_t> samples(0);
  struct TileState {
    FrameTracer::Tile rays;
    std::uint64_t& samples;
  };
  const auto makeState = [&] { return TileState{tracer.makeTile(), samples.local()}; };
  const auto jitter = [&](int x, int y) { return settings.jitter ? pixelJitter(x, y) : 0.0; };
  const bool done = forEachTile(image.width, image.height, cancel, makeState, [&](TileState& tile, int x0, int y0, int x1, int y1) {
    tracer.traceTile(tile.rays, x0, y0, x1, y1, jitter, [&](int x, int y, const Composite& acc) {
      image.at(x, y) = acc.out;
      image.depth[size_t(y) * size_t(image.width) + size_t(x)] = acc.depth;
      tile.samples += acc.samples;
    });
  });
  if (stats) {
    stats->samples = samples.combine(std::plus<std::uint64_t>());
    stats->cancelled = !done;
    stats->blocksLeftOut = tracer.blocksLeftOut();
  }
}

std::vector<RaySample> Raycaster::probe(const Camera& camera, const RenderSettings& settings, double x, double y) const {
  validateRenderSettings(settings);
  FrameTracer tracer(*impl_, tf_, camera, settings);
  std::vector<RaySample> samples;
  if (tracer.blank()) return samples;
  const double scale = double(tracer.width) / double(settings.width);
  const openvdb::math::Transform& xform = impl_->grid->transform();
  auto record = [&](const Vec3d& p, double depth, float value, float alpha, float weight) {
    samples.push_back({xform.indexToWorld(p), depth, value, alpha, weight});
    return SampleUse::Composite;
  };
  FrameTracer::Tile tile = tracer.makeTile();
  const double jitter = settings.jitter ? pixelJitter(int(x * scale), int(y * scale)) : 0.0;
  tracer.trace(tile, x * scale, y * scale, jitter, record);
  return samples;
}

std::vector<float> Raycaster::maskShare(const Camera& camera, const RenderSettings& settings,
                                        const openvdb::MaskGrid& mask) const {
  validateRenderSettings(settings);
  FrameTracer tracer(*impl_, tf_, camera, settings);
  std::vector<float> share(size_t(tracer.width) * size_t(tracer.height), 0.0f);
  if (tracer.blank()) return share;
  struct TileState {
    FrameTracer::Tile rays;
    openvdb::MaskGrid::ConstAccessor mask;
  };
  const auto makeState = [&] { return TileState{tracer.makeTile(), mask.getConstAccessor()}; };
  forEachTile(tracer.width, tracer.height, nullptr, makeState, eachPixel([&](TileState& tile, int x, int y) {
    float inside = 0.0f;
    auto count = [&](const Vec3d& p, double, float, float, float weight) {
      if (tile.mask.isValueOn(Coord::round(p))) inside += weight;
      return SampleUse::Composite;
    };
    const Composite acc = tracer.trace(tile.rays, x + 0.5, y + 0.5, settings.jitter ? pixelJitter(x, y) : 0.0, count);
    if (acc.out.a > 0.0f) share[size_t(y) * size_t(tracer.width) + size_t(x)] = inside / acc.out.a;
  }));
  return share;
}

void Raycaster::traceRays(const Camera& camera, const RenderSettings& settings, const std::vector<openvdb::Vec2d>& pixels,
                          const SampleVisitor& visit) const {
  validateRenderSettings(settings);
  FrameTracer tracer(*impl_, tf_, camera, settings);
  if (tracer.blank()) return;
  const double scale = double(tracer.width) / double(settings.width);
  // One matrix instead of the transform's virtual map: it runs for every visible sample.
  const openvdb::Mat4d indexToWorld = impl_->grid->transform().baseMap()->getAffineMap()->getMat4();
  tbb::parallel_for(tbb::blocked_range<size_t>(0, pixels.size(), 64), [&](const tbb::blocked_range<size_t>& range) {
    FrameTracer::Tile tile = tracer.makeTile();
    for (size_t ray = range.begin(); ray != range.end(); ++ray) {
      const double x = pixels[ray].x() * scale, y = pixels[ray].y() * scale;
      auto observe = [&](const Vec3d& p, double depth, float value, float alpha, float weight) {
        return visit(ray, RaySample{indexToWorld.transform(p), depth, value, alpha, weight}, Coord::round(p));
      };
      tracer.trace(tile, x, y, settings.jitter ? pixelJitter(int(x), int(y)) : 0.0, observe);
    }
  });
}

const openvdb::FloatGrid& Raycaster::grid() const { return *impl_->grid; }

Image renderReference(const std::vector<float>& dense, const Coord& dims, float background,
                      const openvdb::math::Transform& xform, const TransferFunction& tf, const Camera& camera,
                      const RenderSettings& settings) {
  validateRenderSettings(settings);
  const int width = scaled(settings.width, settings.resolutionScale);
  const int height = scaled(settings.height, settings.resolutionScale);
  Image image(width, height);
  const auto [lo, hi] = std::minmax_element(dense.begin(), dense.end());
  const TransferTable table(tf, std::min(*lo, background), std::max(*hi, background), settings.step);
  const openvdb::Mat3s toWorld = gradientToWorld(xform);
  const IndexMap indexMap(xform);
  const RayGenerator rays(camera, width, height);
  const SpecularPower specularPower(settings.shading.shininess);
  const auto makeSampler = [&] { return DenseSampler(dense, dims, background); };
  forEachTile(width, height, nullptr, makeSampler, eachPixel([&](DenseSampler& sampler, int x, int y) {
    const Ray ray = rays(x + 0.5, y + 0.5);
    const IndexPath path(RayPath::straight(ray), indexMap, dims);
    const RayFrame& f = path.frames[0];
    if (f.tExit < f.tEnter) return;
    const double tStart = f.tEnter + (settings.jitter ? pixelJitter(x, y) * settings.step : 0.0);
    const ShadingFrame light = shadingFrame(toWorld, ray.direction, settings.shading, specularPower);
    Composite acc;
    NoObserver none;
    marchRay(f, tStart, table, settings, light, sampler, NoFocus{}, none, acc);
    image.at(x, y) = acc.out;
    image.depth[size_t(y) * size_t(width) + size_t(x)] = acc.depth;
  }));
  return image;
}

}  // namespace voxlens
