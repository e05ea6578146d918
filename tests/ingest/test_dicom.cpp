// DICOM series ingest against the files' own facts (MANIFEST.md) and the raw pixel bytes, plus
// every defect of a series that voxlens must name: several series, gaps, non-uniform spacing,
// mixed sizes, duplicates, corrupt and unsupported files; tilted series resampled against an
// analytic field.
#include "TestUtil.h"

#include <voxlens/ingest/Ingest.h>

#include <gdcmAttribute.h>
#include <gdcmReader.h>
#include <gdcmWriter.h>

#include <algorithm>
#include <cstring>

namespace voxlens {
namespace {

using test::sharedData;
using test::TempDir;
using test::errorOf;
using test::scanValues;
using openvdb::Coord;
namespace fs = std::filesystem;

/// Copies a DICOM file, changing its image position and optionally its series UID.
void copyWithPosition(const fs::path& from, const fs::path& to, const openvdb::Vec3d& position,
                      const std::string& seriesUid = "") {
  gdcm::Reader reader;
  reader.SetFileName(from.c_str());
  ASSERT_TRUE(reader.Read()) << from;
  gdcm::DataSet& ds = reader.GetFile().GetDataSet();
  gdcm::Attribute<0x0020, 0x0032> ipp;
  for (unsigned i = 0; i < 3; ++i) ipp.SetValue(position[int(i)], i);
  ds.Replace(ipp.GetAsDataElement());
  if (!seriesUid.empty()) {
    gdcm::Attribute<0x0020, 0x000e> uid;
    uid.SetValue(seriesUid.c_str());
    ds.Replace(uid.GetAsDataElement());
  }
  gdcm::Writer writer;
  writer.SetFile(reader.GetFile());
  writer.SetFileName(to.c_str());
  ASSERT_TRUE(writer.Write()) << to;
}

fs::path ctHeadSlice(int n) { return sharedData("dicom/ct_head_64x64x93/CTHead" + std::to_string(n) + ".dcm"); }

TEST(Dicom, PhilipsCtIsInHounsfieldUnitsWithTheFilesGeometry) {
  const Scan scan = readDicom({sharedData("dicom/ct_philips_phantom_s2010")}, {});
  EXPECT_EQ(scan.dims, Coord(512, 512, 28));
  EXPECT_EQ(scan.info.units, "HU");
  EXPECT_EQ(scan.info.modality, "CT");
  EXPECT_EQ(scan.info.frame, "LPS");
  EXPECT_NEAR(scan.info.spacing[0], 0.451171875, 1e-9);
  EXPECT_NEAR(scan.info.spacing[1], 0.451171875, 1e-9);
  EXPECT_NEAR(scan.info.spacing[2], 5.0, 1e-6);
  EXPECT_NEAR(scan.info.origin.x(), -115.5, 0.01);
  EXPECT_NEAR(scan.info.origin.z(), 696.21, 0.01);
  EXPECT_TRUE(scan.info.orientation.eq(openvdb::Mat3d::identity()));
  const auto values = scanValues(scan);
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  EXPECT_EQ(*lo, -1024.0f);
  EXPECT_EQ(*hi, 782.0f);
  double sum = 0.0;
  for (float v : values) sum += v;
  EXPECT_NEAR(sum / double(values.size()), -830.606, 1e-3);

  // Independently of GDCM: these files are uncompressed little-endian, so the last 512x512x2
  // bytes are the stored pixels; HU = stored - 1024. I10 is InstanceNumber 1, the lowest slice;
  // I150 is the 15th.
  for (const auto& [file, k] : {std::pair{"I10", 0}, std::pair{"I150", 14}}) {
    const auto bytes = test::readBytes(sharedData(std::string("dicom/ct_philips_phantom_s2010/") + file));
    const size_t pixels = 512 * 512;
    ASSERT_GT(bytes.size(), pixels * 2);
    const char* data = bytes.data() + bytes.size() - pixels * 2;
    for (int probe = 0; probe < 50; ++probe) {
      const int row = (probe * 97) % 512, column = (probe * 211 + 40) % 512;
      std::uint16_t stored;
      std::memcpy(&stored, data + 2 * (size_t(row) * 512 + size_t(column)), 2);
      const size_t voxel = size_t(column) + 512 * (size_t(row) + 512 * size_t(k));
      ASSERT_EQ(values[voxel], float(stored) - 1024.0f) << file << " row " << row << " column " << column;
    }
  }
}

TEST(Dicom, UncalibratedCtHeadKeepsRawUnits) {
  const Scan scan = readDicom({sharedData("dicom/ct_head_64x64x93")}, {});
  EXPECT_EQ(scan.dims, Coord(64, 64, 93));
  EXPECT_EQ(scan.info.units, "raw");
  EXPECT_NEAR(scan.info.spacing[0], 3.2, 1e-6);
  EXPECT_NEAR(scan.info.spacing[2], 1.5, 1e-6);
  const auto values = scanValues(scan);
  double sum = 0.0;
  for (float v : values) sum += v;
  EXPECT_NEAR(sum / double(values.size()), 507.687, 1e-3);
}

TEST(Dicom, EveryTransferSyntaxDecodesToTheSamePixels) {
  const auto reference = scanValues(readDicom({sharedData("dicom/transfer_syntax_mr/1.dcm")}, {}));
  ASSERT_EQ(reference.size(), 384u * 384u);
  EXPECT_EQ(*std::max_element(reference.begin(), reference.end()), 2362.0f);
  for (int n = 2; n <= 9; ++n) {
    const auto path = sharedData("dicom/transfer_syntax_mr/" + std::to_string(n) + ".dcm");
    EXPECT_EQ(scanValues(readDicom({path}, {})), reference) << path;
  }
  const auto mr = scanValues(readDicom({sharedData("dicom/single_pydicom/MR_small.dcm")}, {}));
  for (const char* name : {"MR_small_implicit.dcm", "MR_small_bigendian.dcm", "MR_small_RLE.dcm",
                           "MR_small_jpeg_ls_lossless.dcm", "MR_small_jp2klossless.dcm"})
    EXPECT_EQ(scanValues(readDicom({sharedData(std::string("dicom/single_pydicom/") + name)}, {})), mr) << name;
}

TEST(Dicom, MultiFrameDoseGridIsOneVolume) {
  const Scan scan = readDicom({sharedData("dicom/single_pydicom/rtdose.dcm")}, {});
  EXPECT_EQ(scan.dims, Coord(10, 10, 15));
}

TEST(Dicom, SeveralSeriesAreListedAndOneCanBeChosen) {
  TempDir dir;
  for (int n = 1; n <= 93; ++n) fs::create_symlink(ctHeadSlice(n), dir / ("head" + std::to_string(n)));
  fs::create_symlink(sharedData("dicom/single_pydicom/CT_small.dcm"), dir / "other");
  std::vector<DicomSeries> listed;
  try {
    readDicom({dir.path()}, {});
    FAIL() << "no series choice asked";
  } catch (const DicomSeriesChoice& choice) {
    EXPECT_NE(std::string(choice.what()).find("choose one with --series"), std::string::npos);
    listed = choice.series;
  }
  ASSERT_EQ(listed.size(), 2u);
  const auto& head = listed[0].slices == 93 ? listed[0] : listed[1];
  EXPECT_EQ(head.rows, 64);
  DicomOptions options;
  options.series = head.uid;
  EXPECT_EQ(readDicom({dir.path()}, options).dims, Coord(64, 64, 93));
  options.series = "7";
  EXPECT_NE(errorOf([&] { readDicom({dir.path()}, options); }).find("no series 7"), std::string::npos);
}

TEST(Dicom, SpacingComesFromEveryFieldThatStatesItAndIsNeverOneMmSilently) {
  // MANIFEST.md: CT_small states PixelSpacing 0.661468 and SpacingBetweenSlices (and SliceThickness) 5 mm.
  const Scan ct = readDicom({sharedData("dicom/single_pydicom/CT_small.dcm")}, {});
  EXPECT_NEAR(ct.info.spacing[0], 0.661468, 1e-9);
  EXPECT_NEAR(ct.info.spacing[2], 5.0, 1e-9) << "one slice is as deep as the file says";
  EXPECT_EQ(ct.info.attributes.at("spacing_from"), "in-plane PixelSpacing; across slices SpacingBetweenSlices");
  // The NM file states a pixel spacing of 2.26 mm (GDCM alone gave 1 mm) and no depth.
  const Scan nm = readDicom({sharedData("dicom/single_pydicom/JPEG-lossy.dcm")}, {});
  EXPECT_NEAR(nm.info.spacing[0], 2.26, 1e-9);
  EXPECT_NEAR(nm.info.spacing[1], 2.26, 1e-9);
  EXPECT_EQ(nm.info.attributes.at("spacing_from"), "in-plane PixelSpacing; across slices not stated, 1 mm assumed");
  // A series' depth comes from its slice positions.
  const Scan head = readDicom({sharedData("dicom/ct_head_64x64x93")}, {});
  EXPECT_EQ(head.info.attributes.at("spacing_from"), "in-plane PixelSpacing; across slices slice positions");
  // CTHead1 also states ImagerPixelSpacing (3.2 mm): without PixelSpacing that is used; without
  // either, and without a depth, info says so.
  TempDir dir;
  const auto without = [&](const fs::path& to, std::initializer_list<gdcm::Tag> tags) {
    gdcm::Reader reader;
    reader.SetFileName(ctHeadSlice(1).c_str());
    ASSERT_TRUE(reader.Read());
    for (const gdcm::Tag& tag : tags) reader.GetFile().GetDataSet().Remove(tag);
    gdcm::Writer writer;
    writer.SetFile(reader.GetFile());
    writer.SetFileName(to.c_str());
    ASSERT_TRUE(writer.Write());
  };
  without(dir / "imager.dcm", {gdcm::Tag(0x0028, 0x0030)});
  const Scan imager = readDicom({dir / "imager.dcm"}, {});
  EXPECT_NEAR(imager.info.spacing[0], 3.2, 1e-9);
  EXPECT_EQ(imager.info.attributes.at("spacing_from"), "in-plane ImagerPixelSpacing; across slices SliceThickness");
  EXPECT_NEAR(imager.info.spacing[2], 1.5, 1e-9);
  without(dir / "none.dcm", {gdcm::Tag(0x0028, 0x0030), gdcm::Tag(0x0018, 0x1164), gdcm::Tag(0x0018, 0x0050), gdcm::Tag(0x0018, 0x0088)});
  const Scan none = readDicom({dir / "none.dcm"}, {});
  EXPECT_EQ(none.info.attributes.at("spacing_from"), "in-plane not stated, 1 mm assumed; across slices not stated, 1 mm assumed");
}

TEST(Dicom, MissingSliceIsNamedAndCanBeResampled) {
  TempDir dir;
  for (int n = 1; n <= 93; ++n)
    if (n != 50) fs::create_symlink(ctHeadSlice(n), dir / ("s" + std::to_string(n)));
  const std::string message = errorOf([&] { readDicom({dir.path()}, {}); });
  EXPECT_NE(message.find("missing slices: a gap of 3 mm"), std::string::npos) << message;
  DicomOptions resample;
  resample.resample = true;
  const Scan scan = readDicom({dir.path()}, resample);
  EXPECT_EQ(scan.dims.z(), 93);
  EXPECT_NEAR(scan.info.spacing[2], 1.5, 1e-9);
  // The bridged slice is the mean of its neighbours; the others are the acquired ones.
  const Scan full = readDicom({sharedData("dicom/ct_head_64x64x93")}, {});
  const auto a = scanValues(scan), b = scanValues(full);
  const size_t slice = 64 * 64;
  for (size_t i = 0; i < slice; ++i) {
    ASSERT_EQ(a[48 * slice + i], b[48 * slice + i]);
    ASSERT_NEAR(a[49 * slice + i], 0.5f * (b[48 * slice + i] + b[50 * slice + i]), 1e-3);
  }
}

TEST(Dicom, DuplicatePositionsAreRefused) {
  TempDir dir;
  for (int n = 1; n <= 10; ++n) fs::create_symlink(ctHeadSlice(n), dir / ("s" + std::to_string(n)));
  fs::copy_file(ctHeadSlice(5), dir / "copy-of-5");
  EXPECT_NE(errorOf([&] { readDicom({dir.path()}, {}); }).find("duplicate slice position 6 mm"), std::string::npos);
}

TEST(Dicom, NonUniformSpacingIsRefusedUnlessResampled) {
  TempDir dir;
  for (int n = 0; n < 20; ++n)
    copyWithPosition(ctHeadSlice(n + 1), dir / ("s" + std::to_string(n)),
                     openvdb::Vec3d(0, 0, n < 10 ? 1.5 * n : 13.5 + 2.0 * (n - 9)));
  const std::string message = errorOf([&] { readDicom({dir.path()}, {}); });
  EXPECT_NE(message.find("non-uniform slice spacing (1.5 mm to 2 mm)"), std::string::npos) << message;
  DicomOptions resample;
  resample.resample = true;
  std::vector<double> reported;
  const Scan scan = readDicom({dir.path()}, resample, [&](double f) { reported.push_back(f); });
  EXPECT_NEAR(scan.info.spacing[2] * (scan.dims.z() - 1), 13.5 + 20.0, 1e-9);
  // Reading then resampling, reported in order: 20 files, then one report per resampled slice.
  ASSERT_EQ(reported.size(), 20u + size_t(scan.dims.z()));
  EXPECT_TRUE(std::is_sorted(reported.begin(), reported.end()));
  EXPECT_DOUBLE_EQ(reported[19], 0.8);
  EXPECT_DOUBLE_EQ(reported.back(), 1.0);
  // A progress that throws (Ctrl+C) ends the resampling with its message.
  const std::string cancelled = errorOf([&] {
    readDicom({dir.path()}, resample, [](double f) {
      if (f > 0.8) throw Error("cancelled");
    });
  });
  EXPECT_EQ(cancelled, "cancelled");
}

TEST(Dicom, ResamplingDamagedPositionsIsRefusedBeforeAllocating) {
  TempDir dir;
  // Nine slices 1.5 mm apart and one ten kilometres away: 6.7 million slices at the median spacing.
  for (int n = 0; n < 10; ++n)
    copyWithPosition(ctHeadSlice(n + 1), dir / ("s" + std::to_string(n)), openvdb::Vec3d(0, 0, n < 9 ? 1.5 * n : 1e7));
  DicomOptions resample;
  resample.resample = true;
  const std::string message = errorOf([&] { readDicom({dir.path()}, resample); });
  EXPECT_NE(message.find("at the median spacing 1.5 mm would make 6666668 slices, more than 65536"), std::string::npos)
      << message;
}

/// A tilted CT series written slice by slice with GDCM, as a scanner with a tilted gantry writes
/// it: the image planes tilt by `degrees` about the patient's x axis, while the table moves each
/// slice's origin along z by `tableSteps` (mm from the first). Every pixel stores the analytic
/// field `tiltField` at its own patient position.
struct TiltedSeries {
  static constexpr double kPixel = 2.0;  // mm
  static constexpr int kSide = 64;
  openvdb::Vec3d row{1, 0, 0}, col;
  std::vector<openvdb::Vec3d> origins;

