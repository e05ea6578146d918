// DICOM series through GDCM: GDCM finds the files, groups nothing for us, and decodes pixel data
// (raw, RLE, JPEG, JPEG-LS, JPEG 2000); voxlens groups by SeriesInstanceUID, orders slices along
// the slice normal and checks the stack before building one volume from it.
#include "DicomLayout.h"
#include "DicomStack.h"
#include "Payload.h"
#include "StderrCapture.h"

#include <voxlens/sparse/Sandbox.h>

#include <gdcmImageReader.h>
#include <gdcmScanner.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <utility>
#include <vector>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

namespace {

const gdcm::Tag kSeriesUid(0x0020, 0x000e);
const gdcm::Tag kSeriesDescription(0x0008, 0x103e);
const gdcm::Tag kModality(0x0008, 0x0060);
const gdcm::Tag kRows(0x0028, 0x0010);
const gdcm::Tag kColumns(0x0028, 0x0011);

std::string tagText(const gdcm::Scanner& scanner, const std::string& file, const gdcm::Tag& tag) {
  const char* value = scanner.GetValue(file.c_str(), tag);
  return value ? trim(value) : std::string();
}

/// Every regular file under the inputs (folders recursively), in a stable order.
std::vector<std::string> expandInputs(const std::vector<fs::path>& inputs) {
  std::vector<std::string> files;
  for (const auto& input : inputs) {
    std::error_code ec;
    if (fs::is_directory(input, ec)) {
      std::vector<std::string> found;
      for (const auto& entry : fs::recursive_directory_iterator(input, ec))
        if (entry.is_regular_file(ec) && entry.path().filename() != "DICOMDIR") found.push_back(entry.path().string());
      if (found.empty()) throw errorAbout(input.string(), "folder holds no files");
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else if (fs::is_regular_file(input, ec)) {
      files.push_back(input.string());
    } else {
      throw errorAbout(input.string(), "no such file or folder");
    }
  }
  return files;
}

/// A decimal string's numbers (DS, backslash-separated) where the data set has the element and
/// every number is positive; empty otherwise.
std::vector<double> positiveDecimals(const gdcm::DataSet& ds, const gdcm::Tag& tag) {
  if (!ds.FindDataElement(tag)) return {};
  const gdcm::ByteValue* bytes = ds.GetDataElement(tag).GetByteValue();
  if (!bytes) return {};
  std::vector<double> values;
  std::istringstream in(std::string(bytes->GetPointer(), bytes->GetLength()));
  for (std::string field; std::getline(in, field, '\\');) {
    char* end = nullptr;
    const double v = std::strtod(field.c_str(), &end);
    if (end == field.c_str() || !(v > 0.0) || !std::isfinite(v)) return {};
    values.push_back(v);
  }
  return values;
}

/// The spacing a file states, from every place DICOM puts it: in-plane PixelSpacing, else
/// ImagerPixelSpacing (projection images such as NM), else what GDCM found (per-frame functional
/// groups); across slices, for one frame, SpacingBetweenSlices, else SliceThickness, and for
/// several frames GDCM's (frame offsets, functional groups). GDCM's 1 mm with no field behind it
/// is no statement: the field's name is left empty then.
void readSpacing(const gdcm::DataSet& ds, const gdcm::Image& image, DicomSlice& slice) {
  const double* gdcmSpacing = image.GetSpacing();
  for (int a = 0; a < 3; ++a) slice.spacing[a] = gdcmSpacing[a];
  for (const auto& [tag, name] : {std::pair{gdcm::Tag(0x0028, 0x0030), "PixelSpacing"}, std::pair{gdcm::Tag(0x0018, 0x1164), "ImagerPixelSpacing"}})
    if (const auto pixel = positiveDecimals(ds, tag); pixel.size() == 2) {
      slice.spacing[0] = pixel[1];  // row spacing (along j) \ column spacing (along i)
      slice.spacing[1] = pixel[0];
      slice.inPlaneFrom = name;
      break;
    }
  if (slice.inPlaneFrom.empty() && (gdcmSpacing[0] != 1.0 || gdcmSpacing[1] != 1.0)) slice.inPlaneFrom = "functional groups";
  if (slice.frames > 1 && gdcmSpacing[2] != 1.0) {
    slice.depthFrom = "frame offsets";
    return;
  }
  for (const auto& [tag, name] : {std::pair{gdcm::Tag(0x0018, 0x0088), "SpacingBetweenSlices"}, std::pair{gdcm::Tag(0x0018, 0x0050), "SliceThickness"}})
    if (const auto depth = positiveDecimals(ds, tag); depth.size() == 1) {
      slice.spacing[2] = depth[0];
      slice.depthFrom = name;
      return;
    }
}

/// What info says of where the spacing came from ("spacing_from").
std::string spacingFrom(const std::string& inPlane, const std::string& depth) {
  const auto stated = [](const std::string& from) { return from.empty() ? std::string("not stated, 1 mm assumed") : from; };
  return "in-plane " + stated(inPlane) + "; across slices " + stated(depth);
}

template <typename T>
void rescaleInto(const std::vector<char>& raw, std::vector<float>& out, double slope, double intercept,
                 bool invert, double lo, double hi) {
  const T* in = reinterpret_cast<const T*>(raw.data());
  out.resize(raw.size() / sizeof(T));
  for (size_t i = 0; i < out.size(); ++i) {
    const double stored = invert ? lo + hi - double(in[i]) : double(in[i]);
    out[i] = float(stored * slope + intercept);
  }
}

DicomSlice readSlice(const std::string& file) {
  gdcm::ImageReader reader;
  reader.SetFileName(file.c_str());
  if (!reader.Read()) throw errorAbout(file, "not a readable DICOM image (corrupt, or no pixel data)");
  const gdcm::Image& image = reader.GetImage();
  const gdcm::PixelFormat& format = image.GetPixelFormat();
  if (format.GetSamplesPerPixel() != 1)
    throw errorAbout(file, "has " + std::to_string(format.GetSamplesPerPixel()) +
                               " samples per pixel (colour); voxlens reads greyscale scans");
  DicomSlice slice;
  slice.file = file;
  const unsigned* dims = image.GetDimensions();
  slice.columns = dims[0];
  slice.rows = dims[1];
  slice.frames = image.GetNumberOfDimensions() > 2 ? dims[2] : 1;
  const double* origin = image.GetOrigin();
  const double* cosines = image.GetDirectionCosines();
  slice.position = openvdb::Vec3d(origin[0], origin[1], origin[2]);
  slice.rowDir = openvdb::Vec3d(cosines[0], cosines[1], cosines[2]);
  slice.colDir = openvdb::Vec3d(cosines[3], cosines[4], cosines[5]);
  readSpacing(reader.GetFile().GetDataSet(), image, slice);

  // Rows x Columns x Frames as the header states them, checked before they are allocated: what
  // the float copy needs must fit in memory, and native pixel data must hold every pixel.
  checkedArrayBytes(file, openvdb::Coord(int(std::min(slice.columns, 1u << 30)), int(std::min(slice.rows, 1u << 30)),
                                         int(std::min(slice.frames, 1u << 30))),
                    ScalarType::F32);
  const std::size_t bufferBytes = image.GetBufferLength();
  if (const gdcm::ByteValue* stored = image.GetDataElement().GetByteValue(); stored && stored->GetLength() < bufferBytes)
    throw errorAbout(file, "pixel data holds " + std::to_string(stored->GetLength()) + " bytes where Rows x Columns x Frames need " +
                               std::to_string(bufferBytes));
  std::vector<char> raw(bufferBytes);
  if (raw.empty() || !image.GetBuffer(raw.data()))
    throw errorAbout(file, "pixel data cannot be decoded (transfer syntax " +
                               std::string(image.GetTransferSyntax().GetString() ? image.GetTransferSyntax().GetString() : "?") + ")");
  const bool invert = image.GetPhotometricInterpretation() == gdcm::PhotometricInterpretation::MONOCHROME1;
  const double slope = image.GetSlope(), intercept = image.GetIntercept();
  const double lo = double(format.GetMin()), hi = double(format.GetMax());
  switch (format.GetScalarType()) {
    case gdcm::PixelFormat::UINT8: rescaleInto<std::uint8_t>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::INT8: rescaleInto<std::int8_t>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::UINT12:
    case gdcm::PixelFormat::UINT16: rescaleInto<std::uint16_t>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::INT12:
    case gdcm::PixelFormat::INT16: rescaleInto<std::int16_t>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::UINT32: rescaleInto<std::uint32_t>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::INT32: rescaleInto<std::int32_t>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::FLOAT32: rescaleInto<float>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    case gdcm::PixelFormat::FLOAT64: rescaleInto<double>(raw, slice.values, slope, intercept, invert, lo, hi); break;
    default: throw errorAbout(file, "pixel format " + std::string(format.GetScalarTypeAsString()) + " is not supported");
  }
  if (slice.values.size() != size_t(slice.columns) * slice.rows * slice.frames)
    throw errorAbout(file, "decoded pixel data does not match its Rows x Columns x Frames");
  return slice;
}

/// What GDCM's codecs print of each file (libjpeg: "Unsupported JPEG data precision 12"), said
/// once per message: a series of 500 slices that all carry the same odd stream gives one line.
class LibraryMessages {
 public:
  void add(const std::string& file, const std::vector<std::string>& lines) {
    for (const auto& line : lines) {
      auto [it, inserted] = seen_.try_emplace(line, Seen{file, {}});
      if (inserted) order_.push_back(line);
      it->second.files.insert(file);
    }
  }
  void sayThrough(const Warnings& warn) const {
    if (!warn) return;
    for (const auto& line : order_) {
      const Seen& seen = seen_.at(line);
      const size_t others = seen.files.size() - 1;
      warn(seen.first + ": GDCM's decoder says: " + line +
           (others ? " (and so of " + std::to_string(others) + " more files of the series)" : ""));
    }
  }

 private:
  struct Seen {
    std::string first;
    std::set<std::string> files;
  };
  std::map<std::string, Seen> seen_;
  std::vector<std::string> order_;
};

}  // namespace

std::vector<DicomSeries> findDicomSeries(const std::vector<fs::path>& inputs) {
  gdcm::Trace::SetError(false);
  gdcm::Trace::SetWarning(false);
  gdcm::Trace::SetDebug(false);
  const auto files = expandInputs(inputs);
  // GDCM trusts what a file declares (DicomLayout.h): every file is walked before GDCM reads it.
  // A folder's files that do not start like DICOM (notes, thumbnails) are left out; a file given
  // alone must be DICOM.
  std::vector<std::string> walked;
  for (const auto& file : files)
    if (files.size() == 1 || startsLikeDicom(file)) {
      checkDicomLayout(file);
      walked.push_back(file);
    }
  gdcm::Scanner scanner;
  for (const auto& tag : {kSeriesUid, kSeriesDescription, kModality, kRows, kColumns}) scanner.AddTag(tag);
  scanner.Scan(walked);

  std::map<std::string, DicomSeries> byUid;
  std::vector<std::string> order;
  for (const auto& file : files) {
    if (!scanner.IsKey(file.c_str())) {
      if (files.size() == 1) throw errorAbout(file, "not a DICOM file");
      continue;  // folders may hold other files (notes, thumbnails)
    }
    const std::string uid = tagText(scanner, file, kSeriesUid);
    auto [it, inserted] = byUid.try_emplace(uid);
    DicomSeries& series = it->second;
    if (inserted) {
      order.push_back(uid);
      series.uid = uid;
      series.description = tagText(scanner, file, kSeriesDescription);
      series.modality = tagText(scanner, file, kModality);
      series.rows = std::atoi(tagText(scanner, file, kRows).c_str());
      series.columns = std::atoi(tagText(scanner, file, kColumns).c_str());
    }
    series.files.push_back(file);
    series.slices = int(series.files.size());
  }
  if (byUid.empty()) throw errorAbout(inputs.front().string(), "holds no DICOM files");
  std::vector<DicomSeries> out;
  for (const auto& uid : order) out.push_back(byUid[uid]);
  return out;
}

Scan readDicom(const std::vector<fs::path>& inputs, const DicomOptions& options, const Progress& progress,
               const Warnings& warn) {
  // GDCM asserts on some damaged files: each GDCM pass runs once in a child process first.
  const std::string where = inputs.empty() ? std::string("DICOM input") : inputs.front().string();
  trialParseInChild(where, [&] { findDicomSeries(inputs); });
  const auto all = findDicomSeries(inputs);
  const DicomSeries* chosen = nullptr;
  if (!options.series.empty()) {
    for (size_t i = 0; i < all.size(); ++i)
      if (all[i].uid == options.series || options.series == std::to_string(i + 1)) chosen = &all[i];
    if (!chosen) throw errorAbout(where, "no series " + options.series + " here (" + std::to_string(all.size()) + " series found)");
  } else if (all.size() > 1) {
    throw DicomSeriesChoice(where + ": holds " + std::to_string(all.size()) +
                                " DICOM series; choose one with --series NUMBER or --series UID",
                            all);
  } else {
    chosen = &all.front();
  }

  // Read and decode every slice of the series. The trial pass's library messages are dropped:
  // the pass in-process says them again.
  {
    StderrCapture quiet;
    trialParseInChild(where, [&] {
      for (const auto& file : chosen->files) readSlice(file);
    });
  }
  // Reading is most of the work; stacking (and any resampling) the rest.
  constexpr double kReadingShare = 0.8;
  std::vector<DicomSlice> slices;
  LibraryMessages messages;
  for (size_t i = 0; i < chosen->files.size(); ++i) {
    StderrCapture capture;
    slices.push_back(readSlice(chosen->files[i]));
    messages.add(chosen->files[i], capture.lines());
    if (progress) progress(kReadingShare * double(i + 1) / double(chosen->files.size()));
  }
  messages.sayThrough(warn);

  const DicomSlice& first = slices.front();
  for (const DicomSlice& s : slices) {
    if (s.columns != first.columns || s.rows != first.rows)
      throw errorAbout(s.file, "mixed slice sizes in one series: " + std::to_string(s.columns) + "x" +
                                   std::to_string(s.rows) + " here, " + std::to_string(first.columns) + "x" +
                                   std::to_string(first.rows) + " in " + first.file);
    if ((s.rowDir - first.rowDir).length() > 1e-3 || (s.colDir - first.colDir).length() > 1e-3)
      throw errorAbout(s.file, "slice orientation differs from the rest of the series");
  }
  if (std::abs(first.rowDir.dot(first.colDir)) > 1e-3)
    throw errorAbout(first.file, "non-orthogonal ImageOrientationPatient (row and column directions are not perpendicular)");
  const openvdb::Vec3d normal = first.rowDir.cross(first.colDir).unitSafe();

  Scan scan;
  VolumeInfo& info = scan.info;
  info.source = chosen->files.size() == 1 ? first.file : where;
  info.modality = chosen->modality.empty() ? "unknown" : chosen->modality;
  info.frame = "LPS";  // ImagePositionPatient and ImageOrientationPatient are in DICOM's patient frame
  info.orientation = openvdb::Mat3d::identity();
  for (int row = 0; row < 3; ++row) {
    info.orientation[row][0] = first.rowDir[row];
    info.orientation[row][1] = first.colDir[row];
    info.orientation[row][2] = normal[row];
  }
  info.spacing = openvdb::Vec3d(first.spacing[0], first.spacing[1], first.spacing[2]);

  if (slices.size() == 1) {  // one file: a single image or a multi-frame volume
    scan.dims = openvdb::Coord(int(first.columns), int(first.rows), int(first.frames));
    info.origin = first.position;
    info.attributes["spacing_from"] = spacingFrom(first.inPlaneFrom, first.depthFrom);
    checkedArrayBytes(first.file, scan.dims, ScalarType::F32);
    scan.type = ScalarType::F32;
    scan.bytes.resize(first.values.size() * sizeof(float));
    std::memcpy(scan.bytes.data(), first.values.data(), scan.bytes.size());
  } else {
    const Progress stacking = [&](double f) { if (progress) progress(kReadingShare + (1.0 - kReadingShare) * f); };
    stackSlices(slices, where, options.resample, warn, stacking, scan);
    info.attributes["spacing_from"] = spacingFrom(first.inPlaneFrom, "slice positions");
  }
  info.dims = scan.dims;
  // CT values count as Hounsfield units when calibrated: air then lies near -1000.
  float minValue = 0.0f;
  const float* values = reinterpret_cast<const float*>(scan.bytes.data());
  if (!scan.bytes.empty()) minValue = *std::min_element(values, values + scan.bytes.size() / sizeof(float));
  info.units = (info.modality == "CT" && minValue <= -900.0f) ? "HU" : "raw";
  return scan;
}

}  // namespace voxlens
