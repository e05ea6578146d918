#include "SkipMap.h"

#include <algorithm>
#include <array>
#include <thread>

namespace voxlens::render_internal {

ValueCode ValueCode::forValues(float lo, float hi, bool integral) {
  constexpr float kCodes = 65535.0f;
  if (integral && hi - lo <= kCodes) return {lo, 1.0f};
  return {lo, hi > lo ? (hi - lo) / kCodes : 1.0f};
}

void BlockField::build(const std::vector<Coord>& blocks) {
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
  foundEmptyLeftOut_ = 0;
  if (count > capacity_) {  // reused: fresh memory costs page faults on every transfer function
    entries_ = std::make_unique<std::atomic<int>[]>(count);
    capacity_ = count;
  }
  isSlot_.assign(count, 0);
  for (const Coord& b : blocks) isSlot_[index(b)] = 1;
  emptyCubes();
  for (std::size_t slot = 0; slot < blocks.size(); ++slot)
    entries_[index(blocks[slot])].store(int(slot), std::memory_order_relaxed);
}

int BlockField::sparseEntry(const Coord& block) const {
  const auto it = sparseSlots_.find(block);
  return it == sparseSlots_.end() ? -1 : it->second;
}

void BlockField::leaveOutFoundEmpty(int found) const {
  if (sparse_) return;
  const std::size_t count = isSlot_.size();
  const std::lock_guard<std::mutex> lock(cubesMutex_);
  if (found - foundEmptyLeftOut_ < std::max(1, int(count / 4096))) return;
  foundEmptyLeftOut_ = found;
  for (std::size_t i = 0; i < count; ++i) isSlot_[i] = entries_[i].load(std::memory_order_relaxed) >= 0;
  emptyCubes();
}

// Per octant, with the axes turned so that cubes open upwards, a block's side is one more than
// the least of its 7 upper neighbours' (0 at slots, the most outside the box, where nothing is
// visible): the cube at a block is the block and the cubes at those neighbours. Each row first
// takes the least of its neighbours in the rows before at once (independent, so vectorised),
// then sweeps itself for its own neighbour.
void BlockField::emptyCubes() const {
  constexpr int kMost = kSides[7];
  // The code of each side: the largest of kSides it reaches.
  std::array<std::uint8_t, kMost + 1> codeOf{};
  for (int side = 1, code = 0; side <= kMost; ++side) {
    while (code < 7 && kSides[code + 1] <= side) ++code;
    codeOf[size_t(side)] = std::uint8_t(code);
  }
  const int nx = size_.x(), ny = size_.y(), nz = size_.z();
  const std::size_t count = isSlot_.size();
  // sides_ over the box and a layer around it: block (x, y, z) at padded (x + 1, y + 1, z + 1).
  const std::size_t strideY = std::size_t(nz + 2), strideX = std::size_t(ny + 2) * strideY;
  sides_.assign(std::size_t(nx + 2) * strideX, std::uint8_t(kMost));
  codes_.assign(count, 0u);
  std::vector<std::uint8_t> least(static_cast<std::size_t>(nz));
  for (int octant = 0; octant < 8; ++octant) {
    const bool climbsX = octant & 1, climbsY = octant & 2, climbsZ = octant & 4;
    const std::ptrdiff_t aheadX = climbsX ? std::ptrdiff_t(strideX) : -std::ptrdiff_t(strideX);
    const std::ptrdiff_t aheadY = climbsY ? std::ptrdiff_t(strideY) : -std::ptrdiff_t(strideY), aheadZ = climbsZ ? 1 : -1;
    for (int xi = 0; xi < nx; ++xi)
      for (int yi = 0; yi < ny; ++yi) {
        const int x = climbsX ? nx - 1 - xi : xi, y = climbsY ? ny - 1 - yi : yi;
        std::uint8_t* row = sides_.data() + std::size_t(x + 1) * strideX + std::size_t(y + 1) * strideY + 1;
        const std::uint8_t *nextX = row + aheadX, *nextY = row + aheadY, *nextXY = row + aheadX + aheadY;
        for (int z = 0; z < nz; ++z)
          least[size_t(z)] = std::min({nextX[z], nextY[z], nextXY[z], nextX[z + aheadZ], nextY[z + aheadZ], nextXY[z + aheadZ]});
        const std::size_t rowAt = (std::size_t(x) * std::size_t(ny) + std::size_t(y)) * std::size_t(nz);
        for (int zi = 0; zi < nz; ++zi) {
          const int z = climbsZ ? nz - 1 - zi : zi;
          const int side = isSlot_[rowAt + size_t(z)] ? 0 : std::min(kMost, 1 + std::min<int>(least[size_t(z)], row[z + aheadZ]));
          row[z] = std::uint8_t(side);
          codes_[rowAt + size_t(z)] |= std::uint32_t(codeOf[size_t(side)]) << (3 * octant);
        }
      }
  }
  for (std::size_t i = 0; i < count; ++i)
    if (!isSlot_[i]) entries_[i].store(int(~codes_[i]), std::memory_order_relaxed);
}

namespace {

/// Cells of an 8^3 block as bits: cell (x, y, z) at bit (y << 3) | z of word x.
using CellBits = std::array<std::uint64_t, 8>;

/// The cells whose unit cube towards `octant` (the cell and its neighbours ahead along each
/// axis, cells outside the block left out) holds a cell of `cells`: one dilation, axis by axis.
CellBits grownBack(const CellBits& cells, int octant) {
  constexpr std::uint64_t zFirst = 0x0101010101010101ull, zLast = zFirst << 7;  // z = 0 and z = 7 of every row
  const bool climbsX = octant & 1, climbsY = octant & 2, climbsZ = octant & 4;
  CellBits out;
  for (int x = 0; x < 8; ++x) {
    const int ahead = climbsX ? x + 1 : x - 1;
    std::uint64_t w = cells[size_t(x)] | (ahead >= 0 && ahead < 8 ? cells[size_t(ahead)] : 0);
    w |= climbsY ? w >> 8 : w << 8;
    w |= climbsZ ? (w >> 1) & ~zLast : (w << 1) & ~zFirst;
    out[size_t(x)] = w;
  }
  return out;
}

/// SkipMap::cellCodes of a candidate from its visible cells. Per octant, the cube of side k at a
/// cell holds a visible cell iff the cell is among the visible cells grown back k - 1 times
/// (grownBack); so the cells outside the k-th growth are those whose side is at least k, and
/// a cell's side, up to 8, is the number of growths it stays outside, bit-sliced 64 cells at a
/// time (an eighth of the time of the recursion over single cells, which made a cold 512^3 bag
/// frame 80% slower). Cells outside the block never grow in: the cube is clipped to the block,
/// so a cell at a face still reaches across the block along the face.
void writeCellCodes(const SkipMap& map, std::size_t candidate, const CellBits& visible) {
  // Bit i of a byte at bit 4 i of a word: a row's 8 cells as the first bits of their nibbles.
  static const std::array<std::uint32_t, 256> spread = [] {
    std::array<std::uint32_t, 256> s{};
    for (int b = 0; b < 256; ++b)
      for (int i = 0; i < 8; ++i) s[size_t(b)] |= std::uint32_t((b >> i) & 1) << (4 * i);
    return s;
  }();
  for (int octant = 0; octant < SkipMap::kOctants; ++octant) {
    CellBits atLeast[9];  // atLeast[k]: cells whose cube of side k holds no visible cell
    CellBits reach = visible;
    for (int k = 1; k <= 8; ++k) {
      for (int x = 0; x < 8; ++x) atLeast[k][size_t(x)] = ~reach[size_t(x)];
      if (k < 8) reach = grownBack(reach, octant);
    }
    std::uint32_t* codes = map.codesOf(candidate, octant);
    for (int x = 0; x < 8; ++x) {
      // The sides 0 to 8 from the thermometer atLeast[1..8], as binary bit planes.
      const auto t = [&](int k) { return atLeast[k][size_t(x)]; };
      const std::uint64_t b3 = t(8), b2 = t(4) & ~t(8), b1 = (t(2) & ~t(4)) | (t(6) & ~t(8));
      const std::uint64_t b0 = (t(1) & ~t(2)) | (t(3) & ~t(4)) | (t(5) & ~t(6)) | (t(7) & ~t(8));
      for (int y = 0; y < 8; ++y) {
        const auto row = [y](std::uint64_t plane) { return std::size_t((plane >> (8 * y)) & 0xffu); };
        codes[(x << 3) | y] = spread[row(b0)] | spread[row(b1)] << 1 | spread[row(b2)] << 2 | spread[row(b3)] << 3;
      }
    }
  }
}

/// Waits for or claims the making of a lazily made record: true if the caller makes it.
bool claim(std::atomic<int>& state) {
  if (state.load(std::memory_order_acquire) == 2) return false;
  int expected = 0;
  if (state.compare_exchange_strong(expected, 1)) return true;
  while (state.load(std::memory_order_acquire) != 2) std::this_thread::yield();
  return false;
}

}  // namespace

namespace {

/// The value range of every stored 8^3 block of a grid (leaves and tiles), and in the same pass
/// the grid's sampled values (sampledValues()).
std::unordered_map<Coord, Range, CoordHash> blockRanges(const openvdb::FloatGrid& grid, SampledValues& values) {
  std::unordered_map<Coord, Range, CoordHash> blocks;
  const auto& tree = grid.tree();
  values = SampledValues::of(grid.background());
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
    Range r;
    for (auto v = leaf->cbeginValueAll(); v; ++v) {
      r.add(*v);
      values = values.with(SampledValues::of(*v));
    }
    blocks[leaf->origin()] = r;
  }
  forEachTileBlock(tree, [&](const Coord& origin, float value) {
    blocks[origin].add(value);
    values = values.with(SampledValues::of(value));
  });
  return blocks;
}

}  // namespace

