/// @file Selection.h
/// @brief Selections over a volume: masks grown from a picked voxel through its visible connected
/// object, their facts, and the undoable edit state of a session (selections and removed voxels).
///
/// A selection is an openvdb::MaskGrid in the volume's index space. Growing works on 8^3 blocks
/// as 512-bit masks: a flood fill fills a block's allowed voxels with bitwise face dilations,
/// hands the bits on its faces to the neighbouring blocks, and runs the blocks of each wave in
/// parallel (TBB). Which voxels a block allows is computed only when the fill first reaches it,
/// so the cost follows the size of the object, not of the volume. Touching objects of the same
/// density are told apart by OpenVDB's erosion (tools/Morphology.h): the seed's part of the
/// eroded object is grown back inside the object.
///
/// The scan is never changed: erasing and brushing only change masks, and every change can be
/// undone (EditSession).
#pragma once

#include <voxlens/sparse/Volume.h>

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace voxlens {

/// Closed value intervals: the values a transfer function shows.
struct ValueIntervals {
  std::vector<std::pair<float, float>> intervals;
  bool contains(float value) const {
    for (const auto& [lo, hi] : intervals)
      if (value >= lo && value <= hi) return true;
    return false;
  }
};

/// Which voxels count: those off in `mask` (it hides them) or, with `only`, those on in it.
/// The eraser's main view hides the removed voxels; its second view shows only them.
struct VoxelView {
  const openvdb::MaskGrid* mask = nullptr;  ///< none: every voxel
  bool only = false;
  /// For the raycaster: hidden voxels hold the background value, as if cut away, so that no
  /// outline of what was erased stays. False: they keep their values, and only the samples
  /// nearest to them are dropped (queries for the hidden voxels themselves, as the restore brush).
  bool cutAway = true;
  bool keeps(bool inMask) const { return !mask || inMask == only; }
};

/// The voxels selection files leave out of a view and keep alone in it (the CLI's --hide and
/// --only, Python's hide= and only=).
struct ViewedVoxels {
  openvdb::MaskGrid::Ptr hidden;  ///< never null: empty when nothing is hidden (brushes add to it)
  openvdb::MaskGrid::Ptr kept;    ///< null without files to keep; else their voxels less the hidden
  /// The view over them: only the kept voxels where some are kept, else all but the hidden.
  VoxelView view() const { return kept ? VoxelView{kept.get(), true} : VoxelView{hidden.get(), false}; }
};
/// @throw Error naming a file that cannot be read as a mask.
ViewedVoxels readViewedVoxels(const std::vector<std::filesystem::path>& hide, const std::vector<std::filesystem::path>& only);

/// The 512 voxels of an 8^3 block as bits, in OpenVDB's leaf order: word x, bit y * 8 + z.
using BlockBits = std::array<std::uint64_t, 8>;

/// What a flood fill may do in one 8^3 block: which voxels it may enter, and from which voxels
/// it may step across each face direction (+x, -x, +y, -y, +z, -z; all by default).
struct BlockPassage {
  BlockPassage();
  BlockBits allowed{};
  std::array<BlockBits, 6> exits;
};

/// @brief The component of `seed` among allowed voxels, connected by the face steps the blocks'
/// exits permit.
/// @param passage fills the passage of the block at a given origin; it is called at most once
/// per block the fill reaches, from several threads at once.
/// @return the component (empty when the seed itself is not allowed).
openvdb::MaskGrid::Ptr floodFill(const openvdb::Coord& seed,
                                 const std::function<void(const openvdb::Coord& origin, BlockPassage& passage)>& passage);

struct GrowOptions {
  ValueIntervals visible;  ///< the values the object may hold (the view's visible values)
  VoxelView view;          ///< the voxels the view shows: a selection grows only through these
  /// The thesis' gradient threshold, taken along each step (value units per voxel): the growth
  /// crosses from a voxel to a face neighbour only where their values differ by at most this.
  /// It cuts where objects of different density meet, even along a wall one voxel thin (where a
  /// central-difference gradient would be steep on every voxel of the wall). Infinity: no limit.
  float maxGradient = std::numeric_limits<float>::infinity();
  /// How far from the start voxel's value the object's values may lie: a limit on the drift a
  /// chain of gentle steps can make across a blurred interface. Infinity: no limit.
  float valueTolerance = std::numeric_limits<float>::infinity();
  /// Face erosions that separate touching objects of similar density (the shuriken wedged
  /// between two mugs): the object's eroded parts grow back inside it in competition, and the
  /// seed's part is kept. Erosion also cuts a single object where it narrows to a neck (a layer
  /// of folded clothes between two objects): then 0 keeps it whole.
  int erosionSteps = 1;
  /// Face steps grown at most into the object's partial-volume rim, which the limits cut off
  /// with the interface: a visible neighbour joins when its value is closer to the object's
  /// (mean) value than to the voxel beyond it, i.e. when the object covers most of it.
  int rimSteps = 8;

  /// The defaults for a volume whose values span [lo, hi]: gradient limit and value tolerance
  /// of 2.5% of the span.
  static GrowOptions forValueRange(float lo, float hi);
};

/// @brief The visible object through the seeds: the active, visible voxels near the start's
/// value connected by steps under the gradient limit (GrowOptions), split from touching objects by erosion, with its partial-volume rim.
/// Seeds are tried in order (a picked voxel, then the voxels behind it along the ray): a pick
/// often lands on the object's partial-volume edge, whose few voxels do not connect to the
/// object, so the first seed whose component is more than such a fragment starts the growth.
/// Background (unstored) voxels are never selected.
/// @return an empty mask when no seed can grow.
/// @throw Error for negative steps, a gradient limit that is not positive or a negative tolerance.
openvdb::MaskGrid::Ptr growSelection(const openvdb::FloatGrid& grid, const std::vector<openvdb::Coord>& seeds,
                                     const GrowOptions& options);

/// What a user reads about a selection. World quantities are in mm.
struct SelectionFacts {
  std::uint64_t voxels = 0;
  double volumeMm3 = 0.0;
  double volumeMl() const { return volumeMm3 / 1000.0; }
  double min = 0.0, mean = 0.0, max = 0.0, standardDeviation = 0.0;  ///< of the voxels' values
  openvdb::CoordBBox boundsVoxels;  ///< inclusive index bounds
  openvdb::BBoxd boundsMm;          ///< world bounds of the voxels' cells
  openvdb::Vec3d centroidMm{0.0};
};

/// Facts of the voxels on in `mask` (values from `grid`, volume from its voxel size).
SelectionFacts selectionFacts(const openvdb::FloatGrid& grid, const openvdb::MaskGrid& mask);

/// @brief The voxels whose centres lie within `radiusMm` of the world point `centreMm` (the
/// viewer's probe), for any spacing and orientation of `transform`.
/// @throw Error for a radius that is not positive and finite, or a sphere over `maxVoxels` voxels.
openvdb::MaskGrid::Ptr sphereMask(const openvdb::math::Transform& transform, const openvdb::Vec3d& centreMm,
                                  double radiusMm, std::uint64_t maxVoxels = std::uint64_t(1) << 26);

/// The values of `grid` under `mask`, active exactly there; background elsewhere (a selection's
/// own volume, as exported).
openvdb::FloatGrid::Ptr valuesUnder(const openvdb::FloatGrid& grid, const openvdb::MaskGrid& mask);

/// One named selection of a session.
struct Selection {
  int id = 0;
  std::string name;
  openvdb::Vec3f colour{1.0f};
  openvdb::MaskGrid::ConstPtr mask;
};

/// Everything the edits of a session decide: the selections, and the voxels removed from the
/// main view (erased or brushed away; the second view shows exactly these).
struct EditState {
  std::vector<Selection> selections;
  openvdb::MaskGrid::ConstPtr removed;
  int nextId = 1;
};

/// @brief The edit state with undo and redo of every edit. Masks are shared between states and
/// never modified once made, so keeping the history costs only the masks that changed.
class EditSession {
 public:
  EditSession();
  const EditState& state() const { return history_[current_]; }
  const Selection* find(int id) const;

  /// Adds a selection (colour from a fixed palette by id) and returns its id.
  int addSelection(const std::string& name, openvdb::MaskGrid::ConstPtr mask);
  /// @throw Error for an unknown id.
  void removeSelection(int id);
  void clearSelections();
  /// Moves the voxels of `mask` out of the main view (eraser, brush) or back into it.
  void removeVoxels(const openvdb::MaskGrid& mask);
  void restoreVoxels(const openvdb::MaskGrid& mask);

  bool canUndo() const { return current_ > 0; }
  bool canRedo() const { return current_ + 1 < history_.size(); }
  bool undo();
  bool redo();

 private:
  void commit(EditState next);
  std::vector<EditState> history_;
  std::size_t current_ = 0;
};

}  // namespace voxlens
