/// @file Nifti.h
/// @brief Selections as files: NIfTI label maps, for 3D Slicer, ITK-SNAP and FSL, or .vdb cut-outs.
#pragma once

#include <voxlens/sparse/Volume.h>

#include <filesystem>

namespace voxlens {

/// Whether the path names a NIfTI file: .nii, or .nii.gz.
bool isNiftiPath(const std::filesystem::path& path);

/// @brief Writes mask as a NIfTI-1 label map (.nii, or gzipped .nii.gz): uint8, 1 inside the
/// mask and 0 elsewhere, on the scan's grid (info.dims voxels) with its geometry as both sform
/// and qform, in RAS+ as NIfTI states it. Written to a temporary file and renamed into place.
/// @throw Error naming path for another extension, a missing folder or a failed write.
void writeNiftiLabelMap(const openvdb::MaskGrid& mask, const VolumeInfo& info, const std::filesystem::path& path);

/// @brief Writes a selection of `volume` as `voxlens select -o` does: a NIfTI label map for .nii
/// and .nii.gz, else a .vdb of the values under the mask, with the mask and the volume's facts.
void writeSelection(const Volume& volume, const openvdb::MaskGrid::Ptr& mask, const std::filesystem::path& path);

}  // namespace voxlens