  static double tiltField(const openvdb::Vec3d& p) { return 2.0 * p.x() + 3.0 * p.y() - 1.5 * p.z() + 200.0; }

  TiltedSeries(const fs::path& dir, double degrees, const std::vector<double>& tableSteps) {
    const double t = degrees * M_PI / 180.0;
    col = openvdb::Vec3d(0, std::cos(t), std::sin(t));
    gdcm::Reader reader;  // a real CT slice as the template: its UIDs, modality, 64x64 int16
    reader.SetFileName(ctHeadSlice(1).c_str());
    EXPECT_TRUE(reader.Read());
    for (size_t n = 0; n < tableSteps.size(); ++n) {
      origins.emplace_back(-60, -60, tableSteps[n]);
      gdcm::DataSet& ds = reader.GetFile().GetDataSet();
      gdcm::Attribute<0x0020, 0x0032> ipp;
      gdcm::Attribute<0x0020, 0x0037> iop;
      gdcm::Attribute<0x0028, 0x0030> pixelSpacing;
      for (unsigned a = 0; a < 3; ++a) {
        ipp.SetValue(origins.back()[int(a)], a);
        iop.SetValue(row[int(a)], a);
        iop.SetValue(col[int(a)], a + 3);
      }
      pixelSpacing.SetValue(kPixel, 0);
      pixelSpacing.SetValue(kPixel, 1);
      std::vector<std::int16_t> pixels(size_t(kSide) * kSide);
      for (int j = 0; j < kSide; ++j)
        for (int i = 0; i < kSide; ++i)
          pixels[size_t(j) * kSide + size_t(i)] =
              std::int16_t(std::lround(tiltField(origins.back() + i * kPixel * row + j * kPixel * col)));
      gdcm::DataElement pixelData(gdcm::Tag(0x7fe0, 0x0010));
      pixelData.SetVR(gdcm::VR::OW);
      pixelData.SetByteValue(reinterpret_cast<const char*>(pixels.data()), uint32_t(pixels.size() * 2));
      for (const auto& element : {ipp.GetAsDataElement(), iop.GetAsDataElement(), pixelSpacing.GetAsDataElement(), pixelData})
        ds.Replace(element);
      gdcm::Writer writer;
      writer.SetFile(reader.GetFile());
      writer.SetFileName((dir / ("s" + std::to_string(n))).c_str());
      EXPECT_TRUE(writer.Write());
    }
  }

