/// @file VtkImage.h
/// @brief A volume as VTK image data, for VTK's algorithms as peers and references (a dense copy).
#pragma once

#include <voxlens/sparse/Volume.h>

#include <vtkImageData.h>
#include <vtkSmartPointer.h>

namespace voxlens {

/// The values in [0, dims) as float point scalars, x fastest, with the volume's spacing and
/// origin (the orientation is not carried: VTK 9.1 image data is axis-aligned).
vtkSmartPointer<vtkImageData> toVtkImage(const Volume& volume);

}  // namespace voxlens
