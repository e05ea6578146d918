/// @file Samplers.h
/// @brief Trilinear samples of the sparse grid for the single-ray march: over a skip map's
/// visible blocks (cells it rules out are skipped), or every cell from the tree, with a view
/// that hides voxels and a mask that greys them.
#pragma once

#include "RayGeometry.h"
#include "SkipMap.h"
#include "ViewMasks.h"

#include <voxlens/render/Raycaster.h>

#include <optional>

namespace voxlens::render_internal {

using openvdb::Vec3s;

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

/// Trilinear samples of the sparse grid. With a skip map, cells its visible blocks rule out are
/// skipped and corners come from the blocks' copies; without, from one leaf lookup when the cell
/// lies inside a leaf. Corners are kept while samples stay in the same cell.
class GridSampler {
 public:
  using LeafT = openvdb::FloatTree::LeafNodeType;
  using MaskAccessor = openvdb::tree::ValueAccessor<const openvdb::MaskTree, false>;
  GridSampler(const VolumeBlocks& impl, const SkipMap* skip, const RenderSettings& settings)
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
        visible_ = cellShown_ = maskOf(i, j, k);
        if (visible_) {
          const float* corner = block_->at(i & 7, j & 7, k & 7);
          for (int c = 0; c < 8; ++c) cell_.v[c] = corner[VisibleBlock::kCorner[c]];
        }
      } else {
        visible_ = cellShown_ = true;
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
  /// empty cube of blocks, an empty block, or the empty cells around it in its block), or -1
  /// for a cell the skip map shows and the view hides (only the cell is known).
  [[gnu::always_inline]] double emptyRegionExit(const RayFrame& f) const {
    if (cellShown_) return -1.0;
    return emptyRegionExitOutOfLine(f);
  }

 private:
  [[gnu::noinline]] double emptyRegionExitOutOfLine(const RayFrame& f) const {
    if (!block_) {
      // The cube of blocks around this one that the field says is empty (BlockField).
      const int radius = entry_ < 0 ? -entry_ - 1 : 0;
      const Coord lo = blockOrigin_ - Coord(radius * kBlock);
      return exitOfBox(f, lo, lo + Coord((2 * radius + 1) * kBlock));
    }
    if (block_->empty()) return exitOfBox(f, blockOrigin_, blockOrigin_ + Coord(kBlock));
    Coord lo, hi;
    block_->emptyBox(Coord(cellIjk_[0], cellIjk_[1], cellIjk_[2]), lo, hi);
    return exitOfBox(f, lo, hi);
  }

  [[gnu::always_inline]] bool maskOf(int i, int j, int k) {
    const Coord origin(i & ~7, j & ~7, k & ~7);
    if (origin != blockOrigin_) {
      blockOrigin_ = origin;
      entry_ = skip_->field.entry(VolumeBlocks::blockOf(origin));
      block_ = entry_ >= 0 ? &impl_.visibleBlock(*skip_, entry_) : nullptr;
    }
    return block_ && block_->visible(i & 7, j & 7, k & 7);
  }
  void fetchCorners(const Coord& ijk) {
    const LeafT* leaf = values_.probeConstLeaf(ijk);
    if (leaf && (ijk.x() & 7) < 7 && (ijk.y() & 7) < 7 && (ijk.z() & 7) < 7) {
      const float* data = leaf->buffer().data() + LeafT::coordToOffset(ijk);
      for (int c = 0; c < 8; ++c) cell_.v[c] = data[kLeafCorner[c]];
    } else {
      for (int c = 0; c < 8; ++c) cell_.v[c] = values_.getValue(ijk.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
    }
  }

  const VolumeBlocks& impl_;
  const SkipMap* skip_;
  bool useMasks_;
  // Unregistered accessors: registering one with the tree per ray costs a lock and an allocation.
  openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> values_;
  int cellIjk_[3] = {std::numeric_limits<int>::min(), 0, 0};
  bool visible_ = false;
  bool cellShown_ = false;  // the skip map shows the cell (the view may still hide it)
  Cell cell_;
  Coord blockOrigin_{std::numeric_limits<int>::min()};
  int entry_ = -1;  // the block's BlockField entry
  const VisibleBlock* block_ = nullptr;
  std::optional<MaskAccessor> view_, grey_;
  bool viewOnly_ = false, cutAway_ = true;
  std::uint8_t shownCorners_ = 0xff, greyCorners_ = 0;
  bool greySample_ = false;
};

}  // namespace voxlens::render_internal