  /// Where a patient point falls in slice n: its pixel coordinates, and its distance off the plane.
  openvdb::Vec3d inSlice(size_t n, const openvdb::Vec3d& p) const {
    const openvdb::Vec3d d = p - origins[n];
    return {d.dot(row) / kPixel, d.dot(col) / kPixel, d.dot(row.cross(col))};
  }
};

/// The patient position of voxel (i, j, k) from the scan's own geometry.
openvdb::Vec3d patientPosition(const VolumeInfo& info, int i, int j, int k) {
  return info.origin + info.orientation * openvdb::Vec3d(i * info.spacing[0], j * info.spacing[1], k * info.spacing[2]);
}

TEST(Dicom, GantryTiltIsResampledOntoAnOrthogonalGridWithTheAnalyticValues) {
  TempDir dir;
  std::vector<double> table;
  for (int n = 0; n < 10; ++n) table.push_back(3.0 * n);
  const TiltedSeries series(dir.path(), 20.0, table);
  std::vector<std::string> warnings;
  const Scan scan = readDicom({dir.path()}, {}, {}, [&](const std::string& line) { warnings.push_back(line); });

  // The grid keeps the image planes' axes; one slice each, 3 cos(20) mm apart along the normal.
  // Sideways the slices drift 27 sin(20) = 9.23 mm = 4.6 pixels: five more rows hold them all.
  EXPECT_EQ(scan.dims, Coord(64, 69, 10));
  EXPECT_NEAR(scan.info.spacing[2], 3.0 * std::cos(20.0 * M_PI / 180.0), 1e-6);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(scan.info.orientation[a][0], series.row[a], 1e-9);
    EXPECT_NEAR(scan.info.orientation[a][1], series.col[a], 1e-9);
  }
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find(dir.path().string() + ": gantry tilt of 20 degrees (slices drift 9.23 mm sideways): resampled onto "
                             "an orthogonal 64x69 grid"), std::string::npos) << warnings[0];
  EXPECT_EQ(scan.info.attributes.at("resampled"), warnings[0].substr(dir.path().string().size() + 2));

