/// @file SkipMap.h
/// @brief The raycaster's empty-space structure: the volume's 8^3 blocks with the value ranges
/// their samples interpolate, copies of their values, and, under one visibility table, the
/// blocks that can be visible (a field of the empty cubes of blocks rays leap through) with
/// per-cell codes made on first use.
#pragma once

#include "TransferTable.h"

#include <voxlens/render/Raycaster.h>

#include <voxlens/sparse/CoordHash.h>
#include <voxlens/sparse/Volume.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <utility>
#include <vector>

namespace voxlens::render_internal {

using openvdb::Coord;
using openvdb::Vec3d;

constexpr int kBlock = 8;

struct Range {
  float lo = std::numeric_limits<float>::infinity();
  float hi = -std::numeric_limits<float>::infinity();
  void add(float v) { lo = std::min(lo, v); hi = std::max(hi, v); }
  void add(const Range& r) { lo = std::min(lo, r.lo); hi = std::max(hi, r.hi); }
};

/// Values as the raycaster's arena holds them: 16-bit codes, value = lo + step * code. Integral
/// values over a span of at most 65535 keep step 1 and stay exact (HU, 8- and 16-bit scans);
/// others round to 1/65535 of their span, 16 times finer than the transfer table's entries.
/// Against floats, the arena's reads halve (91 to 45 MB for the 512^3 bag's visible blocks):
/// 5 to 11% of a 1280x720 frame on AVX-512 here, within the noise on AVX2. Everything that decides visibility
/// reads the decoded values, so skipping stays exact for the values the kernel samples.
struct ValueCode {
  float lo = 0.0f, step = 1.0f;
  /// The code for values in [lo, hi]; integral: every value is an integer.
  static ValueCode forValues(float lo, float hi, bool integral);
  std::uint16_t encode(float value) const {
    return std::uint16_t(std::clamp(std::lround((value - lo) / step), 0L, 65535L));
  }
  /// As the kernel decodes (a product, then a sum: the kernel's file is built without FMA).
  float decode(std::uint16_t code) const { return lo + step * float(code); }
  float roundTrip(float value) const { return decode(encode(value)); }
};

/// A copy of the 9^3 values the cells of a candidate 8^3 block interpolate (the block and the
/// first layer of its upper neighbours) as codes (ValueCode), so samples need no tree lookups.
/// Made when a ray first needs it, in the candidate's place of one arena
/// (VolumeBlocks::valueArena), and kept for every later transfer function: fresh memory costs
/// page faults, and a preset animation changes the transfer function every frame.
struct BlockValues {
  static constexpr int kSide = 9;
  static constexpr int kCount = kSide * kSide * kSide;  // index (x * 9 + y) * 9 + z
  std::atomic<int> state{0};  // 0 empty, 1 being filled, 2 ready
};

/// What rays need of a visible 8^3 block under the current transfer function, made on first
/// use: which of its 512 cells can be visible and how far the empty space ahead of each
/// invisible cell reaches inside the block (its codes, SkipMap::cellCodes), and its values. Once
/// made, its field entry names its candidate (BlockField::kMade), so that the packet kernel
/// gathers two 32-bit words per lattice point: the entry, then the cell's code.
struct VisibleBlock {
  static constexpr int kSide = BlockValues::kSide;
  std::atomic<int> state{0};  // who makes it: 0 nobody yet, 1 being made, 2 made
  int candidate = -1;         // which candidate block (VolumeBlocks::candidates) it is
  int visibleCells = 0;
  bool empty() const { return visibleCells == 0; }
  /// Offsets of a cell's corners (bit 0: +x, 1: +y, 2: +z) in the 9^3 values.
  static constexpr int kCorner[8] = {0, 81, 9, 90, 1, 82, 10, 91};
};

/// The 8^3 blocks of a skip map's box, which rays leap through. Entry e >= 0 is a block that can
/// be visible: its slot until it is made, then kMade | its candidate (its values, at candidate *
/// BlockValues::kCount of the value arena, and its cell codes). Any other entry codes, per octant o of ray directions (as
/// SkipMap::cellCodes), the side of the largest cube of blocks with this one at its corner,
/// opening towards o, that holds no such block: code (~e >> 3 o) & 7, side kSides[code]. A ray
/// in the block heading into o leaps to that cube's far faces. Dense over the box of the
/// visible blocks: 4 bytes per 512 voxels. A block later found empty becomes -1 in place (side
/// 1); the cubes around it then understate the empty space, which stays exact, until
/// leaveOutFoundEmpty() computes them anew. Visible blocks spread over a box of more than
/// kMostEntries blocks (a 2048^3 voxel cube) get only a table of their slots, and rays step
/// block by block between them.
class BlockField {
 public:
  static constexpr std::size_t kMostEntries = std::size_t(1) << 24;
  static constexpr int kMade = 1 << 30;
  /// The sides of empty cubes of blocks that entries code, 3 bits an octant: a cube is coded as
  /// the largest of these it reaches (the cubes of the last field, centred on a block, reached
  /// as far ahead and rarely farther than 16 blocks).
  static constexpr int kSides[8] = {1, 2, 3, 4, 6, 8, 12, 16};