VolumeBlocks::VolumeBlocks(const Volume& volume, const std::optional<SampledValues>& given)
    : grid(volume.grid), dims(volume.info.dims), background(volume.grid->background()) {
  SampledValues own;
  const std::unordered_map<Coord, Range, CoordHash> blocks = blockRanges(*volume.grid, own);
  const SampledValues values = given ? *given : own;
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
          else hull.add(background);
        }
  valueLo = values.lo;
  valueHi = values.hi;
  code = ValueCode::forValues(valueLo, valueHi, values.integral);
  // The codes keep the values' order, so a hull's decoded values span its decoded ends.
  for (auto& [origin, hull] : hulls) hull = Range{code.roundTrip(hull.lo), code.roundTrip(hull.hi)};
  candidates.assign(hulls.begin(), hulls.end());
  std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  candidateValues = std::make_unique<BlockValues[]>(candidates.size());
  valueArena.reset(new std::uint16_t[candidates.size() * BlockValues::kCount]);
  arenaIndexFits = arenaGathersReach(candidates.size());
}

void VolumeBlocks::setVisibility(std::unique_ptr<TransferTable> visibility) {
  buildSkipMap(skip, std::move(visibility));
  const std::lock_guard<std::mutex> lock(sphereMutex_);
  sphere_ = {};
}

