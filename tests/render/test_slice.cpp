// Axis slices against analytic geometry: a sphere sampled on anisotropic voxels stays round,
// and even spacing reads each voxel exactly.
#include "TestUtil.h"

#include <voxlens/render/Slice.h>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;

/// A ball of value 1000 in 0 (radius in mm) at the centre of a volume with the given spacing.
Volume ball(const Coord& dims, const Vec3d& spacing, double radius) {
  const Vec3d centre = Vec3d(dims.asVec3d()) * spacing * 0.5;
  DenseSource source{dims, [&](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < dims.y(); ++y)
                           for (int x = 0; x < dims.x(); ++x) {
                             const Vec3d p = (Vec3d(x, y, z) + Vec3d(0.5)) * spacing;
                             out[n++] = (p - centre).length() <= radius ? 1000.0f : 0.0f;
                           }
                     }};
  VolumeInfo info;
  info.spacing = spacing;
  const float threshold = 500.0f;
  return makeVolume(source, info, &threshold);
}

/// Width and height in pixels of the bright part of an image.
std::pair<int, int> brightExtent(const Image& image) {
  int x0 = image.width, x1 = -1, y0 = image.height, y1 = -1;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (image.at(x, y).r > 0.5f) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  return {x1 - x0 + 1, y1 - y0 + 1};
}

TEST(Slice, TheDefaultWindowIsSoftTissueForCtAndThePercentilesOtherwise) {
  VolumeInfo ct;
  ct.units = "HU";
  ct.histogram = {-1000.0, 1000.0, std::vector<std::uint64_t>(200, 1)};
  EXPECT_EQ(defaultWindowLevel(ct).window, 400.0f);
  EXPECT_EQ(defaultWindowLevel(ct).level, 40.0f);
  // Raw MR values spread evenly over 0 .. 1000 in 100 bins: the 1st and 99th percentiles lie at
  // 10 and 990, so the window is 980 wide about 500 (within a bin).
  VolumeInfo mr;
  mr.units = "raw";
  mr.histogram = {0.0, 1000.0, std::vector<std::uint64_t>(100, 50)};
  const WindowLevel wl = defaultWindowLevel(mr);
  EXPECT_NEAR(wl.window, 980.0f, 20.0f);
  EXPECT_NEAR(wl.level, 500.0f, 10.0f);
}

TEST(Slice, AnisotropicVoxelsKeepTheirPhysicalAspect) {
  // 0.5 x 0.5 x 2.5 mm voxels, as thick-slice CT: a 40 mm ball is 80 voxels across in i and j, 16 in k.
  const Volume volume = ball(Coord(100, 100, 20), Vec3d(0.5, 0.5, 2.5), 20.0);
  const WindowLevel wl{1000.0f, 500.0f};
  const Image sagittal = axisSlice(volume, SliceAxis::Sagittal, 50, wl);
  EXPECT_EQ(sagittal.width, 100);   // j at 0.5 mm a pixel
  EXPECT_EQ(sagittal.height, 100);  // 20 slices of 2.5 mm at 0.5 mm a pixel
  const auto [w, h] = brightExtent(sagittal);
  EXPECT_NEAR(w, 80, 2);
  EXPECT_NEAR(h, 80, 6) << "interpolated between 2.5 mm slices, so rounder than 16 rows but not exact";
  const Image axial = axisSlice(volume, SliceAxis::Axial, 10, wl);
  EXPECT_EQ(axial.width, 100);
  EXPECT_EQ(axial.height, 100);
}

TEST(Slice, EvenSpacingReadsOneVoxelPerPixel) {
  const Volume volume = ball(Coord(30, 20, 10), Vec3d(1.0), 6.0);
  const WindowLevel wl{1000.0f, 500.0f};  // grey = value / 1000
  const Image coronal = axisSlice(volume, SliceAxis::Coronal, 10, wl);
  ASSERT_EQ(coronal.width, 30);
  ASSERT_EQ(coronal.height, 10);
  auto acc = volume.grid->getConstAccessor();
  for (int y = 0; y < coronal.height; ++y)
    for (int x = 0; x < coronal.width; ++x) {  // k runs up the image; unstored voxels show the background
      const Coord voxel(x, 10, 9 - y);
      const float value = acc.isValueOn(voxel) ? acc.getValue(voxel) : volume.grid->background();
      ASSERT_FLOAT_EQ(coronal.at(x, y).r, value / 1000.0f) << x << "," << y;
    }
}

TEST(Slice, AirIsTheBackgroundWhetherOrNotItsBlockWasStored) {
  // Air from -1024 to -994 HU around a 4 mm cube of 500: the blocks beside the cube are stored
  // (their air voxels inactive), the others not. A lung window would show the stored ones.
  const Coord dims(48, 48, 16);
  DenseSource source{dims, [&](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < dims.y(); ++y)
                           for (int x = 0; x < dims.x(); ++x) {
                             const bool cube = x >= 20 && x < 24 && y >= 20 && y < 24 && z >= 6 && z < 10;
                             out[n++] = cube ? 500.0f : -1024.0f + float((x * 7 + y * 3 + z) % 31);
                           }
                     }};
  VolumeInfo info;
  info.modality = "CT";
  const float threshold = -900.0f;
  const Volume volume = makeVolume(source, info, &threshold);
  ASSERT_EQ(volume.grid->background(), -1024.0f);
  const WindowLevel lung{1500.0f, -600.0f};
  const Image axial = axisSlice(volume, SliceAxis::Axial, 8, lung);
  const float air = (-1024.0f - (-600.0f - 750.0f)) / 1500.0f;
  int airPixels = 0;
  for (int y = 0; y < axial.height; ++y)
    for (int x = 0; x < axial.width; ++x) {
      if (x >= 19 && x <= 24 && y >= 19 && y <= 24) continue;  // the cube and the voxels it blends into
      ASSERT_FLOAT_EQ(axial.at(x, y).r, air) << x << "," << y;
      ++airPixels;
    }
  EXPECT_EQ(airPixels, 48 * 48 - 36);
  EXPECT_FLOAT_EQ(axial.at(21, 21).r, 1.0f) << "the cube itself, clamped white";
}

}  // namespace
}  // namespace voxlens
