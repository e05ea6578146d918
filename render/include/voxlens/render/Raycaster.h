/// @file Raycaster.h
/// @brief The sparse-aware direct volume raycaster.
///
/// Front-to-back emission-absorption with trilinear samples on a lattice fixed by the ray's entry
/// into the volume, opacity corrected for the step, early ray termination and Blinn-Phong shading
/// from the gradient. Empty space is skipped exactly over the 8^3 blocks that can be visible under
/// the current transfer function (a block can be visible if the value range of every voxel its
/// samples interpolate meets non-zero opacity): rays leap through a chessboard-distance field of
/// those blocks, and inside one, a mask built on first use rules out cells whose 8 corners span
/// only zero opacity (render/src/SkipMap.h). Rays are marched a SIMD vector at a time
/// (render/src/RayKernel.cpp, the target chosen at run time: Simd.h), parallel over 16x16 screen
/// tiles with TBB; each pixel depends only on its own ray, so the image does not depend on the
/// thread count or the SIMD target.
#pragma once

#include <voxlens/render/Camera.h>
#include <voxlens/render/Image.h>
#include <voxlens/render/Lens.h>
#include <voxlens/render/TransferFunction.h>
#include <voxlens/sparse/Selection.h>

#include <atomic>
#include <functional>
#include <memory>
#include <optional>

namespace voxlens {

struct Shading {
  bool enabled = true;
  float ambient = 0.35f;
  float diffuse = 0.65f;
  float specular = 0.25f;
  float shininess = 24.0f;
  std::optional<openvdb::Vec3d> lightDirection;  ///< world direction towards the light; none: headlight
};

struct RenderSettings {
  int width = 640;
  int height = 360;
  /// Sample spacing in voxels: world distance in units of the shortest voxel edge, the same in
  /// every direction through voxels of any shape (a transfer function's opacity is per such unit).
  double step = 0.5;
  float earlyTermination = 0.99f;    ///< stop a ray once its opacity reaches this
  bool jitter = false;               ///< per-pixel (deterministic) offset of the first sample
  Shading shading;
  double resolutionScale = 1.0;      ///< render at this fraction of width x height (interactive drags)
  bool skipEmptySpace = true;        ///< off: march every sample (for measurements)
  std::optional<LensParams> lens;    ///< the obstruction-free lens (Lens.h), in full-size pixels
  /// An opaque layer the volume is drawn into (a ray-traced surface, Surface.h), of the frame's
  /// size: each ray stops at its depth and composites over its colour. Not with the lens.
  const Image* behind = nullptr;
  /// Which voxels the frame shows (the eraser's two views, isolating a selection): a sample is
  /// composited only if the view keeps its nearest voxel.
  VoxelView view;
  /// Voxels drawn in grey (the viewer's selected objects): a sample whose nearest voxel is on
  /// in this mask keeps its opacity and shading, and its colour turns to kSelectionGrey.
  const openvdb::MaskGrid* grey = nullptr;
  /// One brick of a volume split across processes (sort-last rendering), in index space: the ray
  /// takes only the samples of its whole-volume lattice whose points lie in [min, max) on each
  /// axis, so that the bricks' frames, composited in visibility order, make the whole frame.
  /// Faces at +-infinity are the volume's own.
  std::optional<openvdb::BBoxd> brick;
  /// Per pixel of the frame (row-major, the frame's size): the opacity each ray starts with, as
  /// if that much lay in front of it, so that early termination ends it where a ray through
  /// everything in front would have ended (a brick's rays, given the bricks in front). The
  /// frame's colours and opacity then include it: colour * (1 - start), start + opacity * (1 - start).
  const std::vector<float>* startOpacity = nullptr;
};

/// The colour of samples in RenderSettings::grey.
constexpr float kSelectionGrey = 0.72f;

/// One composited sample of a pixel's ray (front to back).
struct RaySample {
  openvdb::Vec3d world;  ///< position
  double depth;          ///< ray parameter in world units: distance from the eye (lens: the model's t)
  float value;           ///< interpolated value, in the volume's units
  float alpha;           ///< opacity for the step
  float weight;          ///< share of the pixel it adds: (1 - opacity so far) * alpha
};

/// What a ray visitor does with a visible sample: composite it (it counts towards the pixel and
/// early termination), pass through it as if it were clear, or end the ray there.
enum class SampleUse { Composite, Pass, Stop };

struct RenderStats {
  std::uint64_t samples = 0;         ///< trilinear value samples taken (not counting gradients)
  /// Blocks the value ranges let through that the frame's rays left out whole: earlier frames
  /// under the same transfer function found no visible cell in them.
  std::uint64_t blocksLeftOut = 0;
  bool cancelled = false;
};

/// @throw Error for sizes that are zero, negative or absurd (more than 16384 on a side).
void validateRenderSettings(const RenderSettings& settings);

/// The values a raycaster codes its samples over and looks their colours up in: the range of every
/// stored value and the background, and whether all of them are integers (kept exact).
struct SampledValues {
  float lo = 0.0f, hi = 0.0f;
  bool integral = true;
  /// One value's.
  static SampledValues of(float value);
  /// Both volumes' values: a brick's raycaster codes over the whole volume's, as one made from
  /// the whole would.
  SampledValues with(const SampledValues& other) const;
};
/// The world-space bounds of a box of voxels of a grid.
openvdb::BBoxd worldBoxOf(const openvdb::GridBase& grid, const openvdb::CoordBBox& voxels);

/// The sampled values of a grid: those Raycaster(volume) codes over.
SampledValues sampledValues(const openvdb::FloatGrid& grid);

class Raycaster {
 public:
  /// Precomputes what does not depend on the transfer function (block value ranges). Nothing is
  /// visible until setTransferFunction(): the engine applies no domain's preset.
  explicit Raycaster(const Volume& volume);
  /// The same, coding samples over `values`, which must hold the volume's (a brick's raycaster:
  /// the whole volume's values).
  Raycaster(const Volume& volume, const SampledValues& values);
  ~Raycaster();

