// The raycaster's empty-space structure on its own (render/src/SkipMap.h): whatever it says is
// empty in each octant of ray directions, the block field's cubes of blocks, empty blocks and
// the cubes of cells ahead of invisible cells, holds no value the transfer function shows, and
// those cubes are the largest there are (of the sides the block field codes). Skipping that changes nothing and
// skipping that really skips are checked through frames (test_raycaster.cpp).
#include "ReferenceRenderer.h"

#include "Footprint.h"
#include "FrameTracer.h"
#include "SkipMap.h"

#include <voxlens/ingest/Synth.h>

#include <gtest/gtest.h>

#include <cstring>
#include <optional>
#include <random>
#include <set>
#include <tuple>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;
using render_internal::BlockField;
using render_internal::Composite;
using render_internal::Footprint;
using render_internal::FrameTracer;
using render_internal::NoSampleObserver;
using render_internal::SkipMap;
using render_internal::TransferTable;
using render_internal::ValueCode;
using render_internal::VisibleBlock;
using render_internal::VolumeBlocks;

/// The first voxel of block b.
Coord voxelOf(const Coord& b) { return Coord(b.x() * 8, b.y() * 8, b.z() * 8); }

/// The box [lo, hi) of voxels about the cell at ijk that the map says holds no visible value for
/// rays heading into `octant` (bit a: axis a climbs), or false where the cell can be visible.
bool emptyBoxAround(const VolumeBlocks& blocks, const SkipMap& map, const Coord& ijk, int octant, Coord& lo, Coord& hi) {
  const Coord block(ijk.x() >> 3, ijk.y() >> 3, ijk.z() >> 3);
  const int entry = map.field.entry(block);
  if (entry < 0) {  // the empty cube of blocks ahead
    const int side = BlockField::emptySide(entry, octant);
    for (int a = 0; a < 3; ++a) {
      const bool climbs = (octant >> a) & 1;
      lo[a] = 8 * (climbs ? block[a] : block[a] - side + 1);
      hi[a] = 8 * (climbs ? block[a] + side : block[a] + 1);
    }
    return true;
  }
  // A slot until its block is made, then its candidate.
  const int candidate = entry & BlockField::kMade ? entry & ~BlockField::kMade : blocks.visibleBlock(map, entry).candidate;
  const Coord cell(ijk.x() & 7, ijk.y() & 7, ijk.z() & 7), blockLo = voxelOf(block);
  const int side = map.cellCode(size_t(candidate), cell, octant);
  if (side == 0) return false;
  for (int a = 0; a < 3; ++a) {
    const bool climbs = (octant >> a) & 1;
    lo[a] = std::max(blockLo[a], climbs ? ijk[a] : ijk[a] - side + 1);
    hi[a] = std::min(blockLo[a] + 8, climbs ? ijk[a] + side : ijk[a] + 1);
  }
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
      if (!emptyBoxAround(blocks, blocks.skip, Coord::floor(p), n % 8, lo, hi)) {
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

TEST(SkipMap, CellCubesAreTheLargestEmptyOnesInEveryOctant) {
  // Checked by brute force against the cells the codes mark visible, which must be the same in
  // every octant: each invisible cell's cube, clipped to its block, holds no visible cell, and
  // one more cell of side would take one in (or leave the block along every axis).
  const Volume bag = synthBaggage(96);
  VolumeBlocks blocks(bag, sampledValues(*bag.grid));
  blocks.setVisibility(std::make_unique<TransferTable>(baggagePreset(2.0), blocks.valueLo, blocks.valueHi, 1.0));
  const SkipMap& map = blocks.skip;
  int checked = 0, beyondOne = 0;
  for (size_t slot = 0; slot < map.slots; slot += 7) {
    const size_t candidate = size_t(blocks.visibleBlock(map, int(slot)).candidate);
    bool visible[8][8][8];
    for (int x = 0; x < 8; ++x)
      for (int y = 0; y < 8; ++y)
        for (int z = 0; z < 8; ++z) visible[x][y][z] = map.cellCode(candidate, Coord(x, y, z), 0) == 0;
    const auto anyVisible = [&](const Coord& cell, int octant, int side) {
      Coord lo, hi;
      for (int a = 0; a < 3; ++a) {
        const bool climbs = (octant >> a) & 1;
        lo[a] = std::max(0, climbs ? cell[a] : cell[a] - side + 1);
        hi[a] = std::min(8, climbs ? cell[a] + side : cell[a] + 1);
      }
      for (int x = lo.x(); x < hi.x(); ++x)
        for (int y = lo.y(); y < hi.y(); ++y)
          for (int z = lo.z(); z < hi.z(); ++z)
            if (visible[x][y][z]) return true;
      return false;
    };
    for (int octant = 0; octant < SkipMap::kOctants; ++octant)
      for (int c = 0; c < 512; c += 3) {
        const Coord cell(c >> 6, (c >> 3) & 7, c & 7);
        const int side = map.cellCode(candidate, cell, octant);
        ASSERT_EQ(side == 0, visible[cell.x()][cell.y()][cell.z()]) << "slot " << slot << " octant " << octant;
        if (side == 0) continue;
        ASSERT_LE(side, 8);
        ASSERT_FALSE(anyVisible(cell, octant, side)) << "slot " << slot << " octant " << octant << " cell " << cell;
        if (side < 8)
          ASSERT_TRUE(anyVisible(cell, octant, side + 1)) << "slot " << slot << " octant " << octant << " cell " << cell << ": side " << side << " is not the largest";
        ++checked;
        beyondOne += side > 1;
      }
  }
  EXPECT_GT(checked, 10000);
  EXPECT_GT(beyondOne, checked / 4);
}

TEST(SkipMap, BlocksFoundEmptyLeaveTheFieldsCubes) {
  // Once every block's mask is made, each entry that is no slot must code, in each octant, the
  // largest side of BlockField::kSides whose cube holds no block with a visible cell, found by
  // brute force (the box's outside holds none).
  const Volume bag = synthBaggage(96);
  VolumeBlocks blocks(bag, sampledValues(*bag.grid));
  blocks.setVisibility(std::make_unique<TransferTable>(baggagePreset(2.0), blocks.valueLo, blocks.valueHi, 1.0));
  const SkipMap& map = blocks.skip;
  std::vector<Coord> shown;  // blocks with a visible cell
  std::set<int> shownCandidates;
  for (size_t slot = 0; slot < map.slots; ++slot) {
    const VisibleBlock& visible = blocks.visibleBlock(map, int(slot));
    if (visible.empty()) continue;
    shown.push_back(VolumeBlocks::blockOf(blocks.candidates[size_t(visible.candidate)].first));
    shownCandidates.insert(visible.candidate);
  }
  ASSERT_GT(map.foundEmpty.load(), 10);
  const Coord lo = map.field.blockLo(), size = map.field.blockSize();
  const auto entries = [&] {
    std::vector<int> all;
    for (int x = 0; x < size.x(); ++x)
      for (int y = 0; y < size.y(); ++y)
        for (int z = 0; z < size.z(); ++z) all.push_back(map.field.entry(lo + Coord(x, y, z)));
    return all;
  };
  const std::vector<int> before = entries();
  map.leaveOutFoundEmpty();
  const std::vector<int> after = entries();
  const auto holdsShown = [&](const Coord& block, int octant, int side) {
    for (const Coord& b : shown) {
      bool inside = true;
      for (int a = 0; a < 3; ++a) {
        const int ahead = (octant >> a) & 1 ? b[a] - block[a] : block[a] - b[a];
        inside = inside && ahead >= 0 && ahead < side;
      }
      if (inside) return true;
    }
    return false;
  };
  int wider = 0, wide = 0;
  for (size_t i = 0; i < after.size(); ++i) {
    const Coord block = lo + Coord(int(i) / (size.y() * size.z()), (int(i) / size.z()) % size.y(), int(i) % size.z());
    if (after[i] >= 0) {
      ASSERT_EQ(after[i], before[i]);
      ASSERT_TRUE(after[i] & BlockField::kMade) << block << ": made, it names its candidate";
      ASSERT_TRUE(shownCandidates.count(after[i] & ~BlockField::kMade)) << block << ": a block found empty is still in the field";
      ASSERT_EQ(VolumeBlocks::blockOf(blocks.candidates[size_t(after[i] & ~BlockField::kMade)].first), block);
      continue;
    }
    for (int octant = 0; octant < SkipMap::kOctants; ++octant) {
      const int side = BlockField::emptySide(after[i], octant);
      ASSERT_FALSE(holdsShown(block, octant, side)) << block << " octant " << octant << " side " << side;
      const int* next = std::upper_bound(std::begin(BlockField::kSides), std::end(BlockField::kSides), side);
      if (next != std::end(BlockField::kSides))
        ASSERT_TRUE(holdsShown(block, octant, *next)) << block << " octant " << octant << ": side " << side << " is not the largest";
      wider += before[i] < 0 && side > BlockField::emptySide(before[i], octant);
      wide += side > 1;
    }
  }
  EXPECT_GT(wider, 10) << "cubes that grew";
  EXPECT_GT(wide, 100) << "cubes of more than a block";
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

TEST(SkipMap, ArenasPastTheGathersReachRenderAsGatheredOnes) {
  // An arena past the gathers' 32-bit offsets (a 2048^3 bag's) has its values and cell codes
  // read lane by lane; pretending a small bag's is that wide must give the same frame, bit for bit.
  const Volume bag = synthBaggage(64);
  const TransferFunction tf = baggagePreset(2.0);
  RenderSettings settings;
  settings.width = 96;
  settings.height = 64;
  std::vector<Composite> frames[2];
  for (int wide = 0; wide < 2; ++wide) {
    VolumeBlocks blocks(bag, sampledValues(*bag.grid));
    blocks.arenaIndexFits = !wide;
    blocks.setVisibility(std::make_unique<TransferTable>(tf, blocks.valueLo, blocks.valueHi, 1.0));
    const Raycaster raycaster(bag);
    const Camera camera = Camera::fitted(raycaster.worldBounds(), 30.0, 20.0, 1.3);
    const FrameTracer tracer(blocks, tf, camera, settings);
    std::vector<Composite>& frame = frames[wide];
    frame.resize(size_t(settings.width * settings.height));
    NoSampleObserver none;
    tracer.traceRays(
        int(frame.size()), [&](int i) { return FrameTracer::RayAt{i % settings.width + 0.5, i / settings.width + 0.5, 0.0}; }, none,
        [&](int i, const Composite& acc) { frame[size_t(i)] = acc; });
  }
  std::uint64_t samples = 0;
  for (size_t i = 0; i < frames[0].size(); ++i) {
    const Composite &gathered = frames[0][i], &wide = frames[1][i];
    ASSERT_EQ(std::memcmp(&gathered.out, &wide.out, sizeof(gathered.out)), 0) << "pixel " << i;
    ASSERT_EQ(gathered.samples, wide.samples) << "pixel " << i;
    samples += gathered.samples;
  }
  EXPECT_GT(samples, 10000u);
}

TEST(Footprint, CoversEveryPixelWhoseRayShowsSomethingAndLeavesOutTheRest) {
  // Three small cubes in a box of voxels four times as deep as wide (as a CT's slices are
  // thick): under cameras from several sides, zoomed in past the image's edges and
  // orthographic, every pixel the independent reference shows anything at is covered, and
  // most of the box's outline is not.
  Volume cubes;
  cubes.grid = openvdb::FloatGrid::create(0.0f);
  cubes.grid->setTransform(openvdb::math::Transform::createLinearTransform(openvdb::Mat4d(
      openvdb::Vec4d(0.5, 0, 0, 0), openvdb::Vec4d(0, 0.5, 0, 0), openvdb::Vec4d(0, 0, 2.0, 0), openvdb::Vec4d(3, -2, 1, 1))));
  for (const Coord& corner : {Coord(6, 50, 3), Coord(60, 20, 14), Coord(100, 100, 26)})
    cubes.grid->tree().fill(openvdb::CoordBBox(corner, corner.offsetBy(5)), 1.0f, true);
  cubes.info.dims = Coord(112, 112, 32);
  cubes.info.valueMax = 1.0f;
  const TransferFunction tf({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.4f, 0.0f}, {0.5f, 0.5f}});
  const test::DenseVolume dense = test::denseCopy(cubes);
  VolumeBlocks blocks(cubes, sampledValues(*cubes.grid));
  blocks.setVisibility(std::make_unique<TransferTable>(tf, blocks.valueLo, blocks.valueHi, 1.0));
  const Raycaster raycaster(cubes);
  RenderSettings settings;
  settings.width = 120;
  settings.height = 80;
  settings.shading.enabled = false;
  std::vector<Camera> cameras;
  for (const auto& [azimuth, elevation, zoom] : {std::tuple{0.0, 0.0, 1.0}, {35.0, 70.0, 1.0}, {200.0, -30.0, 1.2}, {90.0, 10.0, 3.0}})
    cameras.push_back(Camera::fitted(raycaster.worldBounds(), azimuth, elevation, zoom));
  Camera orthographic = cameras[1];
  orthographic.orthographic = true;
  orthographic.orthoHeight = 60.0;
  cameras.push_back(orthographic);
  for (const Camera& camera : cameras) {
    Footprint footprint(camera, settings.width, settings.height);
    footprint.cover(blocks, blocks.skip);
    const Image reference = test::referenceRender(dense, tf, camera, settings);
    int shown = 0, covered = 0;
    for (int y = 0; y < settings.height; ++y)
      for (int x = 0; x < settings.width; ++x) {
        const bool covers = footprint.covers(x + 0.5, y + 0.5);
        covered += covers;
        if (reference.pixels[size_t(y) * size_t(settings.width) + size_t(x)].a <= 0.0f) continue;
        ++shown;
        ASSERT_TRUE(covers) << "pixel " << x << ", " << y << " shows a cube, seen from " << camera.eye();
      }
    EXPECT_GT(shown, 20) << "seen from " << camera.eye();
    EXPECT_LT(covered, settings.width * settings.height / 2) << "seen from " << camera.eye();
  }
}

/// A bag's voxels copied to each of `offsets` (index space), in a volume that holds them all.
Volume bagsAt(const std::vector<Coord>& offsets) {
  const Volume bag = synthBaggage(32);
  Volume copies = bag;  // its facts; the grid is made anew
  copies.grid = openvdb::FloatGrid::create(bag.grid->background());
  copies.grid->setTransform(bag.grid->transform().copy());
  auto accessor = copies.grid->getAccessor();
  for (const Coord& offset : offsets) {
    for (auto leaf = bag.grid->tree().cbeginLeaf(); leaf; ++leaf)
      for (auto v = leaf->cbeginValueAll(); v; ++v) accessor.setValue(v.getCoord() + offset, *v);
    copies.info.dims = Coord::maxComponent(copies.info.dims, bag.info.dims + offset);
  }
  return copies;
}

TEST(SkipMap, AFieldTooWideForEntriesRendersAsADenseOne) {
  // A bag at the far corner of a 2112^3 box, alone and with three more copies at the box's
  // other corners: these spread the visible blocks over 264^3 blocks, too many for the dense
  // field, and lookups go lane by lane through a table of slots. Seen from outside the far
  // corner (the other copies out of view), the frames must be the same.
  const Coord far(2080);
  const Volume alone = bagsAt({far}), spread = bagsAt({far, Coord(0, 2080, 2080), Coord(2080, 0, 2080), Coord(2080, 2080, 0)});
  ASSERT_EQ(alone.info.dims, spread.info.dims);
  VolumeBlocks blocks(spread, sampledValues(*spread.grid));
  blocks.setVisibility(std::make_unique<TransferTable>(baggagePreset(2.0), blocks.valueLo, blocks.valueHi, 1.0));
  ASSERT_TRUE(blocks.skip.field.sparse());
  Raycaster dense(alone), sparse(spread);
  dense.setTransferFunction(baggagePreset(2.0));
  sparse.setTransferFunction(baggagePreset(2.0));
  const openvdb::BBoxd bag = alone.grid->transform().indexToWorld(openvdb::CoordBBox(far, far + Coord(31)));
  std::optional<Camera> camera;  // a view from outside the far corner
  for (double azimuth = 0.0; azimuth < 360.0 && !camera; azimuth += 15.0)
    for (double elevation = -60.0; elevation <= 60.0 && !camera; elevation += 15.0) {
      const Camera c = Camera::fitted(bag, azimuth, elevation, 1.3);
      if ((c.eye() - c.target).unit().dot(Vec3d(1.0).unit()) > 0.9) camera = c;
    }
  ASSERT_TRUE(camera.has_value());
  RenderSettings settings;
  settings.width = 96;
  settings.height = 64;
  for (int frame = 0; frame < 2; ++frame) {  // the first makes the blocks, the second reads them made
    Image denseImage, sparseImage;
    RenderStats denseStats, sparseStats;
    dense.render(*camera, settings, denseImage, nullptr, &denseStats);
    sparse.render(*camera, settings, sparseImage, nullptr, &sparseStats);
    ASSERT_EQ(denseStats.samples, sparseStats.samples) << "frame " << frame;
    EXPECT_GT(denseStats.samples, 3000u);
    for (size_t i = 0; i < denseImage.pixels.size(); ++i)
      ASSERT_EQ(std::memcmp(&denseImage.pixels[i], &sparseImage.pixels[i], sizeof(denseImage.pixels[i])), 0)
          << "frame " << frame << " pixel " << i;
  }
}

}  // namespace
}  // namespace voxlens
