// NIfTI against references that share nothing with the NIfTI C library: nibabel's affines for the
// real files (MANIFEST.md), their voxel bytes read here by the spec's offsets (zlib for .gz),
// headers written here byte by byte, and label maps parsed back by those offsets.
#include "TestUtil.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Nifti.h>

#include <zlib.h>

#include <cstring>

namespace voxlens {
namespace {

using test::sharedData;
using test::TempDir;
using test::errorOf;
using test::scanValues;
using openvdb::Coord;
namespace fs = std::filesystem;

/// A file's bytes, gunzipped where it is gzip (zlib's gzread reads plain files as they are).
std::vector<char> niftiBytes(const fs::path& path) {
  gzFile in = gzopen(path.c_str(), "rb");
  EXPECT_NE(in, nullptr) << path;
  std::vector<char> bytes;
  char chunk[65536];
  for (int n; (n = gzread(in, chunk, sizeof chunk)) > 0;) bytes.insert(bytes.end(), chunk, chunk + n);
  gzclose(in);
  return bytes;
}

/// A field of a NIfTI-1 header at its byte offset in the spec, in the file's byte order.
template <typename T>
T field(const std::vector<char>& bytes, size_t offset, bool bigEndian) {
  char raw[sizeof(T)];
  std::memcpy(raw, bytes.data() + offset, sizeof(T));
  if (bigEndian) std::reverse(raw, raw + sizeof(T));
  T value;
  std::memcpy(&value, raw, sizeof(T));
  return value;
}

/// nibabel's affine (RAS+ mm, from MANIFEST.md) applied to voxel (i, j, k), then turned to LPS.
openvdb::Vec3d nibabelLps(const double affine[3][4], const openvdb::Vec3d& ijk) {
  openvdb::Vec3d ras;
  for (int r = 0; r < 3; ++r) ras[r] = affine[r][0] * ijk[0] + affine[r][1] * ijk[1] + affine[r][2] * ijk[2] + affine[r][3];
  return {-ras[0], -ras[1], ras[2]};
}

openvdb::Vec3d voxlensWorld(const VolumeInfo& info, const openvdb::Vec3d& ijk) {
  return info.origin + info.orientation * openvdb::Vec3d(ijk[0] * info.spacing[0], ijk[1] * info.spacing[1], ijk[2] * info.spacing[2]);
}

void expectGeometry(const Scan& scan, const double affine[3][4]) {
  EXPECT_EQ(scan.info.frame, "LPS");
  for (const auto& ijk : {openvdb::Vec3d(0, 0, 0), openvdb::Vec3d(scan.dims.x() - 1, 0, 0), openvdb::Vec3d(0, scan.dims.y() - 1, 0),
                          openvdb::Vec3d(3, 5, scan.dims.z() - 1), openvdb::Vec3d(scan.dims.x() - 1, scan.dims.y() - 1, scan.dims.z() - 1)}) {
    const openvdb::Vec3d expected = nibabelLps(affine, ijk), got = voxlensWorld(scan.info, ijk);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(got[a], expected[a], 2e-3) << "voxel " << ijk << " axis " << a;
  }
}

/// The int16 voxels of volume `frame` as the file stores them, read by the header's vox_offset.
std::vector<float> storedInt16(const fs::path& path, const Coord& dims, int frame, bool bigEndian, bool nifti2) {
  const auto bytes = niftiBytes(path);
  const double offset = nifti2 ? double(field<std::int64_t>(bytes, 168, bigEndian)) : double(field<float>(bytes, 108, bigEndian));
  const size_t count = size_t(dims.x()) * size_t(dims.y()) * size_t(dims.z());
  std::vector<float> values(count);
  for (size_t i = 0; i < count; ++i) values[i] = float(field<std::int16_t>(bytes, size_t(offset) + 2 * (count * size_t(frame) + i), bigEndian));
  return values;
}

TEST(Nifti, BigEndianNifti1HasNibabelsAffineAndItsStoredVoxels) {
  const fs::path file = sharedData("volumes/nifti/anatomical.nii");
  const Scan scan = readNifti(file);
  EXPECT_EQ(scan.dims, Coord(33, 41, 25));
  const double affine[3][4] = {{-2, 0, 0, 32}, {0, 2, 0, -40}, {0, 0, 2, -16}};
  expectGeometry(scan, affine);
  EXPECT_EQ(scan.info.attributes.at("affine_from"), "sform (aligned)");
  EXPECT_EQ(scan.info.attributes.at("format"), "NIfTI-1");
  const auto values = scanValues(scan);
  EXPECT_EQ(values, storedInt16(file, scan.dims, 0, /*bigEndian=*/true, false));
  EXPECT_EQ(*std::min_element(values.begin(), values.end()), -610.0f);
  EXPECT_EQ(*std::max_element(values.begin(), values.end()), 30393.0f);
}

TEST(Nifti, Oblique4dFileGivesEachVolumeWithNibabelsAffine) {
  const fs::path file = sharedData("volumes/nifti/example4d.nii.gz");
  const double affine[3][4] = {{-2.0, 0.0, 0.0, 117.8551}, {-0.0, 1.9737, -0.3555, -35.7229}, {0.0, 0.3232, 2.1711, -7.2488}};
  for (int frame : {0, 1}) {
    const Scan scan = readNifti(file, frame);
    EXPECT_EQ(scan.dims, Coord(128, 96, 24));
    expectGeometry(scan, affine);
    EXPECT_EQ(scan.info.attributes.at("volume"), std::to_string(frame) + " of 2 (--frame N)");
    EXPECT_EQ(scanValues(scan), storedInt16(file, scan.dims, frame, false, false)) << "frame " << frame;
  }
  const std::string message = errorOf([&] { readNifti(file, 2); });
  EXPECT_EQ(message, file.string() + ": --frame 2: the file holds 2 volumes (frames 0 to 1)");
  // readScan picks the reader from .nii.gz and passes the frame on.
  ScanOptions options;
  options.frame = 1;
  EXPECT_EQ(scanValues(readScan({file}, options)), storedInt16(file, Coord(128, 96, 24), 1, false, false));
}

TEST(Nifti, Nifti2HasNibabelsAffineAndItsStoredVoxels) {
  const fs::path file = sharedData("volumes/nifti/example_nifti2.nii.gz");
  const Scan scan = readNifti(file, 1);
  EXPECT_EQ(scan.dims, Coord(32, 20, 12));
  const double affine[3][4] = {{-2.0, 0.0, 0.0, 117.8551}, {-0.0, 1.9737, -0.3555, -35.7229}, {0.0, 0.3232, 2.1711, -7.2488}};
  expectGeometry(scan, affine);
  EXPECT_EQ(scan.info.attributes.at("format"), "NIfTI-2");
  EXPECT_EQ(scanValues(scan), storedInt16(file, scan.dims, 1, false, /*nifti2=*/true));
}

/// A NIfTI-1 file written byte by byte from the spec: int16 voxels v(i,j,k) = i + 10 j + 100 k.
struct HandWritten {
  float slope = 0, intercept = 0;
  short qformCode = 0, sformCode = 1;
  float srow[3][4] = {{0, 0, -1.5, 10}, {2, 0, 0, -20}, {0, 3, 0, 30}};  // axes that are not the voxel order
  std::uint8_t units = 2;  // mm
  std::int16_t dims[8] = {3, 4, 5, 6, 1, 1, 1, 1};
  bool withVoxels = true;  // false: the header alone