  // Each voxel lies in the plane of its slice; inside that slice's pixels it holds the field
  // there (within the int16 rounding of the stored pixels), outside it the lowest stored value.
  const auto values = scanValues(scan);
  const float lowest = *std::min_element(values.begin(), values.end());
  int inside = 0, outside = 0;
  for (int k = 0; k < scan.dims.z(); ++k)
    for (int j = 0; j < scan.dims.y(); ++j)
      for (int i = 0; i < scan.dims.x(); ++i) {
        const openvdb::Vec3d p = patientPosition(scan.info, i, j, k);
        const openvdb::Vec3d at = series.inSlice(size_t(k), p);
        ASSERT_NEAR(at.z(), 0.0, 1e-6) << "voxel " << i << " " << j << " " << k << " is off its slice's plane";
        const float value = values[size_t(i) + 64 * (size_t(j) + 69 * size_t(k))];
        if (at.x() >= 0 && at.x() <= 63 && at.y() >= 0 && at.y() <= 63) {
          ASSERT_NEAR(value, TiltedSeries::tiltField(p), 1.0) << "voxel " << i << " " << j << " " << k;
          ++inside;
        } else if (at.y() < -1e-3 || at.y() > 63 + 1e-3) {
          ASSERT_EQ(value, lowest) << "voxel " << i << " " << j << " " << k;
          ++outside;
        }
      }
  EXPECT_GT(inside, 64 * 60 * 10);
  EXPECT_GT(outside, 64 * 4 * 10);
}

TEST(Dicom, TiltedAndUnevenlySpacedSlicesAreResampledWhenAsked) {
  TempDir dir;
  const TiltedSeries series(dir.path(), 15.0, {0, 3, 6, 9, 14, 17, 20, 23, 26, 29});
  const std::string message = errorOf([&] { readDicom({dir.path()}, {}); });
  EXPECT_NE(message.find("missing slices"), std::string::npos) << message;
  DicomOptions resample;
  resample.resample = true;
  const Scan scan = readDicom({dir.path()}, resample);
  // 29 cos(15) mm along the normal, at about the median 3 cos(15): 11 slices 2.9 cos(15) mm
  // apart. The field is linear, so interpolating within and between slices recovers it wherever
  // both slices hold the point.
  ASSERT_EQ(scan.dims.z(), 11);
  EXPECT_NE(scan.info.attributes.at("resampled").find("gantry tilt of 15 degrees"), std::string::npos);
  EXPECT_NE(scan.info.attributes.at("resampled").find("slice spacing 2.898 to 4.83 mm: resampled to 11 slices 2.801 mm apart"), std::string::npos)
      << scan.info.attributes.at("resampled");
  const auto values = scanValues(scan);
  int checked = 0;
  for (int k = 0; k < scan.dims.z(); ++k)
    for (int j = 0; j < scan.dims.y(); ++j)
      for (int i = 0; i < scan.dims.x(); ++i) {
        const openvdb::Vec3d p = patientPosition(scan.info, i, j, k);
        bool held = true;
        for (size_t n = 0; n < series.origins.size(); ++n) {
          const openvdb::Vec3d at = series.inSlice(n, p);
          held = held && at.y() >= 0 && at.y() <= 63;
        }
        if (!held) continue;
        ASSERT_NEAR(values[size_t(i) + size_t(scan.dims.x()) * (size_t(j) + size_t(scan.dims.y()) * size_t(k))],
                    TiltedSeries::tiltField(p), 1.0)
            << "voxel " << i << " " << j << " " << k;
        ++checked;
      }
  EXPECT_GT(checked, 64 * 50 * 11);
}

