// The voxlens command line: the happy path and the promise for bad input (one line naming the
// file, non-zero exit, no output file left behind).
#include "TestUtil.h"

#include <cstdlib>
#include <fstream>

namespace voxlens {
namespace {

using test::runVoxlens;
using test::TempDir;
namespace fs = std::filesystem;

void expectCleanFailure(const std::string& args, const std::string& fragment, const fs::path& output) {
  std::string out, err;
  EXPECT_EQ(runVoxlens(args, &out, &err), 1) << args << "\n" << err;
  EXPECT_NE(err.find(fragment), std::string::npos) << args << "\n" << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << "one line: " << err;
  EXPECT_FALSE(fs::exists(output)) << args;
  for (const auto& entry : fs::directory_iterator(output.parent_path()))
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << "temporary left: " << entry.path();
}

TEST(Cli, IngestRawThenInfo) {
  TempDir dir;
  std::vector<std::uint16_t> values(16 * 16 * 16);
  for (size_t n = 0; n < values.size(); ++n) values[n] = std::uint16_t(n % 977);
  test::writeBytes(dir / "v.raw", values.data(), values.size() * 2);
  std::string out;
  ASSERT_EQ(runVoxlens("ingest " + (dir / "v.raw").string() + " --dims 16 16 16 --type u16 --spacing 0.5 0.5 1 -o " +
                           (dir / "v.vdb").string() + " --threshold 100",
                       &out), 0);
  EXPECT_NE(out.find("dims       16 x 16 x 16 voxels"), std::string::npos) << out;
  ASSERT_EQ(runVoxlens("info " + (dir / "v.vdb").string(), &out), 0);
  EXPECT_NE(out.find("spacing    0.5 x 0.5 x 1 mm"), std::string::npos) << out;
  EXPECT_NE(out.find("values     0 .. 976 raw (air threshold 100"), std::string::npos) << out;
}

TEST(Cli, PolylinesBecomeDensityVolumes) {
  TempDir dir;
  std::string out;
  // A .tck implies --kde; a .vtk flow field needs it.
  ASSERT_EQ(runVoxlens("ingest " + test::sharedData("streamlines/tract.SLF1_R.tck").string() + " --resolution 96 --radius 3 -o " +
                           (dir / "slf.vdb").string(), &out), 0) << out;
  EXPECT_NE(out.find("modality   density, values in mm/voxel"), std::string::npos) << out;
  EXPECT_NE(out.find("gaussian kernel, radius 3 voxels, weighted by length, 13 polylines, 156 points"), std::string::npos) << out;
  ASSERT_EQ(runVoxlens("ingest " + test::sharedData("streamlines/carotid.vtk").string() +
                           " --kde --seeds 40 --resolution 64 --radius 2 --kernel epanechnikov --normalise peak -o " +
                           (dir / "carotid.vdb").string(), &out), 0) << out;
  EXPECT_NE(out.find("values     0 .. 1 peak=1"), std::string::npos) << out;
  EXPECT_NE(out.find("from 40 pseudo-random seeds"), std::string::npos) << out;
  ASSERT_EQ(runVoxlens("ingest " + test::sharedData("trajectories/ajaccio.json.gz").string() +
                           " --resolution 64 --radius 2 --altitude-scale 5 -o " + (dir / "ajaccio.vdb").string(), &out), 0) << out;
  EXPECT_NE(out.find("spacing"), std::string::npos);
  EXPECT_NE(out.find(" m (extent"), std::string::npos) << out;
  EXPECT_NE(out.find("z = altitude in m x 5"), std::string::npos) << out;
  ASSERT_EQ(runVoxlens("synth flow --size 128 -o " + (dir / "flow.vdb").string(), &out), 0) << out;
  ASSERT_EQ(runVoxlens("info " + (dir / "flow.vdb").string(), &out), 0);
  EXPECT_NE(out.find("labels     1 objects: 1=vortex"), std::string::npos) << out;

  // Bad polyline input and options: one line, no output.
  const auto output = dir / "bad.vdb";
  test::writeText(dir / "flights.csv", "time,lat,lon\n1,2,3\n");
  expectCleanFailure("ingest " + (dir / "flights.csv").string() + " -o " + output.string(), "CSV has no column 'timestamp'", output);
  expectCleanFailure("ingest " + (dir / "flights.csv").string() + " --field speed=x -o " + output.string(),
                     "--field speed=x: expected NAME=COLUMN", output);
  expectCleanFailure("ingest " + (dir / "flights.csv").string() + " --time-window soon later -o " + output.string(),
                     "--time-window soon later", output);
  const std::string tck = test::sharedData("streamlines/tract.SLF1_R.tck").string();
  expectCleanFailure("ingest " + tck + " --radius 0 -o " + output.string(), "kernel radius", output);
  expectCleanFailure("ingest " + tck + " --min-length 1000 -o " + output.string(), "no polyline is left", output);
  expectCleanFailure("ingest " + test::sharedData("volumes/HeadMRVolume.mhd").string() + " --kde -o " + output.string(),
                     "not a polyline format", output);
}

TEST(Cli, BadInputEndsInOneLineAndNoOutput) {
  TempDir dir;
  std::vector<char> bytes(1000, 1);
  test::writeBytes(dir / "v.raw", bytes.data(), bytes.size());
  const auto out = dir / "out.vdb";
  const std::string raw = "ingest " + (dir / "v.raw").string() + " -o " + out.string();
  expectCleanFailure(raw + " --dims 10 10 11 --type u8", "truncated", out);
  expectCleanFailure(raw + " --dims 10 10 5 --type u8", "do not match", out);
  expectCleanFailure(raw + " --dims 100000 100000 100000 --type f64", "more than half", out);
  expectCleanFailure(raw + " --dims 10 10 10 --type u12", "unknown voxel type", out);
  expectCleanFailure("ingest " + (dir / "absent").string() + " -o " + out.string(), "no such file", out);
  // Two volumes where one is expected: said as such (not "holds no DICOM files").
  test::writeText(dir / "a.mhd", "NDims = 3\n");
  test::writeText(dir / "b.mhd", "NDims = 3\n");
  expectCleanFailure("ingest " + (dir / "a.mhd").string() + " " + (dir / "b.mhd").string() + " -o " + out.string(),
                     "2 inputs given (a.mhd, b.mhd): ingest takes one volume file, or the files of one DICOM series", out);
  expectCleanFailure("info " + (dir / "v.raw").string(), "not a readable OpenVDB file", out);
  const auto nowhere = dir / "no" / "x.vdb";
  std::string err;
  EXPECT_EQ(runVoxlens("ingest " + (dir / "v.raw").string() + " --dims 10 10 10 --type u8 -o " + nowhere.string(),
                       nullptr, &err), 1);
  // Refused before the scan is read.
  EXPECT_NE(err.find(nowhere.string() + ": its folder " + (dir / "no").string() + " does not exist"), std::string::npos) << err;
  EXPECT_EQ(runVoxlens("synth baggage --size 128 -o " + nowhere.string(), nullptr, &err), 1);
  EXPECT_NE(err.find(nowhere.string() + ": its folder " + (dir / "no").string() + " does not exist"), std::string::npos) << err;
  // The output may never be the input.
  EXPECT_EQ(runVoxlens("ingest " + (dir / "v.raw").string() + " --dims 10 10 10 --type u8 -o " +
                           (dir / "v.raw").string(), nullptr, &err), 1);
  EXPECT_NE(err.find("never writes over its input"), std::string::npos) << err;
  EXPECT_EQ(test::readBytes(dir / "v.raw"), bytes);
}

TEST(Cli, SystemInfoNamesTheSimdTargetsAndVoxlensSimdForcesOne) {
  std::string out, err;
  ASSERT_EQ(runVoxlens("info --system", &out), 0);
  EXPECT_NE(out.find("raycast kernel: "), std::string::npos) << out;
  EXPECT_NE(out.find("scalar (VOXLENS_SIMD=NAME forces one)"), std::string::npos) << out;
  // The environment variable is read before the first frame; the portable baseline is always there.
  setenv("VOXLENS_SIMD", "scalar", 1);
  EXPECT_EQ(runVoxlens("info --system", &out), 0);
  EXPECT_NE(out.find("raycast kernel: scalar (1 rays per vector)"), std::string::npos) << out;
  TempDir dir;
  ASSERT_EQ(runVoxlens("synth baggage --size 128 -o " + (dir / "bag.vdb").string(), &out), 0);
  setenv("VOXLENS_SIMD", "neon", 1);
  EXPECT_EQ(runVoxlens("info --system", &out, &err), 1);
  EXPECT_NE(err.find("VOXLENS_SIMD=neon: SIMD target 'neon'"), std::string::npos) << err;
  expectCleanFailure("render " + (dir / "bag.vdb").string() + " --size 64x48 -o " + (dir / "bag.png").string(),
                     "VOXLENS_SIMD=neon", dir / "bag.png");
  unsetenv("VOXLENS_SIMD");
}

TEST(Cli, SeveralDicomSeriesAreListed) {
  TempDir dir;
  fs::create_symlink(test::sharedData("dicom/single_pydicom/CT_small.dcm"), dir / "a");
  fs::create_symlink(test::sharedData("dicom/single_pydicom/MR_small.dcm"), dir / "b");
  std::string err;
  EXPECT_EQ(runVoxlens("ingest " + dir.path().string() + " -o " + (dir / "x.vdb").string(), nullptr, &err), 1);
  EXPECT_NE(err.find("series found:\n  1: 1 slices"), std::string::npos) << err;
  EXPECT_NE(err.find("choose one with --series"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir / "x.vdb"));
}

TEST(Cli, LibraryMessagesAreWarningsThatQuietSilences) {
  // libjpeg inside GDCM complains of this 12-bit JPEG stream (MANIFEST.md) and decodes it.
  TempDir dir;
  const fs::path jpeg = test::sharedData("dicom/single_pydicom/JPEG-lossy.dcm");
  std::string err;
  ASSERT_EQ(runVoxlens("ingest " + jpeg.string() + " -o " + (dir / "a.vdb").string(), nullptr, &err), 0) << err;
  EXPECT_EQ(err, "voxlens: warning: " + jpeg.string() + ": GDCM's decoder says: Unsupported JPEG data precision 12\n" +
                     "voxlens: warning: " + jpeg.string() + ": GDCM's decoder says: Invalid SOS parameters for sequential JPEG\n");
  std::string quietErr;
  ASSERT_EQ(runVoxlens("ingest -q " + jpeg.string() + " -o " + (dir / "b.vdb").string(), nullptr, &quietErr), 0);
  EXPECT_EQ(quietErr, "");
  EXPECT_TRUE(fs::exists(dir / "b.vdb"));
}

TEST(Cli, NiftiIngestTakesAFrame) {
  TempDir dir;
  const fs::path nifti = test::sharedData("volumes/nifti/example4d.nii.gz");
  std::string out;
  ASSERT_EQ(runVoxlens("ingest " + nifti.string() + " --frame 1 -o " + (dir / "f1.vdb").string(), &out), 0);
  EXPECT_NE(out.find("volume     1 of 2 (--frame N)"), std::string::npos) << out;
  EXPECT_NE(out.find("affine_from sform (scanner)"), std::string::npos) << out;
  expectCleanFailure("ingest " + nifti.string() + " --frame 5 -o " + (dir / "f5.vdb").string(), "--frame 5: the file holds 2 volumes",
                     dir / "f5.vdb");
}

TEST(Cli, SynthBaggageWritesALabelledBag) {
  TempDir dir;
  ASSERT_EQ(runVoxlens("synth baggage --size 256 -o " + (dir / "a.vdb").string()), 0);
  std::string info;
  ASSERT_EQ(runVoxlens("info " + (dir / "a.vdb").string(), &info), 0);
  EXPECT_NE(info.find("labels     13 objects"), std::string::npos) << info;
  EXPECT_NE(info.find("modality   baggage-CT, values in HU"), std::string::npos) << info;
  std::string err;
  EXPECT_NE(runVoxlens("synth baggage --size 100 -o " + (dir / "b.vdb").string(), nullptr, &err), 0);
  EXPECT_NE(err.find("--size"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir / "b.vdb"));
}

TEST(Cli, RenderAndSliceWritePngsAndRefuseBadArguments) {
  TempDir dir;
  const auto bag = dir / "bag.vdb";
  ASSERT_EQ(runVoxlens("synth baggage --size 256 -o " + bag.string()), 0);
  const auto png = dir / "out.png";
  ASSERT_EQ(runVoxlens("render " + bag.string() + " --size 64x48 --preset 2.5 -o " + png.string()), 0);
  const auto bytes = test::readBytes(png);
  ASSERT_GT(bytes.size(), 8u);
  EXPECT_EQ(std::string(bytes.begin() + 1, bytes.begin() + 4), "PNG");
  fs::remove(png);
  ASSERT_EQ(runVoxlens("slice " + bag.string() + " --axis coronal -o " + png.string()), 0);
  fs::remove(png);

  const std::string render = "render " + bag.string() + " -o " + png.string();
  expectCleanFailure(render + " --size 0x10", "image sides must be 1..16384", png);
  expectCleanFailure(render + " --size 640by480", "expected WIDTHxHEIGHT", png);
  expectCleanFailure(render + " --preset 7", "--preset 7: this volume's presets are 0 .. 5 (all, organic", png);
  expectCleanFailure(render + " --tf baggage --preset 7", "baggage presets run from 0 to 5", png);
  expectCleanFailure(render + " --tf ct:brain", "unknown CT preset", png);
  test::writeText(dir / "cam.json", "{\"target\": [1, 2");
  expectCleanFailure(render + " --camera " + (dir / "cam.json").string(), "malformed camera JSON", png);
  test::writeText(dir / "tf.json", "{\"colors\": [[0, 1, 1, 1]], \"opacities\": [[1, 0.5], [0, 0.2]]}");
  expectCleanFailure(render + " --tf " + (dir / "tf.json").string(),
                     (dir / "tf.json").string() + ": transfer function points must have increasing values", png);
  expectCleanFailure("render " + (dir / "absent.vdb").string() + " -o " + png.string(), "no such file", png);
  expectCleanFailure("slice " + bag.string() + " --index 999 -o " + png.string(), "outside 0..255", png);
  expectCleanFailure("slice " + bag.string() + " --point 1 2 3 --normal 0 0 0 -o " + png.string(),
                     "must not be the zero vector", png);
  expectCleanFailure("slice " + bag.string() + " --window -5 -o " + png.string(), "window -5.000000: the window must be positive", png);
}

TEST(Cli, RenderWithTheLensAndRefuseBadLensParameters) {
  TempDir dir;
  const auto chest = dir / "chest.vdb";
  std::string out;
  ASSERT_EQ(runVoxlens("synth chest --size 256 -o " + chest.string()), 0);
  ASSERT_EQ(runVoxlens("info " + chest.string(), &out), 0);
  EXPECT_NE(out.find("7=tumour"), std::string::npos) << out;
  const auto png = dir / "lens.png";
  const std::string render = "render " + chest.string() + " --size 160x90 --tf ct:soft-tissue --azimuth 0 --elevation 0 -o " + png.string();
  ASSERT_EQ(runVoxlens(render + " --lens 67 39 --radius 15 --auto --anim-frame 0.4", &out), 0);
  EXPECT_NE(out.find("lens: centre 67 39, radius 15 px, alpha 0, beta "), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(png));
  fs::remove(png);
  ASSERT_EQ(runVoxlens(render + " --lens 67 39 --tmin 900 --beta 2 --alpha 0.2 --lens-axis 10 5 --lens-light 30 0 "
                                "--local-light off --local-opacity on"), 0);
  fs::remove(png);

  expectCleanFailure(render + " --lens 67 39 --tmin 900 --radius 0", "--radius must be in (0, 16384] pixels", png);
  expectCleanFailure(render + " --lens 67 39 --tmin 900 --alpha 2", "--alpha (gathering) must be in [0, 1]", png);
  expectCleanFailure(render + " --lens 67 39 --tmin 900 --beta -1", "--beta (scattering) must be 0 or more", png);
  expectCleanFailure(render + " --lens 200 39 --tmin 900", "centre (200, 39) is off the 160x90 image", png);
  expectCleanFailure(render + " --lens 67 39", "--lens needs --tmin (or --auto", png);
  expectCleanFailure(render + " --auto", "lens options need --lens FX FY", png);
  expectCleanFailure(render + " --lens 2 2 --auto", "meets nothing visible", png);
  // A lens given as numbers, as the viewer chose it: gap, pulse, the fan's rotation and the blend.
  ASSERT_EQ(runVoxlens(render + " --lens 67 39 --tmin 900 --lens-gap 70 40 --lens-pulse 40 20 --lens-rotation 0 0.1 0 0.995 --lens-blend 8"), 0);
  fs::remove(png);
  expectCleanFailure(render + " --lens 67 39 --tmin 900 --lens-gap 170 40", "gap (170, 40) is off the 160x90 image", png);
  expectCleanFailure(render + " --lens 67 39 --tmin 900 --lens-pulse 40 0", "sigma over 0", png);
  expectCleanFailure(render + " --lens 67 39 --tmin 900 --lens-blend 0.5", "--lens-blend (the border blend's power) must be in [1, 64]", png);
  expectCleanFailure(render + " --lens 67 39 --tmin 900 --lens-rotation 0 0 0 0", "--lens-rotation", png);
  // Numbers autoLens would choose are not taken beside --auto (CLI11's usage error).
  std::string err;
  EXPECT_NE(runVoxlens(render + " --lens 67 39 --auto --lens-gap 70 40", &out, &err), 0);
  EXPECT_NE(err.find("--auto excludes --lens-gap"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(png));
}

TEST(Cli, MeshWritesASurfaceAndRefusesBadInput) {
  TempDir dir;
  const auto bag = dir / "bag.vdb";
  ASSERT_EQ(runVoxlens("synth baggage --size 256 -o " + bag.string()), 0);
  std::string out;
  ASSERT_EQ(runVoxlens("mesh " + bag.string() + " --iso 2000 -o " + (dir / "metal.stl").string(), &out), 0);
  EXPECT_NE(out.find("triangles  "), std::string::npos) << out;
  EXPECT_NE(out.find("closed"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(dir / "metal.stl"));
  ASSERT_EQ(runVoxlens("render " + bag.string() + " --size 64x48 --surface 2000 -o " + (dir / "s.png").string()), 0);
  EXPECT_TRUE(fs::exists(dir / "s.png"));
  // The CT head's skull is cut by the first and last slices: open there, unless --close caps it.
  const auto head = dir / "head.vdb";
  ASSERT_EQ(runVoxlens("ingest -q " + test::sharedData("dicom/ct_head_64x64x93").string() + " -o " + head.string()), 0);
  ASSERT_EQ(runVoxlens("mesh " + head.string() + " --iso 1500 -o " + (dir / "open.ply").string(), &out), 0);
  EXPECT_NE(out.find("volume     open surface ("), std::string::npos) << out;
  ASSERT_EQ(runVoxlens("mesh " + head.string() + " --iso 1500 --close -o " + (dir / "closed.ply").string(), &out), 0);
  EXPECT_NE(out.find("ml), closed"), std::string::npos) << out;

  const auto ply = dir / "m.ply";
  expectCleanFailure("mesh " + bag.string() + " --iso 5000 -o " + ply.string(),
                     "empty mesh: no surface at iso-value 5000 (values span", ply);
  expectCleanFailure("mesh " + bag.string() + " --iso -2000 -o " + ply.string(), "is not above the background", ply);
  expectCleanFailure("mesh " + bag.string() + " --iso 2000 -o " + (dir / "m.dae").string(), "unknown mesh format",
                     dir / "m.dae");
  expectCleanFailure("mesh " + bag.string() + " --iso 2000 -o " + (dir / "no" / "m.ply").string(), "does not exist",
                     ply);
  expectCleanFailure("mesh " + bag.string() + " --iso 2000 --mask " + (dir / "absent.vdb").string() + " -o " +
                         ply.string(),
                     "absent.vdb: no such file", ply);
  expectCleanFailure("mesh " + bag.string() + " --iso 2000 -o " + bag.string(), "never writes over its input", ply);
}

TEST(Cli, SelectEraseIsolateBrushAndBestView) {
  TempDir dir;
  const auto bag = dir / "bag.vdb";
  ASSERT_EQ(runVoxlens("synth baggage --size 256 -o " + bag.string()), 0);
  // The engine block fills pixel (250, 190) of the front view with only metal shown.
  const std::string view = " --preset 3 --azimuth 0 --elevation 0 --size 640x360";
  const auto sel = dir / "engine.vdb";
  std::string out;
  ASSERT_EQ(runVoxlens("select " + bag.string() + view + " --pixel 250 190 -o " + sel.string(), &out), 0);
  EXPECT_NE(out.find("voxels     "), std::string::npos) << out;
  EXPECT_NE(out.find("values     min"), std::string::npos) << out;
  EXPECT_NE(out.find("centroid   [138."), std::string::npos) << "the engine block is centred at x = 140 mm\n" << out;
  ASSERT_EQ(runVoxlens("info " + sel.string(), &out), 0);
  EXPECT_NE(out.find("density [Tree_float_5_4_3], mask [Tree_mask_5_4_3]"), std::string::npos) << out;
  ASSERT_EQ(runVoxlens("select " + bag.string() + view + " --pixel 250 190 --json -o " + (dir / "e2.vdb").string(), &out), 0);
  EXPECT_NE(out.find("\"volume_ml\""), std::string::npos) << out;
  EXPECT_NE(out.find("\"pick\""), std::string::npos) << out;
  // The same selection as a NIfTI label map: one byte per voxel of the 256^3 bag after the
  // 352-byte header, as many 1s as the selection has voxels.
  const long long voxels = std::stoll(out.substr(out.find("\"voxels\": ") + 10));
  ASSERT_EQ(runVoxlens("select " + bag.string() + view + " --pixel 250 190 -o " + (dir / "engine.nii").string()), 0);
  const auto labels = test::readBytes(dir / "engine.nii");
  ASSERT_EQ(labels.size(), 352u + 256u * 256u * 256u);
  EXPECT_EQ(std::count(labels.begin() + 352, labels.end(), 1), voxels);

  const auto png = dir / "v.png";
  ASSERT_EQ(runVoxlens("render " + bag.string() + view + " --hide " + sel.string() + " -o " + png.string()), 0);
  ASSERT_EQ(runVoxlens("render " + bag.string() + view + " --only " + sel.string() + " -o " + png.string()), 0);
  ASSERT_EQ(runVoxlens("render " + bag.string() + " --size 160x90 --best-view " + sel.string() + " -o " + png.string(), &out), 0);
  EXPECT_NE(out.find("best view: from direction"), std::string::npos) << out;
  const auto stroke = dir / "stroke.json";
  std::ofstream(stroke) << R"({"mode": "range", "range": [2000, 3000], "radius": 20, "dabs": [[250, 190], [260, 190]]})";
  ASSERT_EQ(runVoxlens("render " + bag.string() + view + " --brush " + stroke.string() + " -o " + png.string(), &out), 0);
  EXPECT_NE(out.find("stroke.json: removed "), std::string::npos) << out;
  fs::remove(png);

  const auto none = dir / "none.vdb";
  expectCleanFailure("select " + bag.string() + view + " --pixel 5 5 -o " + none.string(), "the ray meets nothing visible", none);
  expectCleanFailure("select " + bag.string() + view + " --pixel 900 5 -o " + none.string(), "outside the 640x360 view", none);
  expectCleanFailure("select " + bag.string() + view + " --pixel 250 190 --separate -1 -o " + none.string(), "--separate must be 0 or more", none);
  expectCleanFailure("select " + bag.string() + view + " --pixel 250 190 -o " + bag.string(), "never writes over its input", none);
  expectCleanFailure("select " + bag.string() + view + " --pixel 250 190 --hide " + (dir / "absent.vdb").string() + " -o " + none.string(),
                     "absent.vdb: no such file", none);
  std::ofstream(dir / "bad.json") << R"({"mode": "range", "dabs": [[1, 2]]})";
  expectCleanFailure("render " + bag.string() + view + " --brush " + (dir / "bad.json").string() + " -o " + png.string(),
                     "bad.json: a range brush needs", png);
  expectCleanFailure("render " + bag.string() + view + " --only " + sel.string() + " --brush " + stroke.string() + " -o " + png.string(),
                     "cannot be combined with --only", png);
}

TEST(Cli, PatientScansOpenAnteriorAndTakeNamedViews) {
  TempDir dir;
  const auto head = dir / "head.vdb";
  ASSERT_EQ(runVoxlens("ingest " + test::sharedData("dicom/ct_head_64x64x93").string() + " -q -o " + head.string()), 0);
  const std::string render = "render " + head.string() + " --tf ct:bone --size 96x96";
  ASSERT_EQ(runVoxlens(render + " -o " + (dir / "default.png").string()), 0);
  ASSERT_EQ(runVoxlens(render + " --view anterior -o " + (dir / "anterior.png").string()), 0);
  ASSERT_EQ(runVoxlens(render + " --view left -o " + (dir / "left.png").string()), 0);
  EXPECT_EQ(test::readBytes(dir / "default.png"), test::readBytes(dir / "anterior.png")) << "a patient scan opens anterior";
  EXPECT_NE(test::readBytes(dir / "left.png"), test::readBytes(dir / "anterior.png"));
  expectCleanFailure(render + " --view front -o " + (dir / "x.png").string(), "--view front: use anterior, posterior", dir / "x.png");
  ASSERT_EQ(runVoxlens("synth baggage --size 128 -o " + (dir / "bag.vdb").string()), 0);
  expectCleanFailure("render " + (dir / "bag.vdb").string() + " --view anterior -o " + (dir / "x.png").string(),
                     "the volume states no patient frame", dir / "x.png");
}

TEST(Cli, WithoutATransferFunctionEachModalityOpensAsInTheViewer) {
  TempDir dir;
  const auto phantom = dir / "phantom.vdb", head = dir / "head.vdb", bag = dir / "bag.vdb", flow = dir / "flow.vdb";
  ASSERT_EQ(runVoxlens("ingest -q " + test::sharedData("dicom/ct_philips_phantom_s2010").string() + " -o " + phantom.string()), 0);
  ASSERT_EQ(runVoxlens("ingest -q " + test::sharedData("dicom/ct_head_64x64x93").string() + " -o " + head.string()), 0);
  ASSERT_EQ(runVoxlens("synth baggage --size 128 -o " + bag.string()), 0);
  ASSERT_EQ(runVoxlens("synth flow --size 128 -o " + flow.string()), 0);
  const auto same = [&](const fs::path& volume, const std::string& plain, const std::string& named) {
    const auto a = dir / "a.png", b = dir / "b.png";
    EXPECT_EQ(runVoxlens("render " + volume.string() + " --size 64x48 " + plain + " -o " + a.string()), 0);
    EXPECT_EQ(runVoxlens("render " + volume.string() + " --size 64x48 " + named + " -o " + b.string()), 0);
    EXPECT_TRUE(test::readBytes(a) == test::readBytes(b)) << volume.filename() << ": '" << plain << "' is not '" << named << "'";
  };
  same(phantom, "", "--tf ct:soft-tissue");  // CT in HU opens on soft tissue, as the viewer does
  same(phantom, "--preset 0", "--tf ct:bone");
  same(head, "", "--tf density");  // this head's values are raw, not HU: a density
  same(bag, "", "--tf baggage --preset 2");
  same(bag, "--preset 3.5", "--tf baggage --preset 3.5");
  same(flow, "", "--tf density");  // a density over its whole range
  std::string err;
  EXPECT_EQ(runVoxlens("render " + bag.string() + " --tf sepia -o " + (dir / "x.png").string(), nullptr, &err), 1);
  EXPECT_NE(err.find("--tf sepia: unknown (auto, baggage"), std::string::npos) << err;
}

TEST(Cli, RenderTurntableWritesAFullTurnIntoAFolder) {
  TempDir dir;
  ASSERT_EQ(runVoxlens("synth baggage --size 128 -o " + (dir / "bag.vdb").string()), 0);
  const std::string render = "render " + (dir / "bag.vdb").string() + " --size 64x48 --preset 3";
  std::string out;
  ASSERT_EQ(runVoxlens(render + " --turntable 4 -o " + (dir / "turn").string(), &out), 0) << out;
  EXPECT_NE(out.find("4 frames of a full turn"), std::string::npos) << out;
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir / "turn")) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"frame-000.png", "frame-001.png", "frame-002.png", "frame-003.png"}));
  // Frame k is the view from 90k degrees further round (the default view is from azimuth 30).
  for (int k = 0; k < 4; ++k) {
    const fs::path single = dir / ("az" + std::to_string(k) + ".png");
    ASSERT_EQ(runVoxlens(render + " --azimuth " + std::to_string(30 + 90 * k) + " -o " + single.string()), 0);
    EXPECT_EQ(test::readBytes(dir / "turn" / ("frame-00" + std::to_string(k) + ".png")), test::readBytes(single)) << "frame " << k;
  }
  EXPECT_NE(test::readBytes(dir / "turn/frame-000.png"), test::readBytes(dir / "turn/frame-002.png"));
  // With a selection kept alone and an automatic lens, every frame is written.
  ASSERT_EQ(runVoxlens("render " + (dir / "bag.vdb").string() + " --size 64x48 --turntable 3 --lens 28 30 --radius 10 --auto --only " +
                           (dir / "bag.vdb").string() + " -o " + (dir / "lens").string(),
                       &out),
            0)
      << out;
  EXPECT_TRUE(fs::exists(dir / "lens/frame-002.png"));
  // A PNG name or a missing parent is refused in one line, and nothing is written.
  std::string err;
  EXPECT_EQ(runVoxlens(render + " --turntable 4 -o " + (dir / "t.png").string(), nullptr, &err), 1);
  EXPECT_NE(err.find("give -o FOLDER"), std::string::npos) << err;
  EXPECT_EQ(runVoxlens(render + " --turntable 4 -o " + (dir / "no/turn").string(), nullptr, &err), 1);
  EXPECT_NE(err.find("does not exist"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_FALSE(fs::exists(dir / "no"));
  EXPECT_NE(runVoxlens(render + " --turntable 0 -o " + (dir / "zero").string(), nullptr, &err), 0);
  EXPECT_FALSE(fs::exists(dir / "zero"));
}

TEST(Cli, CtrlCCancelsALongJobAndLeavesNoOutput) {
  // Tracing 40,000 streamlines takes many seconds (22 s here); SIGINT after three ends it cleanly.
  // One SIGINT, as Ctrl+C sends: without --foreground, timeout signals the process and then its
  // whole group, and a second SIGINT that lands after the first is the "end at once" one.
  TempDir dir;
  const fs::path out = dir / "flow.vdb", log = dir / "err.txt";
  const std::string cmd = "timeout --foreground --preserve-status -s INT 3 " + std::string(VOXLENS_BIN) + " ingest " +
                          test::sharedData("streamlines/office.binary.vtk").string() + " --kde --seeds 40000 --resolution 128 -o " +
                          out.string() + " 2>" + log.string();
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  const auto err = test::readBytes(log);
  const std::string text(err.begin(), err.end());
  EXPECT_NE(text.find("tracing: cancelled (Ctrl+C); nothing was written"), std::string::npos) << text;
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(dir.path())) EXPECT_EQ(entry.path(), log) << "left " << entry.path();
}

}  // namespace
}  // namespace voxlens