  void write(const fs::path& path, size_t cutBytes = 0) const {
    std::vector<char> bytes(352, 0);
    const auto put = [&](size_t offset, const auto& value) { std::memcpy(bytes.data() + offset, &value, sizeof value); };
    put(0, std::int32_t(348));
    for (int d = 0; d < 8; ++d) put(40 + 2 * size_t(d), dims[d]);
    put(70, std::int16_t(4));   // datatype int16
    put(72, std::int16_t(16));  // bitpix
    const float pixdim[8] = {1, 1.5, 2, 3, 1, 1, 1, 1};
    for (int d = 0; d < 8; ++d) put(76 + 4 * size_t(d), pixdim[d]);
    put(108, 352.0f);
    put(112, slope);
    put(116, intercept);
    put(123, units);
    put(252, qformCode);
    put(254, sformCode);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) put(280 + 16 * size_t(r) + 4 * size_t(c), srow[r][c]);
    std::memcpy(bytes.data() + 344, "n+1", 4);
    for (int k = 0; withVoxels && k < dims[3]; ++k)
      for (int j = 0; j < dims[2]; ++j)
        for (int i = 0; i < dims[1]; ++i) {
          const std::int16_t v = std::int16_t(i + 10 * j + 100 * k);
          bytes.insert(bytes.end(), reinterpret_cast<const char*>(&v), reinterpret_cast<const char*>(&v) + 2);
        }
    test::writeBytes(path, bytes.data(), bytes.size() - cutBytes);
  }
};

TEST(Nifti, ScalingAndTheSformOfAHandWrittenHeader) {
  TempDir dir;
  HandWritten header;
  header.slope = 2;
  header.intercept = -10;
  header.write(dir / "scaled.nii");
  const Scan scan = readNifti(dir / "scaled.nii");
  EXPECT_EQ(scan.type, ScalarType::F32);
  EXPECT_EQ(scan.info.attributes.at("scaling"), "stored i16 x 2 + -10");
  const auto values = scanValues(scan);
  EXPECT_EQ(values[size_t(3 + 4 * (2 + 5 * 4))], 2.0f * (3 + 20 + 400) - 10.0f);
  // The sform's rows give i -> (0, 2, 0), j -> (0, 0, 3), k -> (-1.5, 0, 0) in RAS+ mm.
  EXPECT_NEAR(scan.info.spacing[0], 2.0, 1e-9);
  EXPECT_NEAR(scan.info.spacing[1], 3.0, 1e-9);
  EXPECT_NEAR(scan.info.spacing[2], 1.5, 1e-9);
  const double affine[3][4] = {{0, 0, -1.5, 10}, {2, 0, 0, -20}, {0, 3, 0, 30}};
  expectGeometry(scan, affine);

  // Unscaled, the voxels keep their stored type.
  header.slope = 0;
  header.write(dir / "plain.nii");
  EXPECT_EQ(readNifti(dir / "plain.nii").type, ScalarType::I16);
  // Metres are turned into millimetres.
  header.units = 1;
  header.write(dir / "metres.nii");
  EXPECT_NEAR(readNifti(dir / "metres.nii").info.spacing[0], 2000.0, 1e-6);
}

TEST(Nifti, DamagedFilesAreRefusedWithTheFileNamed) {
  TempDir dir;
  HandWritten header;
  header.write(dir / "cut.nii", 20);
  EXPECT_EQ(errorOf([&] { readNifti(dir / "cut.nii"); }), (dir / "cut.nii").string() + ": voxel data is truncated or its compression is damaged");
  test::writeText(dir / "noise.nii", std::string(600, 'x'));
  EXPECT_EQ(errorOf([&] { readNifti(dir / "noise.nii"); }), (dir / "noise.nii").string() + ": not a NIfTI file (no valid NIfTI-1 or NIfTI-2 header)");
  HandWritten sheared;
  sheared.srow[0][1] = 1.0f;  // j leans into i: not orthogonal, and no qform to fall back on
  sheared.write(dir / "sheared.nii");
  EXPECT_EQ(errorOf([&] { readNifti(dir / "sheared.nii"); }),
            (dir / "sheared.nii").string() + ": its affine's axes are sheared or degenerate; voxlens needs orthogonal axes");
  HandWritten fiveD;
  fiveD.dims[0] = 5;
  fiveD.dims[5] = 3;
  fiveD.write(dir / "vectors.nii");
  EXPECT_NE(errorOf([&] { readNifti(dir / "vectors.nii"); }).find("5-dimensional data"), std::string::npos);
  // A dim[0] of 32639 (0x7F7F, the same in both byte orders): nifti_image_read mends the dims up
  // to dim[0] in place, past the header's 8; a NIfTI-2 fuzz finding overflowed the stack so.
  HandWritten manyDims;
  manyDims.dims[0] = 32639;
  manyDims.write(dir / "many-dims.nii");
  EXPECT_EQ(errorOf([&] { readNifti(dir / "many-dims.nii"); }),
            (dir / "many-dims.nii").string() + ": damaged NIfTI header: 32639 dimensions, where NIfTI has at most 7");
  const fs::path finding = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/nifti-2-dim0-past-the-header-overflows-nifticlib.nii.gz";
  EXPECT_NE(errorOf([&] { readNifti(finding); }).find("damaged NIfTI header: 262160 dimensions"), std::string::npos);
  // 4 GB of voxels claimed by a header with none: refused from the file's size, not allocated.
  HandWritten claims;
  claims.dims[1] = claims.dims[2] = 2000;
  claims.dims[3] = 500;
  claims.withVoxels = false;
  claims.write(dir / "claims.nii");
  EXPECT_EQ(errorOf([&] { readNifti(dir / "claims.nii"); }), (dir / "claims.nii").string() + ": voxel data is truncated or its compression is damaged");
  HandWritten huge;
  huge.dims[1] = huge.dims[2] = huge.dims[3] = 32000;
  huge.withVoxels = false;
  huge.write(dir / "huge.nii");
  EXPECT_NE(errorOf([&] { readNifti(dir / "huge.nii"); }).find("huge.nii: a 32000x32000x32000 i16 array needs"), std::string::npos);
}

TEST(Nifti, SelectionsBecomeLabelMapsOnTheScansGrid) {
  TempDir dir;
  // The oblique scan's grid, and a box of voxels in it.
  const Scan scan = readNifti(sharedData("volumes/nifti/example4d.nii.gz"));
  openvdb::MaskGrid mask;
  mask.fill(openvdb::CoordBBox(Coord(10, 20, 3), Coord(29, 24, 7)), true, true);
  mask.tree().setValueOn(Coord(127, 95, 23));
  for (const char* name : {"sel.nii.gz", "sel.nii"}) {
    writeNiftiLabelMap(mask, scan.info, dir / name);
    const auto bytes = niftiBytes(dir / name);
    ASSERT_EQ(bytes.size(), 352u + 128u * 96u * 24u) << name;
    EXPECT_EQ(field<std::int16_t>(bytes, 70, false), 2);  // uint8
    EXPECT_EQ(std::string(bytes.data() + 344), "n+1");
    EXPECT_EQ(field<std::int16_t>(bytes, 254, false), 1);
    // Its sform is the scan's own affine (nibabel's, in RAS+).
    const double affine[3][4] = {{-2.0, 0.0, 0.0, 117.8551}, {-0.0, 1.9737, -0.3555, -35.7229}, {0.0, 0.3232, 2.1711, -7.2488}};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) EXPECT_NEAR(field<float>(bytes, 280 + 16 * size_t(r) + 4 * size_t(c), false), affine[r][c], 1e-3);
    size_t labelled = 0;
    for (size_t i = 352; i < bytes.size(); ++i) labelled += bytes[i] == 1;
    EXPECT_EQ(labelled, 20u * 5u * 5u + 1u);
    EXPECT_EQ(bytes[352 + 10 + 128 * (20 + 96 * 3)], 1);
    EXPECT_EQ(bytes[352 + 127 + 128 * (95 + 96 * 23)], 1);
    // voxlens reads its own label map back on the same grid.
    const Scan back = readNifti(dir / name);
    expectGeometry(back, affine);
  }
  EXPECT_NE(errorOf([&] { writeNiftiLabelMap(mask, scan.info, dir / "sel.png"); }).find("sel.png: a NIfTI label map is written as .nii or .nii.gz"),
            std::string::npos);
  EXPECT_NE(errorOf([&] { writeNiftiLabelMap(mask, scan.info, dir / "missing" / "sel.nii"); }).find("does not exist"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