TEST(Dicom, MixedSliceSizesAreRefused) {
  TempDir dir;
  for (int n = 1; n <= 10; ++n) fs::create_symlink(ctHeadSlice(n), dir / ("s" + std::to_string(n)));
  gdcm::Reader reader;
  reader.SetFileName(ctHeadSlice(1).c_str());
  ASSERT_TRUE(reader.Read());
  gdcm::Attribute<0x0020, 0x000e> uid;
  uid.SetFromDataSet(reader.GetFile().GetDataSet());
  copyWithPosition(sharedData("dicom/single_pydicom/CT_small.dcm"), dir / "s11", openvdb::Vec3d(0, 0, 15),
                   std::string(uid.GetValue()));
  EXPECT_NE(errorOf([&] { readDicom({dir.path()}, {}); }).find("mixed slice sizes"), std::string::npos);
}

// GDCM's JPEG codecs assert on any libjpeg warning while they read a header, and on precisions
// and component counts they have no codec for (a fuzz finding: a damaged lossless header aborted
// GDCM's 16-bit codec). Each is made here from a real file by changing one byte of its JPEG
// header, and is refused, naming the byte; the real files read as before.
TEST(Dicom, JpegHeadersGdcmCannotReadAreRefusedBeforeIt) {
  TempDir dir;
  const fs::path lossless = sharedData("dicom/transfer_syntax_mr/5.dcm");  // JFIF, then a 16-bit lossless frame
  const fs::path lossy = sharedData("dicom/single_pydicom/JPEG-lossy.dcm");  // a 12-bit extended frame
  EXPECT_EQ(readDicom({lossless}, {}).dims, Coord(384, 384, 1));
  EXPECT_EQ(readDicom({lossy}, {}).dims, Coord(256, 1024, 1));  // 256 columns, 1024 rows
  // Sets the byte `offset` bytes into the first JPEG stream of `file` and reads the copy.
  const auto damaged = [&](const fs::path& file, std::size_t offset, char value, const std::string& name) {
    auto bytes = test::readBytes(file);
    const std::string soi("\xff\xd8\xff", 3);
    const auto start = std::search(bytes.begin(), bytes.end(), soi.begin(), soi.end());
    EXPECT_NE(start, bytes.end());
    *(start + std::ptrdiff_t(offset)) = value;
    test::writeBytes(dir / name, bytes.data(), bytes.size());
    return errorOf([&] { readDicom({dir / name}, {}); });
  };
  const std::string prefix = "damaged DICOM: the JPEG stream of the pixel data fragment at byte ";
  // 5.dcm: SOI, APP0 JFIF (bytes 2..19), SOF3 (20..32), DHT, SOS.
  const std::string jfif = damaged(lossless, 11, '\x02', "jfif-2.dcm");
  EXPECT_NE(jfif.find(prefix), std::string::npos) << jfif;
  EXPECT_NE(jfif.find("has JFIF version 2 (libjpeg reads 1) at byte 2"), std::string::npos) << jfif;
  EXPECT_NE(damaged(lossless, 20, '\x00', "stray.dcm").find("stray bytes before a marker at byte 20"), std::string::npos);
  EXPECT_NE(damaged(lossless, 29, '\x02', "two-components.dcm").find("has 2 components (DICOM's JPEG frames have 1 or 3) at byte 20"),
            std::string::npos);
  EXPECT_NE(damaged(lossless, 24, '\x11', "17-bit.dcm").find("has 17-bit samples in a lossless frame (2 to 16 bits) at byte 20"),
            std::string::npos);
  EXPECT_NE(damaged(lossless, 3, '\xd9', "early-end.dcm").find("has an end of image before any scan at byte 2"), std::string::npos);
  // JPEG-lossy.dcm: SOI, SOF1 (bytes 2..14), DQT, DHT, SOS.
  EXPECT_NE(damaged(lossy, 6, '\x0a', "10-bit.dcm").find("has 10-bit samples in a DCT frame (8 or 12 bits) at byte 2"),
            std::string::npos);
  EXPECT_NE(damaged(lossy, 3, '\xc9', "arithmetic.dcm").find("has a hierarchical or arithmetic-coded frame (FFC9), which GDCM does not decode at byte 2"),
            std::string::npos);
  // The fuzz finding itself.
  const fs::path finding = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-jpeg16-header-asserts-in-gdcm.dcm";
  const std::string found = errorOf([&] { readDicom({finding}, {}); });
  EXPECT_NE(found.find(finding.string() + ": " + prefix), std::string::npos) << found;
}

