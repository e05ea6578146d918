#include "ViewMasks.h"

#include <thread>

namespace voxlens::render_internal {

namespace {

using MaskAccessor = openvdb::tree::ValueAccessor<const openvdb::MaskTree, false>;
using MaskLeaf = openvdb::MaskTree::LeafNodeType;

/// Whether each of the 9^3 voxels from `origin` is on in a mask, as bits (voxel (x * 9 + y) * 9 + z);
/// returns how many are.
int voxelsOn(MaskAccessor& mask, const Coord& origin, std::uint32_t* bits) {
  constexpr int n = BlockValues::kSide;
  const MaskLeaf* leaves[8];
  bool tileOn[8];
  for (int c = 0; c < 8; ++c) {
    const Coord corner = origin.offsetBy((c & 1) * kBlock, ((c >> 1) & 1) * kBlock, ((c >> 2) & 1) * kBlock);
    leaves[c] = mask.probeConstLeaf(corner);
    tileOn[c] = !leaves[c] && mask.isValueOn(corner);
  }
  std::fill(bits, bits + ViewMasks::kWordsPerSet, 0u);
  int on = 0;
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z) {
        const int c = (x >> 3) | ((y >> 3) << 1) | ((z >> 3) << 2);
        const bool isOn = leaves[c] ? leaves[c]->isValueOn(MaskLeaf::coordToOffset(Coord(x & 7, y & 7, z & 7))) : tileOn[c];
        if (!isOn) continue;
        const int v = (x * n + y) * n + z;
        bits[v >> 5] |= 1u << (v & 31);
        ++on;
      }
  return on;
}

}  // namespace

ViewMasks::ViewMasks(const VolumeBlocks& blocks, const RenderSettings& settings)
    : blocks_(blocks), view_(settings.view.mask), viewOnly_(settings.view.only), grey_(settings.grey),
      states_(std::make_unique<std::atomic<int>[]>(blocks.candidates.size())),
      bits_(new std::uint32_t[blocks.candidates.size() * kWords]) {}

int ViewMasks::make(int candidate) const {
  std::atomic<int>& s = states_[size_t(candidate)];
  int expected = kUnmade;
  if (!s.compare_exchange_strong(expected, kMaking)) {
    while ((expected = s.load(std::memory_order_acquire)) < kPlain) std::this_thread::yield();
    return expected;
  }
  const Coord origin = blocks_.candidates[size_t(candidate)].first;
  std::uint32_t* shown = bits_.get() + size_t(candidate) * kWords;
  std::uint32_t* grey = shown + kWordsPerSet;
  int shownCount = BlockValues::kCount, greyCount = 0;
  if (view_) {
    MaskAccessor view(view_->tree());
    const int on = voxelsOn(view, origin, shown);
    shownCount = viewOnly_ ? on : BlockValues::kCount - on;
    if (!viewOnly_)
      for (int w = 0; w < kWordsPerSet; ++w) shown[w] = ~shown[w];  // hidden: the voxels in the mask
  } else {
    std::fill(shown, shown + kWordsPerSet, ~0u);
  }
  if (grey_) {
    MaskAccessor greyMask(grey_->tree());
    greyCount = voxelsOn(greyMask, origin, grey);
  } else {
    std::fill(grey, grey + kWordsPerSet, 0u);
  }
  const int state = shownCount == 0 ? kHidden : (shownCount == BlockValues::kCount && greyCount == 0) ? kPlain : kMixed;
  s.store(state, std::memory_order_release);
  return state;
}

}  // namespace voxlens::render_internal
