#include <voxlens/sparse/Bricks.h>

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Volume.h>

#include <algorithm>
#include <limits>
#include <numeric>

namespace voxlens {

using openvdb::Coord;
using openvdb::CoordBBox;

std::vector<BlockCount> activeBlockCounts(const openvdb::FloatGrid& grid) {
  std::vector<BlockCount> blocks;
  for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf)
    if (const auto on = leaf->getValueMask().countOn()) blocks.emplace_back(leaf->origin(), on);
  forEachTileBlock(grid.tree(), [&](const Coord& origin, float) { blocks.emplace_back(origin, 512); });
  return blocks;
}

namespace {

constexpr int kBlock = 8;

struct Splitter {
  BrickSplit& split;

  /// Makes the bricks of `region` (voxels) from its blocks; returns the child that holds them.
  int build(std::vector<BlockCount> blocks, const CoordBBox& region, int count) {
    if (count == 1) {
      split.bricks.push_back(region);
      std::uint64_t voxels = 0;
      for (const auto& block : blocks) voxels += block.second;
      split.activeVoxels.push_back(voxels);
      return ~int(split.bricks.size() - 1);
    }
    const int lowerCount = count / 2;
    const auto [axis, plane] = choosePlane(blocks, region, double(lowerCount) / double(count));
    std::vector<BlockCount> lower, upper;
    for (const auto& block : blocks) (block.first[axis] < plane ? lower : upper).push_back(block);
    CoordBBox lowerRegion = region, upperRegion = region;
    lowerRegion.max()[axis] = plane - 1;
    upperRegion.min()[axis] = plane;
    const int node = int(split.nodes.size());
    split.nodes.push_back({axis, plane, 0, 0});
    const int lowerChild = build(std::move(lower), lowerRegion, lowerCount);
    const int upperChild = build(std::move(upper), upperRegion, count - lowerCount);
    split.nodes[size_t(node)].lower = lowerChild;
    split.nodes[size_t(node)].upper = upperChild;
    return node;
  }

  /// The axis (the longest side of the blocks' bounds, else of the region) and the block boundary
  /// that leaves the lower side nearest `share` of the active voxels.
  static std::pair<int, int> choosePlane(std::vector<BlockCount>& blocks, const CoordBBox& region, double share) {
    CoordBBox bounds;
    for (const auto& block : blocks) bounds.expand(CoordBBox::createCube(block.first, kBlock));
    const CoordBBox& sides = bounds.empty() ? region : bounds;
    const int axis = int(sides.maxExtent());
    std::sort(blocks.begin(), blocks.end(), [axis](const BlockCount& a, const BlockCount& b) { return a.first[axis] < b.first[axis]; });
    const std::uint64_t total = std::accumulate(blocks.begin(), blocks.end(), std::uint64_t(0),
                                                [](std::uint64_t sum, const BlockCount& b) { return sum + b.second; });
    const double target = share * double(total);
    // Without two distinct block positions along the axis, halve the side geometrically.
    int plane = sides.min()[axis] + ((sides.dim()[axis] / 2 + kBlock - 1) / kBlock) * kBlock;
    double best = std::numeric_limits<double>::infinity();
    std::uint64_t below = 0;
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (i > 0 && blocks[i].first[axis] != blocks[i - 1].first[axis]) {
        const double miss = std::abs(double(below) - target);
        if (miss < best) {
          best = miss;
          plane = blocks[i].first[axis];
        }
      }
      below += blocks[i].second;
    }
    return {axis, plane};
  }
};

}  // namespace

BrickSplit splitIntoBricks(std::vector<BlockCount> blocks, const Coord& dims, int count) {
  if (count < 1) throw Error("a volume splits into 1 or more bricks, not " + std::to_string(count));
  BrickSplit split;
  Splitter{split}.build(std::move(blocks), CoordBBox(Coord(0), dims - Coord(1)), count);
  return split;
}

openvdb::BBoxd BrickSplit::ownedBox(int brick) const {
  constexpr double inf = std::numeric_limits<double>::infinity();
  openvdb::BBoxd box(openvdb::Vec3d(-inf), openvdb::Vec3d(inf));
  // The path from the root to the brick: each split on it bounds one face.
  const auto bound = [&](auto&& self, int child) -> bool {
    if (child < 0) return ~child == brick;
    const Node& node = nodes[size_t(child)];
    const double saved[2] = {box.min()[node.axis], box.max()[node.axis]};
    box.max()[node.axis] = node.plane;
    if (self(self, node.lower)) return true;
    box.max()[node.axis] = saved[1];
    box.min()[node.axis] = node.plane;
    if (self(self, node.upper)) return true;
    box.min()[node.axis] = saved[0];
    return false;
  };
  if (!nodes.empty()) bound(bound, 0);
  return box;
}

template <typename LowerFirst>
void BrickSplit::order(int child, const LowerFirst& lowerFirst, std::vector<int>& out) const {
  if (child < 0) {
    out.push_back(~child);
    return;
  }
  const Node& node = nodes[size_t(child)];
  const bool lower = lowerFirst(node);
  order(lower ? node.lower : node.upper, lowerFirst, out);
  order(lower ? node.upper : node.lower, lowerFirst, out);
}

std::vector<int> BrickSplit::frontToBack(const openvdb::Vec3d& eye) const {
  std::vector<int> out;
  order(nodes.empty() ? ~0 : 0, [&](const Node& node) { return eye[node.axis] < node.plane; }, out);
  return out;
}

std::vector<int> BrickSplit::frontToBackAlong(const openvdb::Vec3d& direction) const {
  std::vector<int> out;
  order(nodes.empty() ? ~0 : 0, [&](const Node& node) { return direction[node.axis] > 0.0; }, out);
  return out;
}

}  // namespace voxlens