TEST(Dicom, CorruptAndUnsupportedFilesAreNamed) {
  TempDir dir;
  test::writeText(dir / "noise.dcm", std::string(4000, '\x5a'));
  const std::string noise = errorOf([&] { readDicom({dir / "noise.dcm"}, {}); });
  EXPECT_NE(noise.find((dir / "noise.dcm").string() + ": not a DICOM file"), std::string::npos) << noise;
  // A slice whose "DICM" is damaged and whose preamble is zeros: GDCM read on and allocated a
  // 1.6 GB element (a fuzz finding). Alone it is named; in a folder it is left out, unread.
  {
    auto slice = test::readBytes(ctHeadSlice(1));
    slice[128] = 'X';
    test::writeBytes(dir / "preamble.dcm", slice.data(), slice.size());
    EXPECT_NE(errorOf([&] { readDicom({dir / "preamble.dcm"}, {}); })
                  .find((dir / "preamble.dcm").string() + ": not a DICOM file (no DICM after a 128-byte preamble"),
              std::string::npos);
    fs::create_directories(dir / "series");
    fs::copy_file(ctHeadSlice(2), dir / "series/2.dcm");
    fs::copy_file(dir / "preamble.dcm", dir / "series/1.dcm");
    const auto series = findDicomSeries({dir / "series"});
    ASSERT_EQ(series.size(), 1u);
    EXPECT_EQ(series[0].files, std::vector<fs::path>{dir / "series/2.dcm"});
  }
  const auto bytes = test::readBytes(sharedData("dicom/ct_philips_phantom_s2010/I10"));
  test::writeBytes(dir / "cut.dcm", bytes.data(), 3000);
  const std::string cut = errorOf([&] { readDicom({dir / "cut.dcm"}, {}); });
  EXPECT_NE(cut.find("cut.dcm"), std::string::npos) << cut;
  EXPECT_NE(cut.find("no error"), 0u) << cut;
  // A file cut inside its pixel data (8192 bytes of 64 x 64 int16 end the file) is refused, not
  // read with the missing pixels zero.
  const auto head = test::readBytes(ctHeadSlice(1));
  test::writeBytes(dir / "short.dcm", head.data(), head.size() - 3000);
  const std::string shortPixels = errorOf([&] { readDicom({dir / "short.dcm"}, {}); });
  EXPECT_NE(shortPixels.find((dir / "short.dcm").string() + ": truncated pixel data"), std::string::npos) << shortPixels;
  // A header that states more rows than its pixel data holds is refused before they are read.
  {
    gdcm::Reader reader;
    reader.SetFileName(ctHeadSlice(1).c_str());
    ASSERT_TRUE(reader.Read());
    gdcm::Attribute<0x0028, 0x0010> rows;
    rows.SetValue(128);
    reader.GetFile().GetDataSet().Replace(rows.GetAsDataElement());
    gdcm::Writer writer;
    writer.SetFile(reader.GetFile());
    writer.SetFileName((dir / "rows.dcm").c_str());
    ASSERT_TRUE(writer.Write());
  }
  const std::string rows = errorOf([&] { readDicom({dir / "rows.dcm"}, {}); });
  EXPECT_NE(rows.find("rows.dcm: pixel data holds 8192 bytes where Rows x Columns x Frames need 16384"), std::string::npos) << rows;
  // Bytes after the pixel data that declare a 2.6 GB element (a fuzz finding: GDCM allocated it).
  const fs::path junk = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-element-length-past-the-file.dcm";
  const std::string damaged = errorOf([&] { readDicom({junk}, {}); });
  EXPECT_NE(damaged.find(junk.string() + ": damaged DICOM: element (9300,97FF) at byte 9600 has no VR DICOM defines ('\\xFF\\x98')"), std::string::npos)
      << damaged;
  // StudyInstanceUID's VR damaged from UI into UH, which DICOM does not define: GDCM read a
  // 4-byte length from the UID's first bytes and zero-filled 800 MB, 7 s a read (a fuzz finding).
  const fs::path unknownVr = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-unknown-vr-gdcm-zero-fills-800-mb.dcm";
  EXPECT_NE(errorOf([&] { readDicom({unknownVr}, {}); }).find("damaged DICOM: element (0020,000D) at byte 982 has no VR DICOM defines ('UH')"),
            std::string::npos);
  // An item's delimiter damaged into another (FFFE,xxxx) tag, or left out, so that its sequence
  // ends while the item is open: GDCM asserted on what followed (a fuzz finding). Made from the
  // real slice, whose first sequence holds one item.
  {
    const auto slice = test::readBytes(test::sharedData("dicom/ct_head_64x64x93/CTHead1.dcm"));
    const std::string ends("\xfe\xff\x0d\xe0\x00\x00\x00\x00\xfe\xff\xdd\xe0", 12);
    const auto at = std::search(slice.begin(), slice.end(), ends.begin(), ends.end());
    ASSERT_NE(at, slice.end());
    const std::size_t offset = std::size_t(at - slice.begin());
    auto unknown = slice;
    unknown[offset + 2] = '\x2c';  // (FFFE,E00D) into (FFFE,E02C)
    test::writeBytes(dir / "unknown-item-tag.dcm", unknown.data(), unknown.size());
    EXPECT_NE(errorOf([&] { readDicom({dir / "unknown-item-tag.dcm"}, {}); })
                  .find("damaged DICOM: (FFFE,E02C) at byte " + std::to_string(offset) + " is neither an item nor a delimiter"),
              std::string::npos);
    auto open = slice;
    open.erase(open.begin() + std::ptrdiff_t(offset), open.begin() + std::ptrdiff_t(offset + 8));
    test::writeBytes(dir / "item-left-open.dcm", open.data(), open.size());
    EXPECT_NE(errorOf([&] { readDicom({dir / "item-left-open.dcm"}, {}); })
                  .find("a sequence delimiter at byte " + std::to_string(offset) + " ends no sequence: an item is still open"),
              std::string::npos);
    // SamplesPerPixel (0028,0002) US 1 damaged into 0: GDCM asserted (a fuzz finding).
    const std::string samples("\x28\x00\x02\x00US\x02\x00\x01\x00", 10);
    auto none = slice;
    const auto element = std::search(none.begin(), none.end(), samples.begin(), samples.end());
    ASSERT_NE(element, none.end());
    element[8] = '\0';
    test::writeBytes(dir / "no-samples.dcm", none.data(), none.size());
    EXPECT_NE(errorOf([&] { readDicom({dir / "no-samples.dcm"}, {}); }).find("SamplesPerPixel 0 is not 1, 3 or 4"), std::string::npos);
  }
  // What reading a damaged copy of a real file (written as `name`), or a fuzz finding, says.
  const auto errorReading = [&](const std::vector<char>& bytes, const std::string& name) {
    test::writeBytes(dir / name, bytes.data(), bytes.size());
    return errorOf([&] { readDicom({dir / name}, {}); });
  };
  const auto errorReadingFinding = [](const std::string& name) {
    return errorOf([&] { readDicom({fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions" / name}, {}); });
  };
  // The real JPEG (extended, 12-bit) slice's BitsAllocated (0028,0100) US 16 damaged into 24:
  // GDCM sets up no JPEG codec for more than 16 bits and asserted (a fuzz finding).
  {
    auto slice = test::readBytes(sharedData("dicom/single_pydicom/JPEG-lossy.dcm"));
    const std::string bits("\x28\x00\x00\x01US\x02\x00\x10\x00", 10);
    const auto element = std::search(slice.begin(), slice.end(), bits.begin(), bits.end());
    ASSERT_NE(element, slice.end());
    element[8] = '\x18';
    EXPECT_NE(errorReading(slice, "jpeg-24-bits.dcm")
                  .find("jpeg-24-bits.dcm: damaged DICOM: BitsAllocated 24 in a JPEG transfer syntax, whose samples have at most 16 bits"),
              std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-jpeg-24-bits-allocated-asserts-in-gdcm.dcm").find("BitsAllocated 24 in a JPEG transfer syntax"),
              std::string::npos);
  }
  // The real RT dose's GridFrameOffsetVector (3004,000C, from byte 1142: "0.0\\5.00...", 15
  // offsets) with its first digit damaged, or its offsets run together into one: GDCM read no
  // second offset and asserted (a fuzz finding).
  {
    const auto dose = test::readBytes(sharedData("dicom/single_pydicom/rtdose.dcm"));
    ASSERT_EQ(std::string(dose.begin() + 1142, dose.begin() + 1146), "0.0\\");
    auto damaged = dose;
    damaged[1142] = '\xee';
    EXPECT_NE(errorReading(damaged, "dose-offset.dcm").find("damaged DICOM: element (3004,000C) (DS) at byte 1142 holds '\\xEE.0\\5.0"),
              std::string::npos);
    auto one = dose;
    std::replace(one.begin() + 1142, one.begin() + 1142 + 242, '\\', ' ');
    EXPECT_NE(errorReading(one, "dose-one-offset.dcm").find("GridFrameOffsetVector (3004,000C) at byte 1142 holds one offset"),
              std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-rt-dose-frame-offset-not-a-number-asserts-in-gdcm.dcm").find("(3004,000C) (DS) at byte 1142 holds"),
              std::string::npos);
  }
  // The real slice cut where its meta group ends (its group length, from byte 140, counts from
  // byte 144): GDCM read on for more of the group and asserted (a fuzz finding).
  {
    auto slice = test::readBytes(sharedData("dicom/single_pydicom/CT_small.dcm"));
    slice.resize(144 + std::size_t(std::uint8_t(slice[140])) + (std::size_t(std::uint8_t(slice[141])) << 8));
    EXPECT_NE(errorReading(slice, "meta-only.dcm")
                  .find("meta-only.dcm: damaged DICOM: the file ends inside its meta group (0002), before any data set"),
              std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-ends-in-its-meta-group-asserts-in-gdcm.dcm").find("ends inside its meta group"),
              std::string::npos);
  }
  // The real JPEG-LS slice's sequence delimiter after its fragments (at byte 5978) with its
  // length damaged from 0 into 0xFC000000: GDCM allocated it, 4 GB, as one more fragment (a fuzz
  // finding).
  {
    auto slice = test::readBytes(sharedData("dicom/single_pydicom/MR_small_jpeg_ls_lossless.dcm"));
    ASSERT_EQ(std::string(slice.begin() + 5978, slice.begin() + 5986), std::string("\xfe\xff\xdd\xe0\0\0\0\0", 8));
    slice[5985] = '\xfc';
    EXPECT_NE(errorReading(slice, "delimiter-length.dcm")
                  .find("delimiter-length.dcm: damaged DICOM: the sequence delimiter at byte 5978 has length 4227858432, where a "
                        "delimiter's is 0"),
              std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-sequence-delimiter-length-gdcm-allocates-4-gb.dcm").find("has length 4227858432"),
              std::string::npos);
  }
  // The real RLE slice's one frame (from byte 1536: a header of 2 segments, at 64 and 1948) with
  // its segment count damaged into 65538: GDCM crashed (a fuzz finding); or its second segment
  // moved before its first.
  {
    const auto slice = test::readBytes(sharedData("dicom/single_pydicom/MR_small_RLE.dcm"));
    ASSERT_EQ(std::string(slice.begin() + 1536, slice.begin() + 1544), std::string("\x02\0\0\0\x40\0\0\0", 8));
    auto count = slice;
    count[1538] = '\x01';
    EXPECT_NE(errorReading(count, "rle-count.dcm")
                  .find("rle-count.dcm: damaged DICOM: the RLE frame at byte 1536 has 65538 segments (RLE has 1 to 15)"),
              std::string::npos);
    auto order = slice;
    order[1544] = '\x20';
    order[1545] = '\0';
    EXPECT_NE(errorReading(order, "rle-order.dcm").find("has segment 2 at offset 32"), std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-rle-segment-count-crashes-gdcm.dcm").find("65538 segments"), std::string::npos);
  }
  // The real JPEG 2000 slice's codestream (from byte 1548, 4314 bytes) with the length of its
  // comment (COM, at codestream byte 80, after the coding style) damaged into 65535: GDCM walked
  // on past the stream to the first tile and crashed (a fuzz finding).
  {
    auto slice = test::readBytes(sharedData("dicom/single_pydicom/MR_small_jp2klossless.dcm"));
    ASSERT_EQ(std::string(slice.begin() + 1628, slice.begin() + 1632), std::string("\xff\x64\x00\x28", 4));
    slice[1630] = slice[1631] = '\xff';
    EXPECT_NE(errorReading(slice, "j2k-length.dcm")
                  .find("j2k-length.dcm: damaged DICOM: the JPEG 2000 stream of the pixel data fragment at byte 1548 has a marker "
                        "segment FF64 of 65535 bytes, past the stream's end (4230 left) at byte 80"),
              std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-j2k-segment-length-past-the-stream-crashes-gdcm.dcm").find("past the stream's end"),
              std::string::npos);
    // Its width (Xsiz, at codestream byte 8) damaged from 64 into 320: GDCM decoded the frame
    // into the image's buffer and freed what it had not allocated (a fuzz finding).
    auto wide = test::readBytes(sharedData("dicom/single_pydicom/MR_small_jp2klossless.dcm"));
    ASSERT_EQ(std::string(wide.begin() + 1556, wide.begin() + 1560), std::string("\0\0\0\x40", 4));
    wide[1558] = '\x01';
    EXPECT_NE(errorReading(wide, "j2k-wide.dcm").find("has a frame of 320 x 64 where Columns x Rows say 64 x 64"), std::string::npos);
    EXPECT_NE(errorReadingFinding("dicom-j2k-frame-wider-than-the-image-bad-free-in-gdcm.dcm").find("where Columns x Rows say 64 x 64"),
              std::string::npos);
    // The stream as a JP2 file whose second box's length (4) is shorter than its own header:
    // GDCM's box walk would step back and read on unbounded.
    const std::string jp2("\0\0\0\x0c" "jP  \r\n\x87\n" "\0\0\0\x04" "ftyp", 20);
    std::copy(jp2.begin(), jp2.end(), slice.begin() + 1548);
    EXPECT_NE(errorReading(slice, "jp2-box.dcm").find("has a box of 4 bytes, shorter than its header at byte 12"), std::string::npos);
  }
  // What a defined-length sequence holds ends with it. The real slice's OtherPatientIDsSequence
  // (0010,1002) holds 72 bytes from byte 994: two items of 28 bytes, the second from byte 1030.
  // Its length damaged from 28 into 7168: GDCM read on past the sequence and asserted (a fuzz
  // finding); an element header in its place is no item at all.
  {
    const auto slice = test::readBytes(sharedData("dicom/single_pydicom/CT_small.dcm"));
    const std::string item("\xfe\xff\x00\xe0\x1c\x00\x00\x00", 8);
    ASSERT_EQ(std::string(slice.begin() + 1030, slice.begin() + 1038), item);
    auto longer = slice;
    longer[1034] = '\x00';
    longer[1035] = '\x1c';
    test::writeBytes(dir / "item-past-its-sequence.dcm", longer.data(), longer.size());
    EXPECT_NE(errorOf([&] { readDicom({dir / "item-past-its-sequence.dcm"}, {}); })
                  .find("damaged DICOM: item (FFFE,E000) declares 7168 bytes from byte 1038, past the end of the item or "
                        "sequence that holds it (byte 1066)"),
              std::string::npos);
    auto loose = slice;
    const std::string element("\x10\x00\x20\x00LO\x1c\x00", 8);  // (0010,0020) LO, 28 bytes
    std::copy(element.begin(), element.end(), loose.begin() + 1030);
    test::writeBytes(dir / "element-outside-items.dcm", loose.data(), loose.size());
    EXPECT_NE(errorOf([&] { readDicom({dir / "element-outside-items.dcm"}, {}); })
                  .find("damaged DICOM: element (0010,0020) at byte 1030 lies in a sequence outside its items"),
              std::string::npos);
    const fs::path finding = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-item-past-its-sequence-asserts-in-gdcm.dcm";
    EXPECT_NE(errorOf([&] { readDicom({finding}, {}); }).find("past the end of the item or sequence that holds it"),
              std::string::npos);
  }
  // RescaleSlope's VR damaged from DS into UL: GDCM's attribute reader asserted (a fuzz finding).
  const fs::path slope = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-rescale-slope-as-ul-asserts-in-gdcm.dcm";
  EXPECT_NE(errorOf([&] { readDicom({slope}, {}); }).find("element (0028,1053) at byte 1346 has VR UL where DICOM defines DS"),
            std::string::npos);
  // Four stray bytes after the pixel data: GDCM asserts on them (a fuzz finding).
  const fs::path stray = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-partial-element-asserts-in-gdcm.dcm";
  EXPECT_NE(errorOf([&] { readDicom({stray}, {}); }).find("damaged DICOM: 4 stray bytes after the last element"), std::string::npos);
  // NumberOfFrames' tag damaged into (0028,4008), out of order: GDCM asserted (a fuzz finding).
  const fs::path unordered = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-tags-out-of-order-assert-in-gdcm.dcm";
  EXPECT_NE(errorOf([&] { readDicom({unordered}, {}); }).find("element (0028,0009) at byte 976 follows (0028,4008)"),
            std::string::npos);
  // Pixel data's VR damaged into OL, undefined length kept: GDCM asserted (a fuzz finding).
  const fs::path undefinedOl = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-undefined-length-vr-asserts-in-gdcm.dcm";
  EXPECT_NE(errorOf([&] { readDicom({undefinedOl}, {}); }).find("element (7FE0,0010) (OL) has an undefined length"),
            std::string::npos);
  // A deflated data set is walked inflated: the real one reads, a damaged one is named.
  EXPECT_EQ(readDicom({sharedData("dicom/single_pydicom/image_dfl.dcm")}, {}).dims, Coord(512, 512, 1));
  const fs::path deflated = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/dicom-deflated-length-in-gdcm.dcm";
  const std::string inflated = errorOf([&] { readDicom({deflated}, {}); });
  EXPECT_NE(inflated.find("damaged DICOM"), std::string::npos) << inflated;
  const std::string rgb = errorOf([&] { readDicom({sharedData("dicom/single_pydicom/ExplVR_BigEnd.dcm")}, {}); });
  EXPECT_NE(rgb.find("samples per pixel"), std::string::npos) << rgb;
  fs::create_directories(dir / "empty");
  EXPECT_NE(errorOf([&] { readDicom({dir / "empty"}, {}); }).find("folder holds no files"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
