#include <voxlens/sparse/Selection.h>

#include <voxlens/sparse/CoordHash.h>
#include <openvdb/tools/Morphology.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>

namespace voxlens {

using openvdb::Coord;
using openvdb::Vec3d;

namespace {

constexpr std::uint64_t kZFirst = 0x0101010101010101ull;  // the z = 0 bit of each y row of a word
constexpr std::uint64_t kZLast = 0x8080808080808080ull;   // the z = 7 bit of each y row
constexpr BlockBits kAllBits{~0ull, ~0ull, ~0ull, ~0ull, ~0ull, ~0ull, ~0ull, ~0ull};

bool any(const BlockBits& b) {
  std::uint64_t all = 0;
  for (auto w : b) all |= w;
  return all != 0;
}

/// The bits and the face neighbours inside the block that they may step to.
BlockBits dilateInBlock(const BlockBits& b, const std::array<BlockBits, 6>& exits) {
  BlockBits d;
  for (size_t x = 0; x < 8; ++x) {
    d[x] = b[x] | (((b[x] & exits[4][x]) << 1) & ~kZFirst) | (((b[x] & exits[5][x]) >> 1) & ~kZLast) |
           ((b[x] & exits[2][x]) << 8) | ((b[x] & exits[3][x]) >> 8) | (x > 0 ? b[x - 1] & exits[0][x - 1] : 0) |
           (x < 7 ? b[x + 1] & exits[1][x + 1] : 0);
  }
  return d;
}

/// The six face steps of a voxel, and (x8) of a block: +x, -x, +y, -y, +z, -z.
const Coord kFaceSteps[6] = {Coord(1, 0, 0), Coord(-1, 0, 0), Coord(0, 1, 0), Coord(0, -1, 0), Coord(0, 0, 1), Coord(0, 0, -1)};
const Coord kFaceOffsets[6] = {Coord(8, 0, 0), Coord(-8, 0, 0), Coord(0, 8, 0),
                               Coord(0, -8, 0), Coord(0, 0, 8), Coord(0, 0, -8)};

/// The bits on each face of a block that may step across it, moved to where they land in the
/// neighbour across that face.
std::array<BlockBits, 6> faceBits(const BlockBits& b, const std::array<BlockBits, 6>& exits) {
  std::array<BlockBits, 6> out{};
  out[0][0] = b[7] & exits[0][7];
  out[1][7] = b[0] & exits[1][0];
  for (size_t x = 0; x < 8; ++x) {
    out[2][x] = (b[x] & exits[2][x]) >> 56;                // y = 7 -> y = 0
    out[3][x] = (b[x] & exits[3][x] & 0xffull) << 56;     // y = 0 -> y = 7
    out[4][x] = (b[x] & exits[4][x] & kZLast) >> 7;       // z = 7 -> z = 0
    out[5][x] = (b[x] & exits[5][x] & kZFirst) << 7;      // z = 0 -> z = 7
  }
  return out;
}

struct FillBlock {
  BlockPassage passage;
  BlockBits filled{}, incoming{};
  bool known = false;     // allowed has been computed
  bool queued = false;    // in the next wave
};

BlockBits andNot(const BlockBits& a, const BlockBits& b, const BlockBits& c) {
  BlockBits r;
  for (size_t i = 0; i < 8; ++i) r[i] = a[i] & b[i] & ~c[i];
  return r;
}

/// The bits of a mask's block.
BlockBits bitsOf(const openvdb::MaskTree& tree, const Coord& origin) {
  BlockBits bits{};
  if (const auto* leaf = tree.probeConstLeaf(origin))
    for (openvdb::Index i = 0; i < 8; ++i) bits[i] = leaf->getValueMask().template getWord<openvdb::Index64>(i);
  return bits;
}

openvdb::MaskGrid::Ptr maskOfBlocks(const std::unordered_map<Coord, FillBlock, CoordHash>& blocks) {
  auto mask = openvdb::MaskGrid::create();
  for (const auto& [origin, block] : blocks) {
    if (!any(block.filled)) continue;
    auto* leaf = mask->tree().touchLeaf(origin);
    auto& bits = leaf->getValueMask();
    for (openvdb::Index i = 0; i < 8; ++i) bits.template getWord<openvdb::Index64>(i) = block.filled[i];
  }
  return mask;
}

}  // namespace

BlockPassage::BlockPassage() {
  for (auto& e : exits) e.fill(~0ull);
}

openvdb::MaskGrid::Ptr floodFill(const Coord& seed, const std::function<void(const Coord&, BlockPassage&)>& passage) {
  std::unordered_map<Coord, FillBlock, CoordHash> blocks;
  const Coord seedOrigin(seed.x() & ~7, seed.y() & ~7, seed.z() & ~7);
  const int seedOffset = int(openvdb::MaskTree::LeafNodeType::coordToOffset(seed));
  FillBlock& first = blocks[seedOrigin];
  first.incoming[size_t(seedOffset >> 6)] = std::uint64_t(1) << (seedOffset & 63);
  std::vector<std::pair<Coord, FillBlock*>> wave{{seedOrigin, &first}};
  std::vector<std::array<BlockBits, 6>> outgoing;
  while (!wave.empty()) {
    outgoing.assign(wave.size(), {});
    // Each block of the wave fills what its incoming bits reach inside it.
    tbb::parallel_for(size_t(0), wave.size(), [&](size_t i) {
      auto& [origin, block] = wave[i];
      if (!block->known) {
        passage(origin, block->passage);
        block->known = true;
      }
      const BlockPassage& p = block->passage;
      BlockBits front = andNot(block->incoming, p.allowed, block->filled);
      block->incoming = {};
      if (!any(front)) return;
      for (;;) {
        const BlockBits grown = andNot(dilateInBlock(front, p.exits), p.allowed, block->filled);
        if (grown == front) break;
        front = grown;
      }
      for (size_t w = 0; w < 8; ++w) block->filled[w] |= front[w];
      outgoing[i] = faceBits(front, p.exits);
    });
    // Hand the new face bits on; a block is queued once per wave, only for bits it may take.
    std::vector<std::pair<Coord, FillBlock*>> next;
    for (size_t i = 0; i < wave.size(); ++i)
      for (int face = 0; face < 6; ++face) {
        const BlockBits& bits = outgoing[i][size_t(face)];
        if (!any(bits)) continue;
        const Coord origin = wave[i].first + kFaceOffsets[face];
        FillBlock& neighbour = blocks[origin];
        const BlockBits fresh = andNot(bits, neighbour.known ? neighbour.passage.allowed : kAllBits, neighbour.filled);
        if (!any(fresh)) continue;
        for (size_t w = 0; w < 8; ++w) neighbour.incoming[w] |= fresh[w];
        if (!neighbour.queued) {
          neighbour.queued = true;
          next.emplace_back(origin, &neighbour);
        }
      }
    for (auto& entry : next) entry.second->queued = false;
    wave = std::move(next);
  }
  return maskOfBlocks(blocks);
}

namespace {

/// Where a selection may grow in one block: into active, visible voxels the view keeps whose
/// values lie within the tolerance of the start's, and (with a gradient limit) only across faces
/// where the two values differ by at most the limit.
/// Values come from a padded 10^3 copy so neighbours need no tree lookups.
class ObjectVoxels {
 public:
  ObjectVoxels(const openvdb::FloatGrid& grid, const GrowOptions& options, float startValue)
      : grid_(grid), options_(options), lo_(startValue - options.valueTolerance), hi_(startValue + options.valueTolerance) {}

