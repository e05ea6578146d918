/// @file DicomStack.h
/// @brief The slices of one DICOM series stacked into one volume: ordered along the slice
/// normal, checked for gaps and duplicates, and resampled onto an orthogonal grid where the stack
/// is sheared (gantry tilt) or unevenly spaced.
#pragma once

#include <voxlens/ingest/Ingest.h>
#include <voxlens/sparse/Warnings.h>

#include <string>
#include <vector>

namespace voxlens::ingest_internal {

/// One decoded DICOM image, in its own pixel grid.
struct DicomSlice {
  std::string file;
  unsigned columns = 0, rows = 0, frames = 1;
  openvdb::Vec3d position, rowDir, colDir;
  double spacing[3] = {1, 1, 1};
  std::string inPlaneFrom, depthFrom;  ///< the fields the spacing was read from ("" where none states it)
  std::vector<float> values;           ///< rescaled, x fastest
};

/// @brief Stacks two or more single-frame slices of equal size and orientation into scan.
///
/// The grid's axes are the slices' row, column and normal directions, its origin the lowest
/// corner that holds every slice. A stack whose slices drift sideways (gantry tilt) is sheared
/// back: each slice is sampled bilinearly at the grid's points, outside it the series' lowest
/// value. Uneven spacing along the normal is refused unless resample is set; then the grid
/// steps at the median spacing, linearly between the slices around each step. Every
/// resampling is said through warn and recorded in info.attributes["resampled"].
/// @param where names the series in messages.
/// @throw Error for duplicate positions, missing slices or uneven spacing (without resample),
/// and a resampled grid too large to be anatomy.
void stackSlices(std::vector<DicomSlice>& slices, const std::string& where, bool resample, const Warnings& warn,
                 const Progress& progress, Scan& scan);

}  // namespace voxlens::ingest_internal