  /// The side of the empty cube ahead of rays heading into `octant` in a block whose entry is no
  /// slot (kSides).
  static int emptySide(int entry, int octant) { return kSides[(~unsigned(entry) >> (3 * octant)) & 7u]; }

  /// The field of `blocks` (block coordinates: voxel / 8), block i holding slot i.
  void build(const std::vector<Coord>& blocks);

  /// The entry of a block; blocks outside the box are -1 (empty, nothing known beyond).
  [[gnu::always_inline]] int entry(const Coord& block) const {
    if (!inside(block)) return -1;
    if (__builtin_expect(sparse_, false)) return sparseEntry(block);
    return entries_[index(block)].load(std::memory_order_relaxed);
  }
  /// Const: frames change what rays leap over, not what they show. A made block's entry is
  /// stored with release, after its codes. A sparse field keeps its slots: lookups there ask
  /// the slot's record (VolumeBlocks::madeEntry).
  void markEmpty(const Coord& block) const {
    if (!sparse()) entries_[index(block)].store(-1, std::memory_order_relaxed);
  }
  void markMade(const Coord& block, int candidate) const {
    if (!sparse()) entries_[index(block)].store(kMade | candidate, std::memory_order_release);
  }
  /// Computes the cubes anew around the blocks marked empty, once `found` of them are
  /// (SkipMap::foundEmpty), when they are enough to pay for it: at least one per 4,096 entries
  /// since the last time. Frames in flight may read the entries meanwhile: old and new cubes
  /// alike hold, since marked blocks are empty.
  void leaveOutFoundEmpty(int found) const;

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
  [[gnu::noinline]] int sparseEntry(const Coord& block) const;
  bool inside(const Coord& block) const {
    const Coord at = block - lo_;
    return unsigned(at.x()) < unsigned(size_.x()) && unsigned(at.y()) < unsigned(size_.y()) &&
           unsigned(at.z()) < unsigned(size_.z());
  }
  std::size_t index(const Coord& block) const {
    const Coord at = block - lo_;
    return (std::size_t(at.x()) * std::size_t(size_.y()) + std::size_t(at.y())) * std::size_t(size_.z()) + std::size_t(at.z());
  }
  /// The entries of every block that is no slot, from isSlot_.
  void emptyCubes() const;