  void operator()(const Coord& origin, BlockPassage& passage) const {
    using LeafT = openvdb::FloatTree::LeafNodeType;
    const LeafT* leaf = grid_.tree().probeConstLeaf(origin);
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(grid_.tree());
    if (!leaf && !acc.isValueOn(origin)) return;  // unstored: background
    const float tileValue = leaf ? 0.0f : acc.getValue(origin);
    BlockBits& bits = passage.allowed;
    for (int x = 0; x < 8; ++x)
      for (int y = 0; y < 8; ++y)
        for (int z = 0; z < 8; ++z) {
          const openvdb::Index offset = (openvdb::Index(x) << 6) | (openvdb::Index(y) << 3) | openvdb::Index(z);
          if (leaf && !leaf->isValueOn(offset)) continue;
          const float value = leaf ? leaf->getValue(offset) : tileValue;
          if (value >= lo_ && value <= hi_ && options_.visible.contains(value))
            bits[size_t(x)] |= std::uint64_t(1) << ((y << 3) | z);
        }
    if (const VoxelView& view = options_.view; view.mask) {
      const BlockBits inMask = bitsOf(view.mask->tree(), origin);
      for (size_t w = 0; w < 8; ++w) bits[w] &= view.only ? inMask[w] : ~inMask[w];
    }
    if (!std::isfinite(options_.maxGradient)) return;
    // The block and the six face layers around it (steps never use the edges or corners), each
    // layer read from its neighbouring leaf's buffer: one lookup per neighbour, not per voxel.
    float padded[10][10][10];
    for (int x = 0; x < 8; ++x)
      for (int y = 0; y < 8; ++y)
        for (int z = 0; z < 8; ++z)
          padded[x + 1][y + 1][z + 1] = leaf ? leaf->getValue(LeafT::coordToOffset(origin.offsetBy(x, y, z))) : tileValue;
    for (int face = 0; face < 6; ++face) {
      const Coord& d = kFaceSteps[face];
      const Coord neighbourOrigin = origin + kFaceOffsets[face];
      const LeafT* neighbour = grid_.tree().probeConstLeaf(neighbourOrigin);
      const float uniform = neighbour ? 0.0f : acc.getValue(neighbourOrigin);
      for (int u = 0; u < 8; ++u)
        for (int v = 0; v < 8; ++v) {
          // The layer's voxel (index space, within the block's frame) and where it goes in padded.
          int local[3];
          const int axis = d.x() ? 0 : d.y() ? 1 : 2, a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
          local[axis] = d[axis] > 0 ? 8 : -1;
          local[a1] = u;
          local[a2] = v;
          const Coord ijk = origin.offsetBy(local[0], local[1], local[2]);
          padded[local[0] + 1][local[1] + 1][local[2] + 1] =
              neighbour ? neighbour->getValue(LeafT::coordToOffset(ijk)) : uniform;
        }
    }
    for (auto& e : passage.exits) e = {};
    for (int x = 0; x < 8; ++x)
      for (int y = 0; y < 8; ++y)
        for (int z = 0; z < 8; ++z) {
          const float value = padded[x + 1][y + 1][z + 1];
          const std::uint64_t bit = std::uint64_t(1) << ((y << 3) | z);
          for (int face = 0; face < 6; ++face) {
            const Coord& d = kFaceSteps[face];
            if (std::abs(padded[x + 1 + d.x()][y + 1 + d.y()][z + 1 + d.z()] - value) <= options_.maxGradient)
              passage.exits[size_t(face)][size_t(x)] |= bit;
          }
        }
  }

