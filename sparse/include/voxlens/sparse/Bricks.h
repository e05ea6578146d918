/// @file Bricks.h
/// @brief A volume split into convex, axis-aligned bricks for sort-last parallel rendering: a
/// k-d split of its active voxels, balanced by count, with its planes on block boundaries. The
/// split's planes give every viewpoint a front-to-back order of the bricks, which is what
/// ordered compositing needs.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <utility>
#include <vector>

namespace voxlens {

/// The active voxels of one 8^3 block, by the block's origin.
using BlockCount = std::pair<openvdb::Coord, std::uint64_t>;

/// The active voxel count of every block of a grid (leaves, and blocks under active tiles), from
/// its topology alone: no voxel value is read, so a lazily loaded grid stays on disk.
std::vector<BlockCount> activeBlockCounts(const openvdb::FloatGrid& grid);

struct BrickSplit {
  /// A split: voxels with coordinate < plane along axis go to `lower`, the others to `upper`.
  /// A child >= 0 is another node, a child < 0 is brick ~child.
  struct Node {
    int axis = 0;
    int plane = 0;
    int lower = 0, upper = 0;
  };
  std::vector<Node> nodes;  ///< nodes[0] is the root (none for a single brick)
  /// The voxels each brick owns within the volume's [0, dims - 1]^3 (empty where a split had no
  /// voxels to give it).
  std::vector<openvdb::CoordBBox> bricks;
  std::vector<std::uint64_t> activeVoxels;  ///< per brick

  /// Brick b's part of space for RenderSettings::brick: half-open, bounded by the planes that
  /// split it off; its other faces lie at infinity (the volume's own box bounds them).
  openvdb::BBoxd ownedBox(int brick) const;
  /// The bricks in the order a ray from `eye` (index space) meets them; valid for every ray
  /// from it because each split's half-space holding the eye comes first.
  std::vector<int> frontToBack(const openvdb::Vec3d& eye) const;
  /// The same for parallel rays along `direction` (orthographic views).
  std::vector<int> frontToBackAlong(const openvdb::Vec3d& direction) const;

 private:
  template <typename LowerFirst>
  void order(int child, const LowerFirst& lowerFirst, std::vector<int>& out) const;
};

/// @brief Splits the blocks of a volume of `dims` voxels into `count` bricks: each split halves
/// the bricks to make (the lower side takes count / 2) and puts its plane, on a block boundary
/// across the longest side of what it splits, where the active voxels divide in that proportion.
/// @throw Error for a count below 1.
BrickSplit splitIntoBricks(std::vector<BlockCount> blocks, const openvdb::Coord& dims, int count);

}  // namespace voxlens
