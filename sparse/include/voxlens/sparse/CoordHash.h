/// @file CoordHash.h
/// @brief A hash of OpenVDB coordinates for unordered maps and sets keyed by voxel or block.
///
/// OpenVDB's std::hash<Coord> keeps only 20 bits, which crowds sets of millions of voxels; this
/// is the same spatial hash (Teschner et al. 2003) at full width.
#pragma once

#include <openvdb/math/Coord.h>

#include <cstddef>

namespace voxlens {

struct CoordHash {
  std::size_t operator()(const openvdb::Coord& c) const {
    return std::size_t(c.x()) * 73856093u ^ std::size_t(c.y()) * 19349663u ^ std::size_t(c.z()) * 83492791u;
  }
};

}  // namespace voxlens
