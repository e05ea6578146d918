/// @file ViewMasks.h
/// @brief Which voxels a frame shows (RenderSettings::view) and draws grey (RenderSettings::grey),
/// per block for the packet kernel.
#pragma once

#include "SkipMap.h"

#include <voxlens/render/Raycaster.h>

#include <atomic>
#include <cstdint>
#include <memory>

namespace voxlens::render_internal {

/// A frame's view and grey mask over the candidate blocks' 9^3 voxels (the values a block's
/// cells interpolate), made for each block when a ray first samples it: most blocks are shown
/// whole and not grey, or (isolating a selection) hidden whole.
class ViewMasks {
 public:
  /// How a block's voxels are shown (Record::state once made).
  enum : int { kUnmade = 0, kMaking = 1, kPlain = 2 /* all shown, none grey */, kHidden = 3, kMixed = 4 };
  /// Words of a mixed block's bits: 729 shown bits, then 729 grey bits (voxel (x * 9 + y) * 9 + z
  /// is bit v % 32 of word v / 32).
  static constexpr int kWordsPerSet = (BlockValues::kCount + 31) / 32;
  static constexpr int kWords = 2 * kWordsPerSet;

  ViewMasks(const VolumeBlocks& blocks, const RenderSettings& settings);

  /// The state of a candidate block's record, made on first use.
  [[gnu::always_inline]] int state(int candidate) const {
    const int s = states_[size_t(candidate)].load(std::memory_order_acquire);
    return s >= kPlain ? s : make(candidate);
  }
  /// A mixed block's bits (kWords words).
  const std::uint32_t* bits(int candidate) const { return bits_.get() + size_t(candidate) * kWords; }

  /// For the packet kernel's gathers: the states and the bits of every candidate.
  const std::atomic<int>* stateData() const { return states_.get(); }
  const std::uint32_t* bitData() const { return bits_.get(); }

 private:
  [[gnu::noinline]] int make(int candidate) const;

  const VolumeBlocks& blocks_;
  const openvdb::MaskGrid* view_;
  bool viewOnly_;
  const openvdb::MaskGrid* grey_;
  std::unique_ptr<std::atomic<int>[]> states_;
  std::unique_ptr<std::uint32_t[]> bits_;  // uninitialised: only mixed blocks' pages are touched
};

}  // namespace voxlens::render_internal