  Coord lo_{0}, size_{0};
  bool sparse_ = false;  // the box is too large: sparseSlots_ instead of the entries
  std::unordered_map<Coord, int, CoordHash> sparseSlots_;
  // Scratch of emptyCubes(), kept for its memory: which entries are slots, the cubes' sides of
  // one octant over the box with a layer around it, and the entries' codes.
  mutable std::vector<std::uint8_t> isSlot_, sides_;
  mutable std::vector<std::uint32_t> codes_;
  std::unique_ptr<std::atomic<int>[]> entries_;
  std::size_t capacity_ = 0;
  mutable std::mutex cubesMutex_;      // leaveOutFoundEmpty() from frames at once
  mutable int foundEmptyLeftOut_ = 0;  // SkipMap::foundEmpty when the cubes were computed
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
  /// The visible blocks' cell codes, written when a block is made, per octant o of ray
  /// directions (bit 0: x climbs, 1: y climbs, 2: z climbs), 64 words a block: candidate c's at
  /// (o * candidates + c) * 64 (left uninitialised: only made blocks' pages take memory), so that the rays of a view, which head into one or a few octants,
  /// read as compact a table as one code per cell would be. Cell c = (x << 6) | (y << 3) | z
  /// has 4 bits at bit 4 (c % 8) of word c / 8: 0 where it can be visible, else the side (1 to 8)
  /// of the largest cube of cells with the cell at its corner, opening towards o, that holds no
  /// visible cell of the block. A ray in the cell heading into o crosses no visible cell until it
  /// leaves that cube clipped to the block: from a cell next to visible ones behind it, it leaps
  /// as far as from one amid empty space (the last codes, cubes centred on the cell, counted
  /// 4.5M leaps out of cells in a 1280x720 frame of the CT phantom, these 3.0M).
  std::unique_ptr<std::uint32_t[]> cellCodes;
  std::size_t slots = 0;            // visible blocks: the first `slots` of visibleBlocks
  std::size_t candidates = 0;       // VolumeBlocks::candidates, which cellCodes is laid out by
  std::size_t visibleCapacity = 0;  // size of visibleBlocks' allocation, reused while it suffices
  mutable std::atomic<int> foundEmpty{0};  // masks made that have no visible cell
  bool skipAll = false;   // nothing visible at all
  bool skipNone = false;  // the background itself is visible: march everything
  /// Whether the cells it rules out stay clear when a view hides some of their voxels (they
  /// then hold the background): TransferTable::clearTowards.
  bool exactUnderViews = true;

  /// Whether skipping what it rules out is exact for a frame whose view is set (view.mask) and
  /// cuts hidden voxels away.
  bool exactFor(bool viewCutsAway) const { return !skipNone && (!viewCutsAway || exactUnderViews); }

  /// Before a frame: the blocks found empty by the frames before leave the field's cubes
  /// (BlockField::leaveOutFoundEmpty). A third of the bag's blocks are; leaving them out took
  /// 5% of its lattice points and 6% of the time off the next 1280x720 frame.
  void leaveOutFoundEmpty() const { field.leaveOutFoundEmpty(foundEmpty.load(std::memory_order_relaxed)); }

  static constexpr int kOctants = 8, kCodeWords = 64;
  /// The first of a candidate's code words for rays heading into `octant` (cellCodes).
  std::uint32_t* codesOf(std::size_t candidate, int octant) const {
    return cellCodes.get() + (std::size_t(octant) * candidates + candidate) * kCodeWords;
  }
  /// The code of cell (x, y, z) of a made block for rays heading into `octant` (cellCodes).
  int cellCode(std::size_t candidate, const Coord& cell, int octant) const {
    const int c = (cell.x() << 6) | (cell.y() << 3) | cell.z();
    return int((codesOf(candidate, octant)[c >> 3] >> ((c & 7) * 4)) & 15u);
  }
};

/// The volume as the raycaster reads it: every 8^3 block whose samples can see a stored value,
/// with the range of values they interpolate (made once per volume), their values (copied on
/// first use), and the skip map of the current transfer function.
class VolumeBlocks {
 public:
  /// `values`: what samples are coded over (a brick's: the whole volume's); none: the volume's own.
  VolumeBlocks(const Volume& volume, const std::optional<SampledValues>& values);

  openvdb::FloatGrid::ConstPtr grid;
  Coord dims;
  float background;
  float valueLo, valueHi;  // range of every value a sample can interpolate
  ValueCode code;           // of the value arena
  /// Every block whose samples can see a stored value, with the range of the decoded values
  /// they interpolate.
  std::vector<std::pair<Coord, Range>> candidates;
  SkipMap skip;  // under the current transfer function

