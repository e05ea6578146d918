// The raycaster's empty-space structure on its own (render/src/SkipMap.h): whatever it says is
// empty, the block field's cubes of blocks, empty blocks and the empty cubes of cells around
// invisible cells, holds no value the transfer function shows. Skipping that changes nothing and
// skipping that really skips are checked through frames (test_raycaster.cpp).
#include "ReferenceRenderer.h"

#include "SkipMap.h"

#include <voxlens/ingest/Synth.h>

#include <gtest/gtest.h>

#include <random>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;
using render_internal::SkipMap;
using render_internal::TransferTable;
using render_internal::ValueCode;
using render_internal::VisibleBlock;
using render_internal::VolumeBlocks;

/// The first voxel of block b.
Coord voxelOf(const Coord& b) { return Coord(b.x() * 8, b.y() * 8, b.z() * 8); }

/// The box [lo, hi) of voxels around the cell at ijk that the map says holds no visible value, or
/// false where the cell can be visible.
bool emptyBoxAround(const VolumeBlocks& blocks, const SkipMap& map, const Coord& ijk, Coord& lo, Coord& hi) {
  const Coord block(ijk.x() >> 3, ijk.y() >> 3, ijk.z() >> 3);
  const int entry = map.field.entry(block);
  if (entry < 0) {  // no visible block within Chebyshev distance -entry - 1
    const int r = -entry - 1;
    lo = voxelOf(block - Coord(r));
    hi = voxelOf(block + Coord(r + 1));
    return true;
  }
  const VisibleBlock& visible = blocks.visibleBlock(map, entry);
  const Coord cell(ijk.x() & 7, ijk.y() & 7, ijk.z() & 7), blockLo = voxelOf(block);
  const int code = visible.cellCode(cell);
  if (code == 0) return false;
  const int r = code - 1;
  lo = Coord::maxComponent(blockLo, ijk - Coord(r));
  hi = Coord::minComponent(blockLo + Coord(8), ijk + Coord(r + 1));
  return true;
}

TEST(SkipMap, WhatItRulesOutShowsNothing) {
  const Volume bag = synthBaggage(96);
  const test::DenseVolume dense = test::denseCopy(bag);
  VolumeBlocks blocks(bag, sampledValues(*bag.grid));
  const Vec3d top = (bag.info.dims - Coord(1)).asVec3d();
  std::mt19937 random(7);
  for (double preset : {0.0, 2.0, 5.0}) {
    blocks.setVisibility(std::make_unique<TransferTable>(baggagePreset(preset), blocks.valueLo, blocks.valueHi, 1.0));
    const TransferTable& visibility = *blocks.skip.visibility;
    std::uniform_real_distribution<double> inVolume(0.0, 1.0);
    int ruledOut = 0, wide = 0, shownSampled = 0;
    for (int n = 0; n < 20000; ++n) {
      const Vec3d p(inVolume(random) * top.x(), inVolume(random) * top.y(), inVolume(random) * top.z());
      Coord lo, hi;
      if (!emptyBoxAround(blocks, blocks.skip, Coord::floor(p), lo, hi)) {
        shownSampled += visibility(float(test::valueAt(dense, p))).a > 0.0f;
        continue;
      }
      ++ruledOut;
      wide += (hi - lo).x() > 1;
      // Points anywhere in the box, inside the sampled volume [0, dims - 1]^3.
      for (int q = 0; q < 8; ++q) {
        Vec3d at;
        for (int a = 0; a < 3; ++a)
          at[a] = std::clamp(lo[a] + inVolume(random) * (hi[a] - lo[a]) * 0.999999, 0.0, top[a]);
        const float value = float(test::valueAt(dense, at));
        ASSERT_EQ(visibility(value).a, 0.0f) << "preset " << preset << ": value " << value << " at " << at
                                             << " in the empty box " << lo << " .. " << hi;
      }
    }
    EXPECT_GT(ruledOut, 2000) << "preset " << preset;
    EXPECT_GT(wide, 500) << "preset " << preset << ": leaps wider than a cell";
    EXPECT_GT(shownSampled, 20) << "preset " << preset << ": cells it keeps show something";
  }
}

TEST(ValueCode, IntegersOverSixteenBitsStayExactAndOthersRoundWithinHalfAStep) {
  // HU of a CT: integers over 4,000 values keep every value.
  const ValueCode hu = ValueCode::forValues(-1024.0f, 3071.0f, true);
  for (int v = -1024; v <= 3071; ++v) ASSERT_EQ(hu.roundTrip(float(v)), float(v));
  // Integers over more than 65,536 values, and fractions, round to 1/65535 of the span.
  for (const ValueCode code : {ValueCode::forValues(0.0f, 1e6f, true), ValueCode::forValues(-2.5f, 7.25f, false)}) {
    const float lo = code.lo, hi = code.lo + 65535.0f * code.step;
    std::mt19937 random(3);
    std::uniform_real_distribution<float> within(lo, hi);
    float previous = lo;
    std::vector<float> values(10000);
    for (float& v : values) v = within(random);
    std::sort(values.begin(), values.end());
    for (float v : values) {
      // Half a step, and the float rounding of the code's arithmetic.
      const float rounding = 4.0f * std::numeric_limits<float>::epsilon() * std::max(std::abs(lo), std::abs(hi));
      ASSERT_LE(std::abs(code.roundTrip(v) - v), 0.5f * code.step + rounding) << v;
      ASSERT_GE(code.roundTrip(v), previous) << "the codes keep the values' order";
      previous = code.roundTrip(v);
    }
    EXPECT_EQ(code.roundTrip(lo), lo);
    EXPECT_EQ(code.roundTrip(hi + 1.0f), code.roundTrip(hi)) << "values past the span clamp to its end";
  }
}

TEST(ValueCode, AVolumeOfIntegersIsCodedExactly) {
  // A scan of whole numbers (as CT's HU are) keeps step 1; the synthetic bag's fractions do not.
  Volume scan = synthBaggage(32);
  for (auto v = scan.grid->beginValueAll(); v; ++v) v.setValue(std::round(*v));
  EXPECT_EQ(VolumeBlocks(scan, sampledValues(*scan.grid)).code.step, 1.0f);
  const Volume small = synthBaggage(32);
  const VolumeBlocks bag(small, sampledValues(*small.grid));
  EXPECT_FLOAT_EQ(bag.code.step, (bag.valueHi - bag.valueLo) / 65535.0f);
}

TEST(SkipMap, ArenaGathersTakeByteOffsets) {
  // The kernel gathers 16-bit codes by 32-bit byte offsets: the last code of the last block
  // must lie within 2^31 - 1 bytes, not 2^31 - 1 codes (a 2048^3 bag crashed between the two).
  const std::size_t bytesPerBlock = std::size_t(render_internal::BlockValues::kCount) * 2;
  const std::size_t reach = std::size_t(std::numeric_limits<int>::max()) / bytesPerBlock;
  EXPECT_TRUE(VolumeBlocks::arenaGathersReach(reach));
  EXPECT_FALSE(VolumeBlocks::arenaGathersReach(reach + 1));
  EXPECT_FALSE(VolumeBlocks::arenaGathersReach(std::size_t(std::numeric_limits<int>::max()) / render_internal::BlockValues::kCount));
}

}  // namespace
}  // namespace voxlens
