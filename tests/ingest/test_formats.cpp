// MetaImage, NRRD and VTK image ingest, checked against VTK's readers and the data manifest.
#include "TestUtil.h"

#include <voxlens/ingest/Ingest.h>

#include <vtkImageData.h>
#include <vtkMetaImageReader.h>
#include <vtkNew.h>

#include <zlib.h>

#include <cstring>
#include <map>

namespace voxlens {
namespace {

/// An input the fuzz label once crashed a reader with (tests/fuzz/regressions).
std::filesystem::path sharedRegression(const std::string& name) { return std::filesystem::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions" / name; }

using test::sharedData;
using test::TempDir;
using test::errorOf;
using test::scanValues;
using openvdb::Coord;

double mean(const std::vector<float>& v) {
  double sum = 0.0;
  for (float x : v) sum += x;
  return sum / double(v.size());
}

TEST(MetaImage, DetachedRawEqualsVtkMetaImageReader) {
  const auto path = sharedData("volumes/HeadMRVolume.mhd");
  const Scan scan = readMetaImage(path);
  EXPECT_EQ(scan.dims, Coord(48, 62, 42));
  EXPECT_EQ(scan.type, ScalarType::U8);
  EXPECT_EQ(scan.info.spacing, openvdb::Vec3d(4.0));
  vtkNew<vtkMetaImageReader> peer;
  peer->SetFileName(path.c_str());
  peer->Update();
  const auto* peerValues = static_cast<const std::uint8_t*>(peer->GetOutput()->GetScalarPointer());
  const auto ours = scanValues(scan);
  for (size_t n = 0; n < ours.size(); ++n) ASSERT_EQ(ours[n], float(peerValues[n])) << n;
  EXPECT_NEAR(mean(ours), 24.468, 1e-3);  // MANIFEST.md
}

TEST(MetaImage, CompressedLabelsHaveTheManifestCounts) {
  const Scan scan = readMetaImage(sharedData("volumes/frogtissue.mhd"));
  EXPECT_EQ(scan.dims, Coord(500, 470, 136));
  EXPECT_EQ(scan.info.spacing, openvdb::Vec3d(1, 1, 1.5));
  std::map<int, size_t> counts;
  for (float v : scanValues(scan)) ++counts[int(v)];
  EXPECT_EQ(counts[0], 30803043u);
  EXPECT_EQ(counts[10], 204672u);
  EXPECT_EQ(counts[13], 440722u);
  EXPECT_EQ(counts[21], 4u);
}

TEST(MetaImage, AttachedDataAndBigEndian) {
  TempDir dir;
  const std::uint16_t values[2 * 3 * 2] = {1, 2, 300, 4, 5, 6, 7, 8, 9, 1000, 11, 65535};
  std::string text = "ObjectType = Image\nNDims = 3\nDimSize = 2 3 2\nElementType = MET_USHORT\n"
                     "ElementSpacing = 0.5 0.25 3\nOffset = 10 20 30\nElementByteOrderMSB = True\n"
                     "ElementDataFile = LOCAL\n";
  for (auto v : values) text += char(v >> 8), text += char(v & 0xff);
  test::writeText(dir / "a.mha", text);
  const Scan scan = readMetaImage(dir / "a.mha");
  const auto ours = scanValues(scan);
  for (size_t n = 0; n < 12; ++n) EXPECT_EQ(ours[n], float(values[n]));
  EXPECT_EQ(scan.info.origin, openvdb::Vec3d(10, 20, 30));
  EXPECT_EQ(scan.info.spacing, openvdb::Vec3d(0.5, 0.25, 3));
}

TEST(MetaImage, MalformedHeadersAreRefused) {
  TempDir dir;
  test::writeText(dir / "nodims.mhd", "NDims = 3\nElementType = MET_UCHAR\nElementDataFile = x.raw\n");
  EXPECT_NE(errorOf([&] { readMetaImage(dir / "nodims.mhd"); }).find("no DimSize"), std::string::npos);
  test::writeText(dir / "nodata.mhd", "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = gone.raw\n");
  const std::string missing = errorOf([&] { readMetaImage(dir / "nodata.mhd"); });
  EXPECT_NE(missing.find("gone.raw: no such file"), std::string::npos) << missing;
  test::writeText(dir / "badtype.mhd", "NDims = 3\nDimSize = 2 2 2\nElementType = MET_FANCY\nElementDataFile = LOCAL\n");
  EXPECT_NE(errorOf([&] { readMetaImage(dir / "badtype.mhd"); }).find("MET_FANCY"), std::string::npos);
  test::writeText(dir / "baddims.mhd", "NDims = 3\nDimSize = 2 two 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n");
  EXPECT_NE(errorOf([&] { readMetaImage(dir / "baddims.mhd"); }).find("not a list of numbers"), std::string::npos);
  test::writeText(dir / "short.mha", "NDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nabc");
  EXPECT_NE(errorOf([&] { readMetaImage(dir / "short.mha"); }).find("truncated"), std::string::npos);
  // Found by the fuzz label (tests/fuzz/regressions): a zero spacing reached OpenVDB's transform,
  // whose exception ended the process; now one line naming the file.
  const std::string flat = errorOf([&] { ingest(readMetaImage(sharedRegression("metaimage-zero-spacing.mha"))); });
  EXPECT_NE(flat.find("metaimage-zero-spacing.mha: voxel spacing 1.000000 x 0.000000 x 2.000000 is not a positive size"), std::string::npos) << flat;
}

TEST(Nrrd, GzipObliqueScanHasManifestFacts) {
  const Scan scan = readNrrd(sharedData("volumes/FLAIR.nrrd"));
  EXPECT_EQ(scan.dims, Coord(124, 160, 140));
  EXPECT_NEAR(mean(scanValues(scan)), 41.49, 0.01);
  // space directions (-0.99359,0.04970,-0.10151) ... in left-posterior-superior: kept as LPS.
  EXPECT_NEAR(scan.info.orientation[0][0], -0.99359, 1e-4);
  EXPECT_NEAR(scan.info.orientation[1][0], 0.04970, 1e-4);
  EXPECT_NEAR(scan.info.orientation[2][2], 0.94564, 1e-4);
  EXPECT_NEAR(scan.info.spacing[0], 1.0, 1e-3);
  EXPECT_NEAR(scan.info.origin.x(), 64.898, 1e-3);
  EXPECT_EQ(scan.info.frame, "LPS");
}

TEST(Nrrd, ANumberFieldThatIsNoNumberIsNamed) {
  // Found by the fuzz label: std::stoi's exception escaped the reader.
  const std::string error = errorOf([&] { readNrrd(sharedRegression("nrrd-dimension-not-a-number.nrrd")); });
  EXPECT_NE(error.find("dimension: 'three' is not a list of numbers"), std::string::npos) << error;
  // Found by the fuzz label: an ASCII value beyond the voxel type (UB when converted).
  const std::string beyond = errorOf([&] { readNrrd(sharedRegression("nrrd-ascii-value-beyond-the-type.nrrd")); });
  EXPECT_NE(beyond.find("ASCII value 1 (7.77778e+72) does not fit the voxel type"), std::string::npos) << beyond;
}

TEST(Nrrd, MultiFileHeadEqualsTheDicomSeriesInReverseFileOrder) {
  // The CT head's 93 slices, each the last 64 x 64 x 2 bytes (its uncompressed int16 pixels) of
  // its DICOM file, CTHead<n> at z = 1.5 (n - 1) mm. Slice k goes to file slice<93 - k>.raw, so
  // the headers count the files down.
  TempDir dir;
  const Scan dicom = readDicom({sharedData("dicom/ct_head_64x64x93")}, {});
  std::string listed;
  for (int n = 1; n <= 93; ++n) {
    const auto bytes = test::readBytes(sharedData("dicom/ct_head_64x64x93/CTHead" + std::to_string(n) + ".dcm"));
    char name[32];
    std::snprintf(name, sizeof name, "slice%03d.raw", 94 - n);
    test::writeBytes(dir / name, bytes.data() + bytes.size() - 64 * 64 * 2, 64 * 64 * 2);
    listed += std::string(name) + "\n";  // the files of slices 0, 1, ... in turn
  }
  const std::string common =
      "NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 93\nendian: little\nencoding: raw\nspace: left-posterior-superior\n"
      "space directions: (3.2,0,0) (0,3.2,0) (0,0,1.5)\nspace origin: (0,0,0)\n";
  test::writeText(dir / "counted.nhdr", common + "data file: slice%03d.raw 93 1 -1\n\n");
  test::writeText(dir / "listed.nhdr", common + "data file: LIST\n" + listed);
  for (const char* header : {"counted.nhdr", "listed.nhdr"}) {
    const Scan nrrd = readNrrd(dir / header);
    ASSERT_EQ(nrrd.dims, dicom.dims) << header;
    EXPECT_EQ(scanValues(nrrd), scanValues(dicom)) << header;
    EXPECT_TRUE(nrrd.info.origin.eq(dicom.info.origin)) << header;
    EXPECT_TRUE(nrrd.info.spacing.eq(dicom.info.spacing, 1e-6)) << header;
    EXPECT_EQ(nrrd.info.attributes.at("data_files"), "93 (slice093.raw ... slice001.raw)") << header;
  }
  // A LIST with subdim 3: its one file holds the whole volume.
  test::writeText(dir / "halves.nhdr", "NRRD0004\ntype: short\ndimension: 3\nsizes: 64 64 1\nencoding: raw\ndata file: LIST 3\nslice001.raw\n");
  EXPECT_EQ(readNrrd(dir / "halves.nhdr").dims, Coord(64, 64, 1));

  const auto refused = [&](const std::string& dataFile) {
    test::writeText(dir / "bad.nhdr", common + "data file: " + dataFile + "\n\n");
    return errorOf([&] { readNrrd(dir / "bad.nhdr"); });
  };
  EXPECT_NE(refused("slice%03d.raw 93 2 -1").find("data file names 92 files, but the sizes make 93 slabs of 2 dimensions"), std::string::npos);
  EXPECT_NE(refused("slice%s.raw 1 93 1").find("must hold one integer conversion such as %03d"), std::string::npos);
  EXPECT_NE(refused("slice%03d%03d.raw 1 93 1").find("must hold one integer conversion"), std::string::npos);
  EXPECT_NE(refused("slice%03d.raw 1 93 -1").find("names no files"), std::string::npos);
  EXPECT_NE(refused("slice%03d.raw 2 94 1").find("slice094.raw: no such file"), std::string::npos);
  EXPECT_NE(refused("slice%03d.raw 1 93 1 4").find("subdim 4 must be 1, 2 or 3"), std::string::npos);
  EXPECT_NE(refused("LIST").find("data file: LIST is followed by no file names"), std::string::npos);
}

TEST(Nrrd, DetachedRawAsciiAndGzipAgree) {
  TempDir dir;
  const std::int16_t values[3 * 2 * 2] = {-5, 0, 7, 300, -32768, 32767, 1, 2, 3, 4, 5, 6};
  std::string big;
  for (auto v : values) big += char(std::uint16_t(v) >> 8), big += char(std::uint16_t(v) & 0xff);
  test::writeText(dir / "d.raw", big);
  const std::string common = "type: short\ndimension: 3\nsizes: 3 2 2\nspacings: 1 2 3\n";
  test::writeText(dir / "raw.nhdr", "NRRD0004\n# comment\n" + common + "endian: big\nencoding: raw\ndata file: d.raw\n\n");
  std::string ascii;
  for (auto v : values) ascii += std::to_string(v) + " ";
  test::writeText(dir / "ascii.nrrd", "NRRD0004\n" + common + "encoding: ascii\n\n" + ascii);
  // gzip payload of the little-endian values
  std::vector<unsigned char> packed(256);
  z_stream zs{};
  deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<std::int16_t*>(values));
  zs.avail_in = sizeof(values);
  zs.next_out = packed.data();
  zs.avail_out = uInt(packed.size());
  deflate(&zs, Z_FINISH);
  packed.resize(zs.total_out);
  deflateEnd(&zs);
  test::writeText(dir / "gz.nrrd", "NRRD0004\n" + common + "endian: little\nencoding: gzip\n\n" +
                                       std::string(packed.begin(), packed.end()));
  for (const char* name : {"raw.nhdr", "ascii.nrrd", "gz.nrrd"}) {
    const Scan scan = readNrrd(dir / name);
    const auto ours = scanValues(scan);
    for (size_t n = 0; n < 12; ++n) EXPECT_EQ(ours[n], float(values[n])) << name << " " << n;
    EXPECT_EQ(scan.info.spacing, openvdb::Vec3d(1, 2, 3)) << name;
    EXPECT_EQ(scan.info.frame, "") << name << ": no space field, no patient frame";
  }
  // A gzip stream cut short is an error, not silent zeros.
  test::writeText(dir / "cut.nrrd", "NRRD0004\n" + common + "encoding: gzip\n\n" +
                                        std::string(packed.begin(), packed.begin() + 10));
  EXPECT_NE(errorOf([&] { readNrrd(dir / "cut.nrrd"); }).find("truncated"), std::string::npos);
  test::writeText(dir / "magic.nrrd", "PNG\n");
  EXPECT_NE(errorOf([&] { readNrrd(dir / "magic.nrrd"); }).find("not a NRRD file"), std::string::npos);
  test::writeText(dir / "enc.nrrd", "NRRD0004\n" + common + "encoding: bzip2\n\n");
  EXPECT_NE(errorOf([&] { readNrrd(dir / "enc.nrrd"); }).find("bzip2"), std::string::npos);
}

TEST(VtkImage, ClassicVolumesMatchTheManifest) {
  struct Case { const char* path; Coord dims; double mean; float max; };
  for (const Case& c : {Case{"volumes/ironProt.vtk", Coord(68), 13.138, 255.0f},
                        Case{"volumes/neghip.slc", Coord(66), 16.78, 255.0f},
                        Case{"volumes/hydrogen.vti", Coord(64), 0.019, 1.0f}}) {
    const Scan scan = readVtkImage(sharedData(c.path));
    EXPECT_EQ(scan.dims, c.dims) << c.path;
    const auto values = scanValues(scan);
    EXPECT_NEAR(mean(values), c.mean, 5e-4 * std::max(1.0, c.mean)) << c.path;
    EXPECT_NEAR(*std::max_element(values.begin(), values.end()), c.max, 1e-6) << c.path;
  }
}

TEST(VtkImage, AnSlcRunPastItsSliceIsRefusedBeforeVtkDecodesIt) {
  // Found by the fuzz label: VTK's SLC reader decoded this slice past its plane (a heap overrun
  // under ASan, a silently wrong volume in Release).
  const std::string error = errorOf([&] { readVtkImage(sharedRegression("slc-rle-overruns-vtk.slc")); });
  EXPECT_NE(error.find("slc-rle-overruns-vtk.slc: SLC slice 6 has a run past its compressed bytes"), std::string::npos) << error;
  // Cut short inside a slice, or after the header: named too.
  TempDir dir;
  const auto real = test::readBytes(sharedData("volumes/neghip.slc"));
  test::writeBytes(dir / "cut.slc", real.data(), real.size() / 2);
  EXPECT_NE(errorOf([&] { readVtkImage(dir / "cut.slc"); }).find("are left (truncated?)"), std::string::npos);
  test::writeText(dir / "header.slc", "11111\n66 66 66 8\n1 1 1\n1 6 0 1\n");
  EXPECT_NE(errorOf([&] { readVtkImage(dir / "header.slc"); }).find("SLC header ends before its icon width"), std::string::npos);
}

TEST(VtkImage, AKeywordRunIntoBinaryBytesIsTheSectionVtkTakesItFor) {
  // Found by the fuzz label: "field" followed by binary bytes up to the next space is FIELD to
  // VTK's reader, which crashed on the header after it (a segmentation fault in Release too);
  // the layout check took the whole word for an unknown keyword and let it pass.
  const std::string error = errorOf([&] { readVtkImage(sharedRegression("vtk-image-field-keyword-run-into-binary-crashes-vtk.vtk")); });
  EXPECT_NE(error.find("crashes-vtk.vtk: FIELD header is malformed (expected FIELD NAME ARRAYS)"), std::string::npos) << error;
}

TEST(VtkImage, NonImageAndBrokenFilesAreRefused) {
  const auto tract = sharedData("streamlines/tract.FAT_R.vtk");
  EXPECT_NE(errorOf([&] { readVtkImage(tract); }).find("not STRUCTURED_POINTS"), std::string::npos);
  TempDir dir;
  test::writeText(dir / "x.vti", "<VTKFile type=\"ImageData\"><broken");
  const std::string broken = errorOf([&] { readVtkImage(dir / "x.vti"); });
  EXPECT_NE(broken.find((dir / "x.vti").string()), std::string::npos) << broken;
  test::writeText(dir / "x.slc", "not slc");
  EXPECT_NE(errorOf([&] { readVtkImage(dir / "x.slc"); }).find("not an SLC file"), std::string::npos);
}

TEST(ReadScan, PicksTheReaderFromThePath) {
  EXPECT_EQ(readScan({sharedData("volumes/ironProt.vtk")}, {}).dims, Coord(68));
  EXPECT_EQ(readScan({sharedData("volumes/HeadMRVolume.mhd")}, {}).dims, Coord(48, 62, 42));
  TempDir dir;
  test::writeText(dir / "data.raw", "1234");
  EXPECT_NE(errorOf([&] { readScan({dir / "data.raw"}, {}); }).find("give --dims and --type"), std::string::npos);
  EXPECT_NE(errorOf([&] { readScan({dir / "nothing"}, {}); }).find("no such file"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