  /// Makes `skip` the map of a new visibility table and drops the focus sphere's.
  void setVisibility(std::unique_ptr<TransferTable> visibility);

  /// The skip map of a lens' focus sphere: visible values and those in (lo, hi) over the
  /// candidate blocks that meet `within`. Kept for the next frame whose sphere lifts the same
  /// values over the same blocks, so that the masks its rays made serve a lens at rest, its
  /// refinement and its opening animation (they were 3% of a lens frame of the bag).
  std::shared_ptr<SkipMap> sphereSkipMap(float lo, float hi, const openvdb::CoordBBox& within) const;

  /// The skip map in which every value counts as visible, over every candidate block, for frames
  /// that march every cell (no skipping, or skipping that would not be exact). Made on first use
  /// and kept: it does not depend on the transfer function.
  const SkipMap& everyCellMap() const;

  /// A visible block's cells and values, made on first use: a cell is visible iff the table
  /// gives some opacity to the range of its 8 corners, which holds every value interpolated in it.
  [[gnu::always_inline]] const VisibleBlock& visibleBlock(const SkipMap& map, int slot) const {
    VisibleBlock& block = map.visibleBlocks[size_t(slot)];
    if (block.state.load(std::memory_order_acquire) != 2) make(block, map);
    return block;
  }
  /// The entry of a slot of a sparse field as a dense field holds it: kMade | its candidate once
  /// the block is made (-1 if it was found empty), else the slot.
  static int madeEntry(const SkipMap& map, int slot) {
    if (slot < 0) return slot;
    const VisibleBlock& block = map.visibleBlocks[size_t(slot)];
    if (block.state.load(std::memory_order_acquire) != 2) return slot;
    return block.empty() ? -1 : BlockField::kMade | block.candidate;
  }

  /// The block (voxel / 8) a voxel lies in.
  static Coord blockOf(const Coord& voxel) { return Coord(voxel.x() >> 3, voxel.y() >> 3, voxel.z() >> 3); }

  /// Values of every candidate block as codes, made on first use (BlockValues): candidate c's
  /// lie at valueArena + c * BlockValues::kCount. The arena is left uninitialised, so only the
  /// pages of blocks that rays have read take memory.
  std::unique_ptr<BlockValues[]> candidateValues;
  std::unique_ptr<std::uint16_t[]> valueArena;
  bool arenaIndexFits = false;  // arenaGathersReach(candidates): the packet kernel gathers from the arena
  /// Whether the packet kernel's gathers reach every code of an arena of `candidates` blocks:
  /// they take 32-bit byte offsets, half the arena's 32-bit index range (counting codes instead,
  /// a 2048^3 bag's gathers overflowed and crashed every target). Past them codes are read lane
  /// by lane.
  static bool arenaGathersReach(std::size_t candidates) {
    return candidates * BlockValues::kCount * sizeof(std::uint16_t) <= std::size_t(std::numeric_limits<int>::max());
  }

 private:
  /// Fills a skip map for a visibility table, over the candidate blocks that meet `within`
  /// (index space; none: all of them).
  void buildSkipMap(SkipMap& map, std::unique_ptr<TransferTable> visibility,
                    const std::optional<openvdb::CoordBBox>& within = std::nullopt) const;
  const std::uint16_t* valuesOf(int candidate) const;
  [[gnu::noinline]] void make(VisibleBlock& block, const SkipMap& map) const;
  /// The 9^3 values from `origin` (index (x * 9 + y) * 9 + z): the block and the first layer of
  /// its upper neighbours, read from the 8 leaves (or tiles) they lie in.
  void copyValues(const Coord& origin, float* values) const;

  struct SphereMap {
    std::shared_ptr<SkipMap> map;
    float lo = 0.0f, hi = 0.0f;
    openvdb::CoordBBox within;
  };
  mutable SphereMap sphere_;  // the last one made; dropped with the transfer function
  mutable std::mutex sphereMutex_;
  mutable std::unique_ptr<SkipMap> everyCell_;
  mutable std::once_flag everyCellOnce_;
};

}  // namespace voxlens::render_internal
