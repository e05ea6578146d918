// Helpers shared by the render tests.
#pragma once

#include <voxlens/render/Camera.h>
#include <voxlens/render/Image.h>
#include <voxlens/sparse/Volume.h>

#include <gtest/gtest.h>
#include <openvdb/tools/Morphology.h>

#include <algorithm>
#include <cmath>

namespace voxlens::test {

/// A 64^3 volume, 1 mm voxels: a soft shell (0.3) filling the box around a solid sphere (1.0)
/// of radius 20 at the centre (31.5, 31.5, 31.5).
inline Volume shellAndSphere() {
  DenseSource source{openvdb::Coord(64), [](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < 64; ++y)
                           for (int x = 0; x < 64; ++x) {
                             const double d = openvdb::Vec3d(x - 31.5, y - 31.5, z - 31.5).length();
                             out[n++] = float(0.3 + 0.7 * std::clamp(20.5 - d, 0.0, 1.0));
                           }
                     }};
  const float threshold = 0.1f;
  return makeVolume(source, VolumeInfo{}, &threshold);
}

/// Looks down -z at the sphere's centre from 200 mm, 20 degrees high.
inline Camera frontCamera() {
  Camera camera;
  camera.target = openvdb::Vec3d(31.5);
  camera.distance = 200.0;
  camera.fovYDegrees = 20.0;
  return camera;
}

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

/// A label's voxels and the one-voxel rim around them: samples on its partial-volume edge count
/// for it (a very opaque transfer function stops rays right there).
inline openvdb::MaskGrid::Ptr maskOfLabel(const Volume& volume, int label) {
  auto mask = labelMask(volume, label);
  openvdb::tools::dilateActiveValues(mask->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX);
  return mask;
}

/// A volume that is 1 on a label's voxels and 0 elsewhere: where rays meet the object at all.
inline Volume indicatorOf(const Volume& volume, int label) {
  Volume indicator;
  indicator.info = volume.info;
  indicator.grid = openvdb::FloatGrid::create(0.0f);
  indicator.grid->setTransform(volume.grid->transform().copy());
  auto acc = indicator.grid->getAccessor();
  const auto object = labelMask(volume, label);
  for (auto v = object->cbeginValueOn(); v; ++v) acc.setValueOn(v.getCoord(), 1.0f);
  return indicator;
}

/// |A and B| / |A or B| of two masks' active voxels.
inline double intersectionOverUnion(const openvdb::MaskGrid& a, const openvdb::MaskGrid& b) {
  auto both = a.deepCopy(), either = a.deepCopy();
  both->topologyIntersection(b);
  either->topologyUnion(b);
  return either->activeVoxelCount() ? double(both->activeVoxelCount()) / double(either->activeVoxelCount()) : 0.0;
}

}  // namespace voxlens::test