void VolumeBlocks::buildSkipMap(SkipMap& map, std::unique_ptr<TransferTable> visibility,
                                const std::optional<openvdb::CoordBBox>& within) const {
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
  if (!map.cellCodes) {  // left uninitialised: only the pages of blocks that rays have made take memory
    map.candidates = candidates.size();
    map.cellCodes.reset(new std::uint32_t[candidates.size() * SkipMap::kOctants * SkipMap::kCodeWords]);
  }
  for (size_t slot = 0; slot < visible.size(); ++slot) {
    VisibleBlock& block = map.visibleBlocks[slot];
    block.state.store(0, std::memory_order_relaxed);
    block.candidate = visible[slot];
    block.visibleCells = 0;
  }
  map.slots = visible.size();
  map.skipAll = !map.skipNone && visible.empty();
  map.foundEmpty = 0;
}

std::shared_ptr<SkipMap> VolumeBlocks::sphereSkipMap(float lo, float hi, const openvdb::CoordBBox& within) const {
  const std::lock_guard<std::mutex> lock(sphereMutex_);
  if (!sphere_.map || sphere_.lo != lo || sphere_.hi != hi || sphere_.within != within) {
    auto map = std::make_shared<SkipMap>();
    buildSkipMap(*map, std::make_unique<TransferTable>(skip.visibility->liftedOver(lo, hi)), within);
    sphere_ = SphereMap{std::move(map), lo, hi, within};
  }
  return sphere_.map;
}

const SkipMap& VolumeBlocks::everyCellMap() const {
  std::call_once(everyCellOnce_, [&] {
    const TransferFunction everything({{valueLo, 1.0f, 1.0f, 1.0f}}, {{valueLo, 1.0f}});
    everyCell_ = std::make_unique<SkipMap>();
    buildSkipMap(*everyCell_, std::make_unique<TransferTable>(everything, valueLo, valueHi, 1.0));
  });
  return *everyCell_;
}

const std::uint16_t* VolumeBlocks::valuesOf(int candidate) const {
  BlockValues& block = candidateValues[size_t(candidate)];
  std::uint16_t* codes = valueArena.get() + size_t(candidate) * BlockValues::kCount;
  if (claim(block.state)) {
    float values[BlockValues::kCount];
    copyValues(candidates[size_t(candidate)].first, values);
    for (int i = 0; i < BlockValues::kCount; ++i) codes[i] = code.encode(values[i]);
    block.state.store(2, std::memory_order_release);
  }
  return codes;
}

void VolumeBlocks::make(VisibleBlock& block, const SkipMap& map) const {
  if (!claim(block.state)) return;
  const TransferTable& visibility = *map.visibility;
  constexpr int n = VisibleBlock::kSide;
  const std::uint16_t* values = valuesOf(block.candidate);
  // Corner ranges of the 8^3 cells, one axis at a time (a cell's range is that of its 2^3
  // corners), over the values as the kernel decodes them.
  float v[BlockValues::kCount];
  for (int i = 0; i < BlockValues::kCount; ++i) v[i] = code.decode(values[i]);
  float lo[8 * 9 * 9], hi[8 * 9 * 9];  // reduced along x: index (x * 9 + y) * 9 + z
  CellBits visible{};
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
          visible[size_t(x)] |= std::uint64_t(1) << ((y << 3) | z);
          ++block.visibleCells;
        }
      }
  writeCellCodes(map, std::size_t(block.candidate), visible);
  // The entry before the state: a ray that waited for the block reads the entry next.
  const Coord at = blockOf(candidates[size_t(block.candidate)].first);
  if (block.empty()) {
    map.field.markEmpty(at);
    map.foundEmpty.fetch_add(1, std::memory_order_relaxed);
  } else {
    map.field.markMade(at, block.candidate);
  }
  block.state.store(2, std::memory_order_release);
}

void VolumeBlocks::copyValues(const Coord& origin, float* values) const {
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

}  // namespace voxlens::render_internal
