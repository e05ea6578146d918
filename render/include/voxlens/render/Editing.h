/// @file Editing.h
/// @brief The ray queries behind selection and editing: pick the first visible voxel under a
/// pixel and grow the object through it, brush voxels away or back, and find the viewpoint that
/// shows a selection best (the thesis, section 3.5.4).
///
/// Every query marches the rays the image shows (Raycaster::traceRays): the same camera, transfer
/// function, lattice and voxel view, so what a user clicks is what they saw. Queries never change
/// the volume: they return masks for an EditSession (sparse/Selection.h).
#pragma once

#include <voxlens/render/Raycaster.h>
#include <voxlens/sparse/Progress.h>
#include <voxlens/sparse/Selection.h>

#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace voxlens {

/// What a pixel shows: its first visible sample (the pick proper), and the sample that gives
/// the pixel most of its colour, with the voxels behind it (where a selection grows from).
struct PickHit {
  openvdb::Coord voxel;   ///< nearest voxel of the first sample of opacity > 0
  float value = 0.0f;     ///< the sample's (interpolated) value, in the volume's units (HU for CT)
  openvdb::Vec3d world;   ///< the sample's position (mm)
  double depth = 0.0;     ///< its distance from the eye along the ray (mm)
  /// The voxels of the sample with the largest compositing weight and of the visible samples
  /// up to 4 voxels behind it: a first hit is often a faint partial-volume edge in front of the
  /// object the pixel shows.
  std::vector<openvdb::Coord> shown;
};

/// The ray through full-size pixel (x, y) as the image composites it; none if it meets nothing.
std::optional<PickHit> pick(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                            double x, double y);

/// Grows the object a pixel shows (growSelection from PickHit::shown) through what the frame
/// shows: options.visible and options.view are replaced by the transfer function's visible
/// values and settings.view. Empty when nothing was hit.
openvdb::MaskGrid::Ptr selectAt(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                                double x, double y, GrowOptions options, std::optional<PickHit>* hit = nullptr);

/// A selection as `voxlens select` makes it: the object pixel (x, y) shows, grown, with its pick.
struct PickedObject {
  openvdb::MaskGrid::Ptr mask;
  PickHit hit;
  SelectionFacts facts;
};

/// selectAt, refusing in one line a pixel outside the view, a ray that meets nothing visible and
/// a pick from which no object grows.
PickedObject selectObject(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings, double x,
                          double y, const GrowOptions& options);

enum class BrushMode {
  Range,    ///< removes visible voxels with values in [lo, hi]; the first one outside shields the rest
  Magic,    ///< Range with [-inf, density of the first voxel the stroke meets]
  Restore,  ///< puts back removed voxels with values in [lo, hi] all along the ray, unshielded
};

/// A brush stroke: dabs of a screen circle, one undo step.
struct BrushStroke {
  BrushMode mode = BrushMode::Range;
  float lo = -std::numeric_limits<float>::infinity();
  float hi = std::numeric_limits<float>::infinity();
  double radius = 20.0;                ///< full-size pixels
  std::vector<openvdb::Vec2d> dabs;    ///< circle centres, full-size pixels

  /// {"mode": "range"|"magic"|"restore", "range": [lo, hi], "radius": r, "dabs": [[x, y], ...]}
  /// @throw Error naming `what` for malformed strokes.
  static BrushStroke fromJson(const std::string& json, const std::string& what);
  static BrushStroke load(const std::filesystem::path& path);

  /// The most dabs a stroke may have once merged (a longer stroke is several strokes).
  static constexpr std::size_t kMaxDabs = 2000;
  /// The stroke with each dab closer than a quarter of the radius to the last one kept merged
  /// into it: the same voxels within a fraction of a dab, at a fraction of the cost.
  BrushStroke coalesced() const;
};

/// @brief The voxels a stroke changes, given those already removed: the ones it removes (Range,
/// Magic: rays see the main view, which hides `removed`) or the ones it puts back (Restore: rays
/// see only `removed`). settings.view is replaced accordingly; the lens is not used.
/// The dabs are coalesced() first. @param dabMilliseconds when given, receives the time of each dab.
/// @throw Error for a radius that is not positive, an empty range, or more than kMaxDabs dabs once coalesced.
openvdb::MaskGrid::Ptr brushStroke(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                                   const openvdb::MaskGrid& removed, const BrushStroke& stroke,
                                   std::vector<double>* dabMilliseconds = nullptr);

/// A candidate view of a selection and how much of it shows.
struct Viewpoint {
  openvdb::Vec3d direction;      ///< world, unit, from the selection's centre towards the eye
  Camera camera;                 ///< frames the selection from there
  std::uint64_t visiblePixels = 0;  ///< pixels whose first visible voxel is in the selection
};

/// The unit directions of the cube's faces (6), of its faces, edges and corners (26), or of a
/// Fibonacci sphere (any other count >= 6).
std::vector<openvdb::Vec3d> viewDirections(int count);

/// @brief Best viewpoints of a selection, most visible first: each candidate direction (and the
/// camera's own) frames the selection's bounds and renders a resolution^2 first-hit pass under
/// the settings' transfer function and view. Directions 6..4096, resolution 8..1024; progress
/// hears the fraction of directions done (what it throws ends the ranking).
std::vector<Viewpoint> rankViewpoints(const Raycaster& raycaster, const openvdb::MaskGrid& selection,
                                      const Camera& current, const RenderSettings& settings, int directions = 26,
                                      int resolution = 64, const Progress& progress = {});

}  // namespace voxlens
