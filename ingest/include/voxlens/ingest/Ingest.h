/// @file Ingest.h
/// @brief Readers that turn scans on disk into voxlens volumes.
///
/// Every reader decodes into a Scan: the dense voxels in their own value type (never widened to a
/// float copy), plus the facts read from the file. ingest() then builds the sparse Volume slab by
/// slab. Readers check sizes against the file before allocating and throw voxlens::Error with a
/// one-line message naming the file and the problem.
///
/// Formats: raw (caller gives the layout), MetaImage .mhd/.mha and NRRD .nrrd/.nhdr (own small
/// header parsers; raw, gzip and zlib payloads, detached or attached), legacy VTK structured
/// points, .vti and .slc (VTK's readers), NIfTI-1/2 (the NIfTI C library) and DICOM series (GDCM).
#pragma once

#include <voxlens/sparse/Progress.h>
#include <voxlens/sparse/Volume.h>
#include <voxlens/sparse/Warnings.h>

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace voxlens {

enum class ScalarType { U8, I8, U16, I16, U32, I32, F32, F64 };
enum class Endian { Little, Big };

/// "u8", "i16", "f32", ...: @throw Error for unknown names.
ScalarType parseScalarType(const std::string& name);
const char* scalarTypeName(ScalarType type);
std::size_t scalarSize(ScalarType type);

/// A decoded dense scan, x fastest, values in native byte order and their own type.
struct Scan {
  openvdb::Coord dims{0, 0, 0};
  ScalarType type = ScalarType::U8;
  std::vector<std::byte> bytes;
  VolumeInfo info;  ///< spacing, origin, orientation, modality, units, source

  /// The voxels as float slabs, for building the sparse grid.
  DenseSource source() const;
};

/// Bytes a dims x type array needs. @throw Error (naming what) if the product overflows or the
/// array could not fit in this machine's memory, before anything is allocated.
std::size_t checkedArrayBytes(const std::string& what, const openvdb::Coord& dims, ScalarType type);

struct RawLayout {
  openvdb::Coord dims{0, 0, 0};
  ScalarType type = ScalarType::U8;
  Endian endian = Endian::Little;
  std::uint64_t headerBytes = 0;
  openvdb::Vec3d spacing{1.0, 1.0, 1.0};
};

Scan readRaw(const std::filesystem::path& path, const RawLayout& layout);
Scan readMetaImage(const std::filesystem::path& path);
Scan readNrrd(const std::filesystem::path& path);
/// Legacy .vtk structured points, .vti image data and .slc, through VTK's readers.
Scan readVtkImage(const std::filesystem::path& path);
/// NIfTI-1 or NIfTI-2 (.nii, .nii.gz), through Debian's NIfTI C library: volume `frame` of a 4D
/// file (0: the first), scaling slope and intercept applied (as float), the sform (where its
/// code is set, else the qform) turned from RAS+ into LPS. info names the affine used
/// ("affine_from"), the scaling and the frame. @throw Error for damaged headers, truncated data,
/// 5D+ data, unsupported voxel types, sheared affines and a frame the file lacks.
Scan readNifti(const std::filesystem::path& path, int frame = 0);

struct DicomOptions {
  std::string series;     ///< SeriesInstanceUID, or its 1-based number in the listing
  bool resample = false;  ///< resample non-uniform or gapped slice spacing to uniform
};

struct DicomSeries {
  std::string uid;
  std::string description;
  std::string modality;
  int slices = 0;
  int rows = 0;
  int columns = 0;
  std::vector<std::filesystem::path> files;
};

/// Several series in the input and none chosen: the message asks for --series; series lists them.
class DicomSeriesChoice : public Error {
 public:
  DicomSeriesChoice(const std::string& message, std::vector<DicomSeries> series)
      : Error(message), series(std::move(series)) {}
  std::vector<DicomSeries> series;
};

/// DICOM files grouped by SeriesInstanceUID; folders are searched recursively, and their files
/// that do not start like DICOM (a preamble and "DICM", or an element of group 0002 or 0008) are
/// left out.
std::vector<DicomSeries> findDicomSeries(const std::vector<std::filesystem::path>& inputs);

/// One series as a volume: slices ordered along the slice normal, rescale applied (HU for CT),
/// MONOCHROME1 inverted. A gantry-tilted stack is resampled onto an orthogonal grid, and so is
/// uneven spacing with resample; each is said through warn and named in info.attributes
/// ("resampled"), as is what GDCM's codecs print of the files. @throw Error for missing slices
/// or non-uniform spacing (unless resample), non-orthogonal orientation, mixed slice sizes,
/// duplicate positions, undecodable pixel data; DicomSeriesChoice when several series are
/// present and none is chosen.
Scan readDicom(const std::vector<std::filesystem::path>& inputs, const DicomOptions& options,
               const Progress& progress = {}, const Warnings& warn = {});

/// What readScan needs beyond the path: a raw layout for raw files, DICOM choices.
struct ScanOptions {
  std::optional<RawLayout> raw;
  DicomOptions dicom;
  int frame = 0;  ///< the volume of a 4D NIfTI file
  Progress progress;
  Warnings warn;
};

/// Picks the reader from the path: a folder or .dcm (or a file without a known extension) is
/// DICOM; .mhd/.mha, .nrrd/.nhdr, .vtk/.vti/.slc, .nii/.nii.gz by extension; anything with
/// options.raw is raw.
Scan readScan(const std::vector<std::filesystem::path>& inputs, const ScanOptions& options);

/// The sparse volume of a scan; threshold is the air cut (default chosen from the histogram).
Volume ingest(const Scan& scan, std::optional<float> threshold = std::nullopt);

}  // namespace voxlens