  /// Rebuilds the skip mask for a new transfer function (milliseconds, see lastMaskBuildMs).
  void setTransferFunction(const TransferFunction& tf);
  const TransferFunction& transferFunction() const { return tf_; }

  /// Renders a frame. A set cancel flag stops the work between tiles (stats->cancelled).
  /// @throw Error for bad settings, a bad lens (validateLens), a lens on an orthographic camera,
  /// or a layer behind of another size than the frame.
  Image render(const Camera& camera, const RenderSettings& settings, const std::atomic<bool>* cancel = nullptr,
               RenderStats* stats = nullptr) const;
  /// The same into `image`, reusing its memory when it already has the frame's size: the page
  /// faults of a fresh 1280x720 frame cost about 50 ms here. After a cancel its pixels are a mix
  /// of this frame's and what it held.
  void render(const Camera& camera, const RenderSettings& settings, Image& image,
              const std::atomic<bool>* cancel = nullptr, RenderStats* stats = nullptr) const;

  /// The composited samples of the ray through pixel (x, y) of the full-size image, as render()
  /// marches it (with the lens when settings.lens is set), up to early termination.
  std::vector<RaySample> probe(const Camera& camera, const RenderSettings& settings, double x, double y) const;

  /// Per pixel (row-major), the share of the pixel's opacity that comes from samples whose
  /// nearest voxel is on in `mask` (0 where nothing is seen): which object the pixel shows.
  std::vector<float> maskShare(const Camera& camera, const RenderSettings& settings, const openvdb::MaskGrid& mask) const;

  /// Marches the rays through the given full-size pixels as render() does, in parallel, calling
  /// visit(ray, sample, nearest voxel) for every sample of non-zero opacity, front to back, from
  /// several threads at once. The visitor's answer decides what happens to the sample.
  using SampleVisitor = std::function<SampleUse(std::size_t ray, const RaySample&, const openvdb::Coord& voxel)>;
  void traceRays(const Camera& camera, const RenderSettings& settings, const std::vector<openvdb::Vec2d>& pixels,
                 const SampleVisitor& visit) const;

  const openvdb::FloatGrid& grid() const;

  /// World-space bounds of the active voxels (for fitting cameras), or of the whole volume
  /// where none is active (worldBoxOf).
  openvdb::BBoxd worldBounds() const;
  double lastMaskBuildMs() const { return maskBuildMs_; }
  std::size_t visibleBlocks() const;

  struct Impl;  ///< the volume's skip structures (opaque; defined in Raycaster.cpp)

 private:
  std::unique_ptr<Impl> impl_;
  TransferFunction tf_;
  double maskBuildMs_ = 0.0;
};

}  // namespace voxlens