 private:
  const openvdb::FloatGrid& grid_;
  const GrowOptions& options_;
  float lo_, hi_;  // the values the object may hold
};

/// The voxel of `mask` nearest to `seed` within `radius` voxels (per axis), if any.
std::optional<Coord> nearestOn(const openvdb::MaskGrid& mask, const Coord& seed, int radius) {
  auto acc = mask.getConstAccessor();
  std::optional<Coord> best;
  int bestDistance = std::numeric_limits<int>::max();
  for (int dx = -radius; dx <= radius; ++dx)
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dz = -radius; dz <= radius; ++dz) {
        const Coord c = seed.offsetBy(dx, dy, dz);
        const int d = dx * dx + dy * dy + dz * dz;
        if (d < bestDistance && acc.isValueOn(c)) {
          bestDistance = d;
          best = c;
        }
      }
  return best;
}

/// Grows the object into its partial-volume rim, one face step at a time from the voxels the
/// last step added, until nothing joins or `steps` are done. A visible neighbour w of the object
/// joins when its value is closer to the object's value than to the voxel beyond it (w + (w - u)
/// for the object voxel u it touches): under a one-voxel blur between the object and what lies
/// beyond, that is when the object covers at least half of w, the rule of the labels. Only
/// values outside the value tolerance count as rim.
void growRim(openvdb::MaskGrid& object, float objectValue, const openvdb::FloatGrid& grid, const GrowOptions& options,
             int steps) {
  auto frontier = object.deepCopy();
  for (int step = 0; step < steps && frontier->activeVoxelCount() > 0; ++step) {
    openvdb::tools::dilateActiveValues(frontier->tree(), 1, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
    frontier->tree().topologyDifference(object.tree());
    std::vector<openvdb::MaskTree::LeafNodeType*> leaves;
    for (auto leaf = frontier->tree().beginLeaf(); leaf; ++leaf) leaves.push_back(leaf.getLeaf());
    tbb::parallel_for(size_t(0), leaves.size(), [&](size_t i) {
      auto values = grid.getConstAccessor();
      auto inObject = object.getConstAccessor();
      std::optional<openvdb::MaskGrid::ConstAccessor> inView;
      if (options.view.mask) inView.emplace(options.view.mask->getConstAccessor());
      auto kept = leaves[i]->getValueMask();
      for (auto v = leaves[i]->cbeginValueOn(); v; ++v) {
        const Coord w = v.getCoord();
        float value;
        // Values within the tolerance are the object's own, left to its growth rules: the rim
        // must not carry the selection into a touching object of the same density.
        bool joins = values.probeValue(w, value) && options.visible.contains(value) &&
                     std::abs(value - objectValue) > options.valueTolerance &&
                     (!inView || options.view.keeps(inView->isValueOn(w)));
        if (joins) {
          joins = false;
          for (int face = 0; face < 6 && !joins; ++face) {
            const Coord& d = kFaceSteps[face];
            if (inObject.isValueOn(w - d)) joins = std::abs(value - objectValue) <= std::abs(value - values.getValue(w + d));
          }
        }
        if (!joins) kept.setOff(v.pos());
      }
      leaves[i]->setValueMask(kept);
    });
    object.tree().topologyUnion(frontier->tree());
  }
}

/// Grows `part` and `others` inside `object` one face step at a time, each into the voxels the
/// other has not reached (a tie goes to the others), until neither grows: every voxel of the
/// object goes to the nearer of the two (geodesically), so the part gets back what erosion took
/// from it, thin tips included, but not what lies nearer the objects it was cut from.
void regrowCompeting(openvdb::MaskGrid& part, openvdb::MaskGrid& others, const openvdb::MaskGrid& object) {
  auto partFront = part.deepCopy(), othersFront = others.deepCopy();
  auto grow = [&](openvdb::MaskGrid& front) {
    openvdb::tools::dilateActiveValues(front.tree(), 1, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
    front.tree().topologyIntersection(object.tree());
    front.tree().topologyDifference(part.tree());
    front.tree().topologyDifference(others.tree());
  };
  // (Emptied fronts keep their nodes: ask for active voxels, not for an empty tree.)
  while (partFront->activeVoxelCount() > 0 || othersFront->activeVoxelCount() > 0) {
    grow(*partFront);
    grow(*othersFront);
    partFront->tree().topologyDifference(othersFront->tree());
    part.tree().topologyUnion(partFront->tree());
    others.tree().topologyUnion(othersFront->tree());
  }
}

}  // namespace

/// Components smaller than this, from a seed on an object's edge, are taken for fragments of
/// its partial-volume skin rather than for the object.
constexpr openvdb::Index64 kLeastObjectVoxels = 64;

GrowOptions GrowOptions::forValueRange(float lo, float hi) {
  GrowOptions options;
  if (hi > lo) options.maxGradient = options.valueTolerance = 0.025f * (hi - lo);
  return options;
}

openvdb::MaskGrid::Ptr growSelection(const openvdb::FloatGrid& grid, const std::vector<Coord>& seeds,
                                     const GrowOptions& options) {
  if (options.erosionSteps < 0 || options.rimSteps < 0) throw Error("erosion and rim steps must be 0 or more");
  if (!(options.maxGradient > 0.0f) || !(options.valueTolerance >= 0.0f))
    throw Error("the gradient limit must be positive and the value tolerance not negative");
  // Seeds run along the view ray from the object's edge inwards; the object proper starts
  // where the values settle: the first seed within the gradient limit of the next one.
  auto valueAt = grid.getConstAccessor();
  size_t first = 0;
  for (size_t i = 0; i + 1 < seeds.size(); ++i)
    if (std::abs(valueAt.getValue(seeds[i]) - valueAt.getValue(seeds[i + 1])) <= options.maxGradient) {
      first = i;
      break;
    }
  // From there, the first seed whose component is more than a fragment of an edge; else the largest.
  openvdb::MaskGrid::Ptr object = openvdb::MaskGrid::create();
  Coord start;
  for (size_t i = first; i < seeds.size(); ++i) {
    if (object->tree().isValueOn(seeds[i])) continue;
    const ObjectVoxels objectVoxels(grid, options, valueAt.getValue(seeds[i]));
    auto component = floodFill(seeds[i], std::cref(objectVoxels));
    if (component->activeVoxelCount() > object->activeVoxelCount()) {
      object = component;
      start = seeds[i];
    }
    if (object->activeVoxelCount() >= kLeastObjectVoxels) break;
  }
  if (object->empty()) {
    object->setTransform(grid.transform().copy());
    return object;
  }

  // Split the object where erosion cuts it: keep the start's part and grow it back inside,
  // against the other parts.
  if (const int steps = options.erosionSteps; steps > 0) {
    auto eroded = object->deepCopy();
    openvdb::tools::erodeActiveValues(eroded->tree(), steps, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
    const openvdb::MaskTree& erodedTree = eroded->tree();
    if (const std::optional<Coord> marker = nearestOn(*eroded, start, steps + 1)) {
      auto part = floodFill(*marker, [&](const Coord& origin, BlockPassage& p) { p.allowed = bitsOf(erodedTree, origin); });
      // Split only an object thick enough for erosion to keep its shape (a quarter of it), where
      // erosion cut off more than crumbs and left the seed more than a crumb.
      const openvdb::Index64 kept = part->activeVoxelCount(), cutOff = eroded->activeVoxelCount() - kept;
      const bool thick = 4 * eroded->activeVoxelCount() >= object->activeVoxelCount();
      if (thick && kept >= kLeastObjectVoxels && cutOff >= kLeastObjectVoxels) {
        auto others = eroded;
        others->tree().topologyDifference(part->tree());
        regrowCompeting(*part, *others, *object);
        object = part;
      }
    }  // else too thin to split: the whole object
  }
  growRim(*object, float(selectionFacts(grid, *object).mean), grid, options, options.rimSteps);
  object->setTransform(grid.transform().copy());
  return object;
}

openvdb::MaskGrid::Ptr sphereMask(const openvdb::math::Transform& transform, const Vec3d& centreMm, double radiusMm,
                                  std::uint64_t maxVoxels) {
  if (!(radiusMm > 0.0) || !std::isfinite(radiusMm)) throw Error("sphere radius " + std::to_string(radiusMm) + " mm must be positive");
  // The index box of the sphere's world box, then the voxels whose centres are inside.
  openvdb::BBoxd indexBox;
  for (int corner = 0; corner < 8; ++corner)
    indexBox.expand(transform.worldToIndex(centreMm + Vec3d(corner & 1 ? radiusMm : -radiusMm, corner & 2 ? radiusMm : -radiusMm,
                                                            corner & 4 ? radiusMm : -radiusMm)));
  const Coord lo = Coord::floor(indexBox.min()), hi = Coord::ceil(indexBox.max());
  const double boxVoxels = double(hi.x() - lo.x() + 1) * double(hi.y() - lo.y() + 1) * double(hi.z() - lo.z() + 1);
  if (boxVoxels > double(maxVoxels))
    throw Error("a sphere of radius " + std::to_string(radiusMm) + " mm spans up to " + std::to_string(std::uint64_t(boxVoxels)) +
                " voxels, over the limit of " + std::to_string(maxVoxels) + "; choose a smaller radius");
  auto mask = openvdb::MaskGrid::create();
  mask->setTransform(transform.copy());
  auto acc = mask->getAccessor();
  for (int x = lo.x(); x <= hi.x(); ++x)
    for (int y = lo.y(); y <= hi.y(); ++y)
      for (int z = lo.z(); z <= hi.z(); ++z)
        if ((transform.indexToWorld(Coord(x, y, z)) - centreMm).lengthSqr() <= radiusMm * radiusMm) acc.setValueOn(Coord(x, y, z));
  return mask;
}

SelectionFacts selectionFacts(const openvdb::FloatGrid& grid, const openvdb::MaskGrid& mask) {
  struct Sums {
    std::uint64_t count = 0;
    double sum = 0.0, min = std::numeric_limits<double>::infinity(), max = -std::numeric_limits<double>::infinity();
    Vec3d position{0.0};
  };
  std::vector<const openvdb::MaskTree::LeafNodeType*> leaves;
  for (auto leaf = mask.tree().cbeginLeaf(); leaf; ++leaf) leaves.push_back(leaf.getLeaf());
  // One partial sum per leaf, added in leaf order: the same facts for any thread count.
  std::vector<Sums> perLeaf(leaves.size());
  tbb::parallel_for(size_t(0), leaves.size(), [&](size_t i) {
    auto acc = grid.getConstAccessor();
    Sums& s = perLeaf[i];
    for (auto v = leaves[i]->cbeginValueOn(); v; ++v) {
      const double value = acc.getValue(v.getCoord());
      ++s.count;
      s.sum += value;
      s.min = std::min(s.min, value);
      s.max = std::max(s.max, value);
      s.position += v.getCoord().asVec3d();
    }
  });
  Sums all;
  for (const Sums& s : perLeaf) {
    all.count += s.count;
    all.sum += s.sum;
    all.min = std::min(all.min, s.min);
    all.max = std::max(all.max, s.max);
    all.position += s.position;
  }
  SelectionFacts facts;
  facts.voxels = all.count;
  if (all.count == 0) return facts;
  facts.mean = all.sum / double(all.count);
  facts.min = all.min;
  facts.max = all.max;
  std::vector<double> squares(leaves.size(), 0.0);
  tbb::parallel_for(size_t(0), leaves.size(), [&](size_t i) {
    auto acc = grid.getConstAccessor();
    for (auto v = leaves[i]->cbeginValueOn(); v; ++v) {
      const double d = acc.getValue(v.getCoord()) - facts.mean;
      squares[i] += d * d;
    }
  });
  double sumSquares = 0.0;
  for (double s : squares) sumSquares += s;
  facts.standardDeviation = std::sqrt(sumSquares / double(all.count));
  const openvdb::math::Transform& xform = grid.transform();
  facts.volumeMm3 = double(all.count) * xform.voxelVolume();
  facts.boundsVoxels = mask.evalActiveVoxelBoundingBox();
  const openvdb::CoordBBox& b = facts.boundsVoxels;
  for (int corner = 0; corner < 8; ++corner)
    facts.boundsMm.expand(xform.indexToWorld(Vec3d(corner & 1 ? b.max().x() + 0.5 : b.min().x() - 0.5,
                                                   corner & 2 ? b.max().y() + 0.5 : b.min().y() - 0.5,
                                                   corner & 4 ? b.max().z() + 0.5 : b.min().z() - 0.5)));
  facts.centroidMm = xform.indexToWorld(all.position / double(all.count));
  return facts;
}

openvdb::FloatGrid::Ptr valuesUnder(const openvdb::FloatGrid& grid, const openvdb::MaskGrid& mask) {
  auto out = openvdb::FloatGrid::create(grid.background());
  out->setTransform(grid.transform().copy());
  out->setGridClass(grid.getGridClass());
  auto values = grid.getConstAccessor();
  auto acc = out->getAccessor();
  for (auto leaf = mask.tree().cbeginLeaf(); leaf; ++leaf) {
    auto* target = acc.touchLeaf(leaf->origin());
    target->setValuesOff();
    for (auto v = leaf->cbeginValueOn(); v; ++v) target->setValueOn(v.pos(), values.getValue(v.getCoord()));
  }
  return out;
}

namespace {

/// Distinct colours for selections, in order of their ids (a qualitative palette).
const openvdb::Vec3f kPalette[] = {{0.90f, 0.10f, 0.55f}, {0.10f, 0.75f, 0.95f}, {0.95f, 0.85f, 0.10f},
                                   {0.60f, 0.30f, 0.95f}, {0.10f, 0.90f, 0.45f}, {1.00f, 0.45f, 0.10f}};

openvdb::MaskGrid::Ptr emptyMask() { return openvdb::MaskGrid::create(); }

}  // namespace

EditSession::EditSession() {
  EditState first;
  first.removed = emptyMask();
  history_.push_back(std::move(first));
}

const Selection* EditSession::find(int id) const {
  for (const Selection& s : state().selections)
    if (s.id == id) return &s;
  return nullptr;
}

void EditSession::commit(EditState next) {
  history_.resize(current_ + 1);  // a new edit drops what could have been redone
  history_.push_back(std::move(next));
  ++current_;
}

int EditSession::addSelection(const std::string& name, openvdb::MaskGrid::ConstPtr mask) {
  EditState next = state();
  const int id = next.nextId++;
  const openvdb::Vec3f colour = kPalette[size_t(id - 1) % (sizeof(kPalette) / sizeof(kPalette[0]))];
  next.selections.push_back({id, name, colour, std::move(mask)});
  commit(std::move(next));
  return id;
}

void EditSession::removeSelection(int id) {
  if (!find(id)) throw Error("selection " + std::to_string(id) + ": no such selection");
  EditState next = state();
  next.selections.erase(std::remove_if(next.selections.begin(), next.selections.end(),
                                       [&](const Selection& s) { return s.id == id; }),
                        next.selections.end());
  commit(std::move(next));
}

void EditSession::clearSelections() {
  EditState next = state();
  next.selections.clear();
  commit(std::move(next));
}

void EditSession::removeVoxels(const openvdb::MaskGrid& mask) {
  EditState next = state();
  auto removed = next.removed->deepCopy();
  removed->topologyUnion(mask);
  next.removed = removed;
  commit(std::move(next));
}

void EditSession::restoreVoxels(const openvdb::MaskGrid& mask) {
  EditState next = state();
  auto removed = next.removed->deepCopy();
  removed->topologyDifference(mask);
  next.removed = removed;
  commit(std::move(next));
}

bool EditSession::undo() {
  if (!canUndo()) return false;
  --current_;
  return true;
}

bool EditSession::redo() {
  if (!canRedo()) return false;
  ++current_;
  return true;
}

ViewedVoxels readViewedVoxels(const std::vector<std::filesystem::path>& hide, const std::vector<std::filesystem::path>& only) {
  ViewedVoxels voxels;
  voxels.hidden = readMaskUnion(hide);
  if (!only.empty()) {
    voxels.kept = readMaskUnion(only);
    voxels.kept->topologyDifference(*voxels.hidden);
  }
  return voxels;
}

}  // namespace voxlens
