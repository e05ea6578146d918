// Helpers shared by the render tests.
#pragma once

#include <voxlens/render/Image.h>
#include <voxlens/sparse/Volume.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace voxlens::test {

/// The largest difference of any channel of any pixel between two images of one size.
inline float maxDifference(const Image& a, const Image& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  float worst = 0.0f;
  for (size_t n = 0; n < std::min(a.pixels.size(), b.pixels.size()); ++n) {
    const Rgba &p = a.pixels[n], &q = b.pixels[n];
    worst = std::max({worst, std::abs(p.r - q.r), std::abs(p.g - q.g), std::abs(p.b - q.b), std::abs(p.a - q.a)});
  }
  return worst;
}

/// |A and B| / |A or B| of two masks' active voxels.
inline double intersectionOverUnion(const openvdb::MaskGrid& a, const openvdb::MaskGrid& b) {
  auto both = a.deepCopy(), either = a.deepCopy();
  both->topologyIntersection(b);
  either->topologyUnion(b);
  return either->activeVoxelCount() ? double(both->activeVoxelCount()) / double(either->activeVoxelCount()) : 0.0;
}

}  // namespace voxlens::test
