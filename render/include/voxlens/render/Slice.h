/// @file Slice.h
/// @brief Planar slices through a volume with window/level, for comparing 3D views with 2D.
#pragma once

#include <voxlens/render/Image.h>
#include <voxlens/sparse/Volume.h>

#include <optional>
#include <string>

namespace voxlens {

enum class SliceAxis { Axial, Coronal, Sagittal };

/// "axial" (k), "coronal" (j), "sagittal" (i). @throw Error for other names.
SliceAxis parseSliceAxis(const std::string& name);

/// Grey levels (v - (level - window/2)) / window, clamped, from trilinear samples of the stored
/// voxels (every other voxel counts as the grid's background, so unstored air shows no blocks).
struct WindowLevel {
  float window = 400.0f;
  float level = 40.0f;
};

/// The window a slice opens with: CT in HU gets the soft-tissue window (400 / 40); any other
/// scan (MR, raw units, densities) the range from the 1st to the 99th percentile of its values,
/// as viewers' automatic window/level does.
WindowLevel defaultWindowLevel(const VolumeInfo& info);

/// Slice `index` along an index axis in square pixels of the finer in-plane spacing (one pixel a
/// voxel where the spacing is even; the coarser axis interpolated), at most 8192 pixels a side.
/// @throw Error if the index is outside the volume.
Image axisSlice(const Volume& volume, SliceAxis axis, int index, const WindowLevel& wl);

/// An oblique plane through a world point with a normal: size x size pixels spanning the
/// volume's diagonal. @throw Error for a zero normal.
Image obliqueSlice(const Volume& volume, const openvdb::Vec3d& point, const openvdb::Vec3d& normal,
                   const WindowLevel& wl, int size = 512);

/// What `voxlens slice` is asked for: an axis slice, or an oblique plane where one is given.
struct SliceRequest {
  SliceAxis axis = SliceAxis::Axial;
  std::optional<int> index;  ///< along the axis; none: the middle slice
  struct Plane {
    openvdb::Vec3d point, normal;
    int size = 512;  ///< the image's side in pixels
  };
  std::optional<Plane> plane;
  /// Each replaces its half of the scan's default (defaultWindowLevel).
  std::optional<float> window, level;
};

/// The slice a request asks for (axisSlice or obliqueSlice). @throw Error as they do, and for
/// a given window that is not positive.
Image sliceOf(const Volume& volume, const SliceRequest& request);

}  // namespace voxlens
