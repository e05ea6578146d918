// Image formats users bring from VTK-based tools, read through VTK's own readers (legacy .vtk
// STRUCTURED_POINTS, XML .vti, VolVis .slc), and the way back for VTK's algorithms as peers.
#include <voxlens/ingest/VtkImage.h>

#include "Payload.h"
#include "VtkErrors.h"
#include "SlcLayout.h"
#include "VtkLegacyLayout.h"

#include <vtkDataArray.h>
#include <vtkFloatArray.h>
#include <vtkNew.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkSLCReader.h>
#include <vtkSmartPointer.h>
#include <vtkStructuredPoints.h>
#include <vtkStructuredPointsReader.h>
#include <vtkXMLImageDataReader.h>

#include <cstring>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

namespace {

ScalarType fromVtkType(const std::string& file, int vtkType) {
  switch (vtkType) {
    case VTK_UNSIGNED_CHAR: return ScalarType::U8;
    case VTK_CHAR:
    case VTK_SIGNED_CHAR: return ScalarType::I8;
    case VTK_UNSIGNED_SHORT: return ScalarType::U16;
    case VTK_SHORT: return ScalarType::I16;
    case VTK_UNSIGNED_INT: return ScalarType::U32;
    case VTK_INT: return ScalarType::I32;
    case VTK_FLOAT: return ScalarType::F32;
    case VTK_DOUBLE: return ScalarType::F64;
    default: throw errorAbout(file, "VTK scalar type id " + std::to_string(vtkType) + " is not supported");
  }
}

template <typename Reader>
vtkSmartPointer<vtkImageData> runReader(const std::string& file, vtkSmartPointer<Reader> reader) {
  reader->SetFileName(file.c_str());
  updateOrThrow(file, "VTK cannot read it", reader);
  vtkSmartPointer<vtkImageData> image = reader->GetOutput();
  if (!image) throw errorAbout(file, "VTK reader produced no image");
  return image;
}

}  // namespace

Scan readVtkImage(const fs::path& path) {
  const std::string file = path.string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw errorAbout(file, "no such file");
  vtkObject::GlobalWarningDisplayOff();
  const std::string ext = lower(path.extension().string());

  vtkSmartPointer<vtkImageData> image;
  if (ext == ".vti") {
    auto reader = vtkSmartPointer<vtkXMLImageDataReader>::New();
    if (!reader->CanReadFile(file.c_str())) throw errorAbout(file, "not a VTK XML ImageData file");
    image = runReader(file, reader);
  } else if (ext == ".slc") {
    auto reader = vtkSmartPointer<vtkSLCReader>::New();
    if (!reader->CanReadFile(file.c_str())) throw errorAbout(file, "not an SLC file (bad magic number)");
    checkSlcLayout(path);
    image = runReader(file, reader);
  } else {
    auto reader = vtkSmartPointer<vtkStructuredPointsReader>::New();
    reader->SetFileName(file.c_str());
    if (!reader->OpenVTKFile() || !reader->ReadHeader())
      throw errorAbout(file, "not a VTK legacy file");
    reader->CloseVTKFile();
    if (!reader->IsFileStructuredPoints())
      throw errorAbout(file, "is a VTK legacy file but not STRUCTURED_POINTS image data");
    checkLegacyVtkLayout(path);
    image = runReader(file, reader);
  }

  int extent[6];
  image->GetExtent(extent);
  const openvdb::Coord dims(extent[1] - extent[0] + 1, extent[3] - extent[2] + 1, extent[5] - extent[4] + 1);
  vtkDataArray* scalars = image->GetPointData() ? image->GetPointData()->GetScalars() : nullptr;
  if (!scalars) throw errorAbout(file, "holds no point scalars");
  if (scalars->GetNumberOfComponents() != 1)
    throw errorAbout(file, "scalars have " + std::to_string(scalars->GetNumberOfComponents()) +
                               " components; voxlens reads scalar volumes");
  const ScalarType type = fromVtkType(file, scalars->GetDataType());
  const std::size_t bytes = checkedArrayBytes(file, dims, type);
  if (std::size_t(scalars->GetNumberOfValues()) * scalarSize(type) != bytes)
    throw errorAbout(file, "scalar count does not match the image dimensions");

  Scan scan;
  scan.dims = dims;
  scan.type = type;
  scan.bytes.resize(bytes);
  std::memcpy(scan.bytes.data(), scalars->GetVoidPointer(0), bytes);
  double spacing[3], origin[3];
  image->GetSpacing(spacing);
  image->GetOrigin(origin);
  scan.info.dims = dims;
  scan.info.spacing = openvdb::Vec3d(spacing[0], spacing[1], spacing[2]);
  scan.info.origin = openvdb::Vec3d(origin[0] + extent[0] * spacing[0], origin[1] + extent[2] * spacing[1],
                                    origin[2] + extent[4] * spacing[2]);
  scan.info.source = file;
  return scan;
}

vtkSmartPointer<vtkImageData> toVtkImage(const Volume& volume) {
  const auto dense = toDense(*volume.grid, volume.info.dims);
  auto image = vtkSmartPointer<vtkImageData>::New();
  image->SetDimensions(volume.info.dims.x(), volume.info.dims.y(), volume.info.dims.z());
  image->SetSpacing(volume.info.spacing.x(), volume.info.spacing.y(), volume.info.spacing.z());
  image->SetOrigin(volume.info.origin.x(), volume.info.origin.y(), volume.info.origin.z());
  vtkNew<vtkFloatArray> values;
  values->SetNumberOfValues(vtkIdType(dense.size()));
  std::copy(dense.begin(), dense.end(), values->GetPointer(0));
  image->GetPointData()->SetScalars(values);
  return image;
}

}  // namespace voxlens
