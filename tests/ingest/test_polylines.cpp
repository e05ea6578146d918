// Polyline readers on the real files of ../shared/data (counts and bounds from MANIFEST.md,
// verified there with nibabel and VTK), trajectories and their projection, filters, and the
// one-line errors for malformed inputs.
#include "TestUtil.h"
#include "TrxWriter.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>

#include <vtkCellArray.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataWriter.h>

#include <zlib.h>

#include <cstring>

namespace voxlens {
namespace {

using openvdb::Vec3d;
using openvdb::Vec3f;
using test::errorOf;
using test::sharedData;
using test::TempDir;
namespace fs = std::filesystem;

void expectBounds(const PolylineSet& set, const Vec3d& lo, const Vec3d& hi, double tolerance) {
  const openvdb::BBoxd b = set.bounds();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(b.min()[a], lo[a], tolerance) << "min axis " << a;
    EXPECT_NEAR(b.max()[a], hi[a], tolerance) << "max axis " << a;
  }
}

// MANIFEST.md: 36763 streamlines, 237468 points, voxel order LAS, RAS bbox
// [-65.6, -105.5, -77.1] .. [64.7, 71.8, 75.1] (nibabel).
TEST(Polylines, GzippedTrackVisWholeBrainTractogram) {
  const PolylineSet set = readPolylines(sharedData("streamlines/stroke.trk.gz"));
  EXPECT_EQ(set.count(), 36763u);
  EXPECT_EQ(set.points.size(), 237468u);
  expectBounds(set, Vec3d(-65.6, -105.5, -77.1), Vec3d(64.7, 71.8, 75.1), 0.06);
}

TEST(Polylines, TrackVisAndMrtrixTracts) {
  const PolylineSet ifof = readTrackVis(sharedData("streamlines/tract.IFOF_R.trk"));
  EXPECT_EQ(ifof.count(), 14u);
  EXPECT_EQ(ifof.points.size(), 168u);
  expectBounds(ifof, Vec3d(15.3, -97.5, -17.5), Vec3d(41.8, 66.7, 48.4), 0.06);
  const PolylineSet slf = readTck(sharedData("streamlines/tract.SLF1_R.tck"));
  EXPECT_EQ(slf.count(), 13u);
  EXPECT_EQ(slf.points.size(), 156u);
  expectBounds(slf, Vec3d(2.3, -52.3, 34.9), Vec3d(18.2, 42.2, 76.0), 0.06);
  // dipy bundles: header dims 1 x 1 x 1, 50 streamlines of 20 points.
  const PolylineSet af = readPolylines(sharedData("streamlines/dipy_minimal_bundles_sub_1/AF_L.trk"));
  EXPECT_EQ(af.count(), 50u);
  EXPECT_EQ(af.points.size(), 1000u);
  expectBounds(af, Vec3d(-59.7, -34.0, -44.8), Vec3d(-22.7, 46.0, 24.7), 0.06);
}

TEST(Polylines, TrxInEachStoredTypeMatchesTheSameTracksAsTck) {
  // The MRtrix tract written as TRX: positions as float32 and as float64, offsets as uint64
  // (one per streamline) and as uint32 with NB_VERTICES after the last (older writers).
  TempDir dir;
  const PolylineSet tck = readTck(sharedData("streamlines/tract.SLF1_R.tck"));
  std::vector<float> singles;
  std::vector<double> doubles;
  for (const auto& p : tck.points)
    for (int a = 0; a < 3; ++a) singles.push_back(p[a]), doubles.push_back(double(p[a]));
  std::vector<std::uint64_t> offsets(tck.starts.begin(), tck.starts.end() - 1);
  std::vector<std::uint32_t> ended(tck.starts.begin(), tck.starts.end());
  const std::string header = test::trxHeader(tck.points.size(), tck.count());
  test::writeZip(dir / "f32.trx", {{"header.json", header}, {"positions.3.float32", test::bytesOf(singles)}, {"offsets.uint64", test::bytesOf(offsets)}});
  test::writeZip(dir / "f64.trx", {{"header.json", header}, {"positions.3.float64", test::bytesOf(doubles)}, {"offsets.uint32", test::bytesOf(ended)}});
  for (const char* name : {"f32.trx", "f64.trx"}) {
    const PolylineSet trx = readPolylines(dir / name);
    ASSERT_EQ(trx.count(), tck.count()) << name;
    EXPECT_EQ(trx.starts, tck.starts) << name;
    EXPECT_NEAR(trx.totalLength(), tck.totalLength(), 1e-4 * tck.totalLength()) << name;
    EXPECT_EQ(trx.attributes.at("frame"), "RAS+ mm (TRX)");
    EXPECT_NE(trx.attributes.at("trx_reference").find("DIMENSIONS [100,120,90]"), std::string::npos);
  }
}

TEST(Polylines, TrxHalfFloatsDecodeExactly) {
  // float16 bit patterns and their values: 1, -2, 65504 (the largest), 2^-24 (the smallest
  // subnormal), 0.5 + 2^-11 (a mantissa bit below one), 1/3 rounded (0x3555), 0, -0.
  TempDir dir;
  const std::vector<std::uint16_t> halves = {0x3C00, 0xC000, 0x7BFF, 0x0001, 0x3801, 0x3555, 0x0000, 0x8000, 0x3C00};
  const std::vector<float> values = {1.0f, -2.0f, 65504.0f, std::ldexp(1.0f, -24), 0.5f + std::ldexp(1.0f, -11),
                                     0.333251953125f, 0.0f, -0.0f, 1.0f};
  test::writeZip(dir / "half.trx", {{"header.json", test::trxHeader(3, 2)}, {"positions.3.float16", test::bytesOf(halves)},
                                    {"offsets.uint32", test::bytesOf(std::vector<std::uint32_t>{0, 1})}});
  const PolylineSet trx = readTrx(dir / "half.trx");
  ASSERT_EQ(trx.points.size(), 3u);
  for (size_t i = 0; i < values.size(); ++i) EXPECT_EQ(trx.points[i / 3][int(i % 3)], values[i]) << "half " << i;
  EXPECT_EQ(trx.size(0), 1u);
  EXPECT_EQ(trx.size(1), 2u);
}

TEST(Polylines, DamagedTrxIsRefusedWithTheFileNamed) {
  TempDir dir;
  const std::string positions = test::bytesOf(std::vector<float>{0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0});
  const std::string offsets = test::bytesOf(std::vector<std::uint32_t>{0, 2});
  const auto refused = [&](const std::vector<std::pair<std::string, std::string>>& members) {
    test::writeZip(dir / "bad.trx", members);
    return errorOf([&] { readTrx(dir / "bad.trx"); });
  };
  const std::string prefix = (dir / "bad.trx").string() + ": ";
  EXPECT_EQ(refused({{"positions.3.float32", positions}, {"offsets.uint32", offsets}}), prefix + "TRX has no header.json");
  EXPECT_EQ(refused({{"header.json", test::trxHeader(5, 2)}, {"positions.3.float32", positions}, {"offsets.uint32", offsets}}),
            prefix + "TRX member positions.3.float32 holds 48 bytes where the header's counts need 60");
  EXPECT_EQ(refused({{"header.json", test::trxHeader(4, 2)}, {"positions.3.int8", positions}, {"offsets.uint32", offsets}}),
            prefix + "TRX positions of type 'int8' (float16, float32 or float64 expected)");
  EXPECT_EQ(refused({{"header.json", test::trxHeader(4, 2)}, {"positions.3.float32", positions},
                     {"offsets.uint32", test::bytesOf(std::vector<std::uint32_t>{0, 9})}}),
            prefix + "TRX offset 1 (9) is out of order or past the 4 vertices");
  EXPECT_EQ(refused({{"header.json", "{\"NB_VERTICES\": 4}"}, {"positions.3.float32", positions}, {"offsets.uint32", offsets}}).rfind(
                prefix + "TRX header.json is not valid: ", 0),
            0u);
  EXPECT_EQ(refused({{"header.json", R"({"NB_VERTICES": 4, "NB_STREAMLINES": 2})"}, {"positions.3.float32", positions}, {"offsets.uint32", offsets}}),
            prefix + "TRX header.json needs VOXEL_TO_RASMM (4x4 finite numbers) and DIMENSIONS (3 numbers)");
  test::writeText(dir / "text.trx", "not a zip");
  EXPECT_EQ(errorOf([&] { readTrx(dir / "text.trx"); }).rfind((dir / "text.trx").string() + ": not a readable TRX zip (", 0), 0u);
}

/// A PLOT3D pair written from the format's layout: one 3D grid, float32, each block a Fortran
/// record (4-byte lengths around it) or plain C binary. The grid spans [-1, 1]^2 x [0, 0.5]; the
/// solution turns about z: velocity (-y, x, 0), density 1 + z, momentum = density x velocity.
void writePlot3dRotation(const fs::path& grid, const fs::path& solution, bool fortranRecords) {
  const int nx = 21, ny = 21, nz = 6, n = nx * ny * nz;
  std::vector<float> xyz(3 * size_t(n)), q(5 * size_t(n));
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const size_t at = size_t(i + nx * (j + ny * k));
        const float x = -1.0f + 0.1f * float(i), y = -1.0f + 0.1f * float(j), z = 0.1f * float(k), density = 1.0f + z;
        xyz[at] = x, xyz[size_t(n) + at] = y, xyz[2 * size_t(n) + at] = z;
        const float values[5] = {density, -density * y, density * x, 0.0f, 2.5f};
        for (int c = 0; c < 5; ++c) q[size_t(c) * size_t(n) + at] = values[c];
      }
  const auto write = [&](const fs::path& path, const std::vector<std::string>& records) {
    std::string bytes;
    for (const auto& record : records) {
      const std::int32_t length = std::int32_t(record.size());
      const std::string mark(reinterpret_cast<const char*>(&length), 4);
      bytes += fortranRecords ? mark + record + mark : record;
    }
    test::writeText(path, bytes);
  };
  const std::string dims = test::bytesOf(std::vector<std::int32_t>{nx, ny, nz});
  write(grid, {dims, test::bytesOf(xyz)});
  write(solution, {dims, test::bytesOf(std::vector<float>{0.5f, 0.0f, 1e6f, 0.0f}), test::bytesOf(q)});
}

TEST(Polylines, Plot3dSolutionIsTracedAlongItsVelocity) {
  TempDir dir;
  for (const bool fortran : {true, false}) {
    const fs::path grid = dir / (fortran ? "rot.xyz" : "rot.bin"), solution = dir / (fortran ? "rot.q" : "rotq.bin");
    writePlot3dRotation(grid, solution, fortran);
    ASSERT_TRUE(isPlot3dGrid(grid)) << grid;
    EXPECT_FALSE(isPlot3dGrid(solution)) << solution;
    StreamlineSeeding seeding;
    seeding.seeds = 60;
    const PolylineSet set = readPlot3dFlow(grid, solution, seeding);
    ASSERT_GT(set.count(), 30u) << grid;
    EXPECT_NE(set.attributes.at("plot3d").find("grid 21x21x6"), std::string::npos);
    // Streamlines of a rotation are circles about z: every point keeps its line's radius and height.
    for (size_t i = 0; i < set.count(); ++i) {
      const Vec3f* p = set.begin(i);
      const float radius = std::hypot(p[0].x(), p[0].y());
      for (size_t s = 1; s < set.size(i); ++s) {
        ASSERT_NEAR(std::hypot(p[s].x(), p[s].y()), radius, 0.01f) << "streamline " << i << " point " << s;
        ASSERT_NEAR(p[s].z(), p[0].z(), 1e-4f) << "streamline " << i << " point " << s;
      }
    }
  }
  // The grid alone is named for what it is, not taken for raw data.
  for (const char* alone : {"rot.xyz", "rot.bin"}) {
    const std::string message = errorOf([&] { readScan({dir / alone}, {}); });
    EXPECT_NE(message.find(std::string(alone) + ": a PLOT3D grid (XYZ file) without its flow solution: give the Q file after it"),
              std::string::npos) << message;
  }
  test::writeText(dir / "short.q", "not a solution");
  const std::string bad = errorOf([&] { readPlot3dFlow(dir / "rot.xyz", dir / "short.q"); });
  EXPECT_EQ(bad.rfind((dir / "short.q").string() + " (the PLOT3D solution of " + (dir / "rot.xyz").string() + "): ", 0), 0u) << bad;
}

TEST(Polylines, VtkLegacyAndXmlPolydata) {
  const PolylineSet fat = readPolylines(sharedData("streamlines/tract.FAT_R.vtk"));
  EXPECT_EQ(fat.count(), 5u);
  EXPECT_EQ(fat.points.size(), 60u);
  expectBounds(fat, Vec3d(16.5191, -2.9113, 9.2624), Vec3d(61.1723, 35.5938, 71.785), 1e-3);

  // The same lines through VTK's XML writer and back.
  TempDir dir;
  vtkNew<vtkPoints> points;
  vtkNew<vtkCellArray> lines;
  for (std::size_t i = 0; i < fat.count(); ++i) {
    lines->InsertNextCell(vtkIdType(fat.size(i)));
    for (std::size_t s = 0; s < fat.size(i); ++s) {
      const Vec3f& p = fat.begin(i)[s];
      lines->InsertCellPoint(points->InsertNextPoint(p.x(), p.y(), p.z()));
    }
  }
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(points);
  poly->SetLines(lines);
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetFileName((dir / "fat.vtp").c_str());
  writer->SetInputData(poly);
  ASSERT_EQ(writer->Write(), 1);
  const PolylineSet back = readPolylines(dir / "fat.vtp");
  EXPECT_EQ(back.points, fat.points);
  EXPECT_EQ(back.starts, fat.starts);
}

TEST(Polylines, StreamlinesTracedInTheCarotidFlowField) {
  PolylineReadOptions options;
  options.seeding.seeds = 100;
  const PolylineSet set = readPolylines(sharedData("streamlines/carotid.vtk"), options);
  // Both directions from each seed: at most two lines per seed, inside the field's box
  // (DIMENSIONS 76 49 45, ORIGIN 100 80 1, SPACING 1) up to the last step, which may end just
  // past the boundary.
  EXPECT_GE(set.count(), 100u);
  EXPECT_LE(set.count(), 200u);
  EXPECT_GT(set.points.size(), 20 * set.count());
  const openvdb::BBoxd b = set.bounds();
  EXPECT_GE(b.min().x(), 100.0 - 0.1);
  EXPECT_LE(b.max().x(), 175.0 + 0.1);
  EXPECT_GE(b.min().z(), 1.0 - 0.1);
  EXPECT_LE(b.max().z(), 45.0 + 0.1);
  EXPECT_NE(set.attributes.at("streamlines").find("100 pseudo-random seeds"), std::string::npos);
  // Deterministic: the same seed gives the same lines.
  EXPECT_EQ(readPolylines(sharedData("streamlines/carotid.vtk"), options).points, set.points);
}

TEST(Polylines, StructuredGridFlowFieldIsTracedToo) {
  PolylineReadOptions options;
  options.seeding.seeds = 50;
  const PolylineSet set = readPolylines(sharedData("streamlines/office.binary.vtk"), options);
  EXPECT_GE(set.count(), 50u);
  const openvdb::BBoxd b = set.bounds();
  EXPECT_GE(b.min().x(), 0.0);
  EXPECT_LE(b.max().x(), 4.5 + 1e-3);
  EXPECT_LE(b.max().z(), 2.5 + 1e-3);
}

// MANIFEST.md: 16005 points of one aircraft, lat [51.7416485285, 53.3423937781],
// altitude [-59, 18025] ft.
TEST(Polylines, AFlowFieldWithAPointFlungAwayIsRefusedAtOnce) {
  // The office field with one point's y flipped to 9.67e23 (a damaged exponent; every value is
  // still finite) once made the seeding search for minutes. It is named in one line.
  TempDir dir;
  std::vector<char> bytes = test::readBytes(sharedData("streamlines/office.binary.vtk"));
  const std::string header(bytes.begin(), bytes.begin() + 400), points = "POINTS 8400 float\n";
  ASSERT_NE(header.find(points), std::string::npos);
  const size_t y100 = header.find(points) + points.size() + (100 * 3 + 1) * 4;  // big-endian floats
  const float flung = 9.67e23f;
  std::uint32_t bits;
  std::memcpy(&bits, &flung, 4);
  for (int b = 0; b < 4; ++b) bytes[y100 + size_t(b)] = char(bits >> (24 - 8 * b));
  test::writeBytes(dir / "office.vtk", bytes.data(), bytes.size());
  const std::string error = errorOf([&] { readPolylines(dir / "office.vtk"); });
  EXPECT_NE(error.find("point 100 at (4.25, 9.67e+23, 0.01) lies orders of magnitude away"), std::string::npos) << error;
  EXPECT_NE(error.find("1 such point"), std::string::npos) << error;
  EXPECT_EQ(error.find('\n'), std::string::npos) << error;
}

TEST(Polylines, TracingOverBudgetIsRefusedAndItsProgressCanStopIt) {
  PolylineReadOptions options;
  options.seeding.seeds = 1'000'000;
  const std::string error = errorOf([&] { readPolylines(sharedData("streamlines/office.binary.vtk"), options); });
  EXPECT_NE(error.find("tracing would take up to 8e+09 steps (1000000 seeds x 2 directions x 4000 steps)"), std::string::npos) << error;
  EXPECT_NE(error.find("; lower --seeds"), std::string::npos) << error;
  options.seeding.seeds = 2000;
  std::vector<double> heard;
  options.seeding.progress = [&](double f) {
    heard.push_back(f);
    if (f > 0.0) throw Error("stopped at " + std::to_string(heard.size()));
  };
  EXPECT_EQ(errorOf([&] { readPolylines(sharedData("streamlines/office.binary.vtk"), options); }).rfind("stopped at", 0), 0u);
  ASSERT_GE(heard.size(), 2u);
  EXPECT_EQ(heard.front(), 0.0);
}

TEST(Polylines, PointsOrdersOfMagnitudeAwayFromTheirLineAreDropped) {
  // Unit steps along x; a spike out and back in the first line, a far end on the second.
  PolylineSet set;
  set.source = "lines";
  std::vector<Vec3f> spiked, farEnd, clean;
  for (int k = 0; k < 10; ++k) spiked.emplace_back(float(k), 0.0f, 0.0f);
  spiked[4] = Vec3f(4.0f, 1e7f, 0.0f);
  for (int k = 0; k < 6; ++k) farEnd.emplace_back(float(k), 5.0f, 0.0f);
  farEnd.back() = Vec3f(-3e6f, 5.0f, 0.0f);
  for (int k = 0; k < 5; ++k) clean.emplace_back(float(k), 9.0f, float(k));
  set.add(spiked);
  set.add(farEnd);
  set.add(clean);
  set.add({Vec3f(0.0f), Vec3f(0.0f, 0.0f, 5e6f)});  // one segment, all of it far: dropped whole
  const PolylineSet kept = withoutOutlierPoints(set);
  ASSERT_EQ(kept.count(), 3u);
  EXPECT_EQ(kept.size(0), 9u);
  EXPECT_EQ(kept.size(1), 5u);
  EXPECT_EQ(kept.size(2), 5u);
  EXPECT_EQ(kept.attributes.at("dropped_outlier_points"), "4");
  EXPECT_LT(kept.bounds().extents().length(), 20.0);
  // A clean set comes back as it was, with nothing counted.
  PolylineSet plain;
  plain.add(clean);
  EXPECT_EQ(withoutOutlierPoints(plain).points, plain.points);
  EXPECT_EQ(withoutOutlierPoints(plain).attributes.count("dropped_outlier_points"), 0u);
}

TEST(Polylines, AdsbRecordsAreProjectedAboutTheirCentre) {
  const PolylineSet set = readPolylines(sharedData("trajectories/belevingsvlucht.json.gz"));
  EXPECT_EQ(set.points.size(), 16005u);
  EXPECT_EQ(set.count(), 1u);
  EXPECT_EQ(set.lengthUnit, "m");
  const openvdb::BBoxd b = set.bounds();
  // North-south extent along the central meridian: the arc length of the latitude span.
  const double arc = (53.3423937781 - 51.7416485285) * M_PI / 180.0 * 6371008.8;
  EXPECT_NEAR(b.extents().y(), arc, 0.01 * arc);
  EXPECT_NEAR(b.max().z(), 18025.0 * 0.3048 * 10.0, 1.0);
  EXPECT_NEAR(b.min().z(), -59.0 * 0.3048 * 10.0, 1.0);
  EXPECT_NE(set.attributes.at("projection").find("azimuthal equidistant"), std::string::npos);
}

TEST(Polylines, ReadsbTraceDropsGroundReports) {
  // MANIFEST.md: 2500 rows, 394 with altitude "ground".
  const PolylineSet set = readPolylines(sharedData("trajectories/trace_full_ac671b.json"));
  EXPECT_EQ(set.points.size(), 2500u - 394u);
  EXPECT_NE(set.attributes.at("dropped").find("394 on the ground"), std::string::npos);
  EXPECT_GT(set.count(), 1u);  // several legs, split at the gaps on the ground
}

TEST(Polylines, ManyAircraftAreSplitIntoFlights) {
  // MANIFEST.md: 17132 reports of 10 aircraft with an onground column.
  const PolylineSet set = readPolylines(sharedData("trajectories/zurich_airport.json.gz"));
  EXPECT_GE(set.count(), 10u);
  EXPECT_NE(set.attributes.at("flights").find("of 10 aircraft from 17132 reports"), std::string::npos);
  EXPECT_LT(set.points.size(), 17132u);
}

TEST(Polylines, AzimuthalEquidistantKeepsDistancesFromTheCentre) {
  const double metresPerDegree = M_PI / 180.0 * 6371008.8;
  const openvdb::Vec2d north = azimuthalEquidistant(46.0, 7.0, 45.0, 7.0);
  EXPECT_NEAR(north.x(), 0.0, 1e-6);
  EXPECT_NEAR(north.y(), metresPerDegree, 1e-3);
  // Along any direction the distance is the great-circle distance (haversine).
  const double lat = 47.3, lon = 9.1, lat0 = 45.0, lon0 = 7.0, r = M_PI / 180.0;
  const double h = std::pow(std::sin((lat - lat0) * r / 2), 2) + std::cos(lat * r) * std::cos(lat0 * r) * std::pow(std::sin((lon - lon0) * r / 2), 2);
  const double great = 2.0 * 6371008.8 * std::asin(std::sqrt(h));
  EXPECT_NEAR(azimuthalEquidistant(lat, lon, lat0, lon0).length(), great, 1e-3);
  EXPECT_GT(azimuthalEquidistant(45.0, 8.0, 45.0, 7.0).x(), 0.0);  // east is +x
}

const char* kCsv =
    "time,hex,lat,lon,alt_ft,callsign\n"
    "2020-01-01 10:00:00,aaa,45.0,7.0,30000,A1\n"
    "2020-01-01T10:00:10Z,aaa,45.01,7.0,30100,A1\n"
    "2020-01-01 10:00:20+00:00,aaa,45.02,7.0,,A1\n"          // no altitude: dropped
    "2020-01-01 10:00:30,aaa,95.0,7.0,30200,A1\n"            // impossible latitude: dropped
    "2020-01-01 10:00:40,aaa,45.03,7.0,30300,A1\n"
    "2020-01-01 11:00:00,aaa,45.5,7.5,31000,A1\n"            // an hour later: a new flight
    "2020-01-01 11:00:10,aaa,45.51,7.5,31000,A1\n"
    "2020-01-01 10:00:00,bbb,44.0,6.0,20000,B2\n"
    "2020-01-01 10:00:05,bbb,44.0,6.01,20000,B2\n";

TrajectoryOptions csvFields() {
  TrajectoryOptions o;
  o.timestamp = "time";
  o.id = "hex";
  o.latitude = "lat";
  o.longitude = "lon";
  o.altitude = "alt_ft";
  return o;
}

TEST(Polylines, CsvWithNamedFieldsGapsAndTimeWindow) {
  TempDir dir;
  test::writeText(dir / "flights.csv", kCsv);
  const PolylineSet set = readTrajectories(dir / "flights.csv", csvFields());
  EXPECT_EQ(set.count(), 3u);  // aaa twice (the hour's gap), bbb once
  EXPECT_EQ(set.points.size(), 7u);
  EXPECT_NE(set.attributes.at("dropped").find("1 without a valid position"), std::string::npos);
  EXPECT_NE(set.attributes.at("dropped").find("1 without a possible altitude"), std::string::npos);

  TrajectoryOptions window = csvFields();
  window.timeWindow = std::make_pair(parseTime("2020-01-01T09:59:00Z"), parseTime("2020-01-01 10:30:00"));
  const PolylineSet early = readTrajectories(dir / "flights.csv", window);
  EXPECT_EQ(early.count(), 2u);
  EXPECT_EQ(early.points.size(), 5u);

  // The same reports gzip-compressed.
  gzFile gz = gzopen((dir / "flights.csv.gz").c_str(), "wb");
  gzwrite(gz, kCsv, unsigned(std::strlen(kCsv)));
  gzclose(gz);
  PolylineReadOptions options;
  options.trajectories = csvFields();
  EXPECT_EQ(readPolylines(dir / "flights.csv.gz", options).points, set.points);
}

TEST(Polylines, JsonColumnsEqualJsonRecords) {
  TempDir dir;
  test::writeText(dir / "records.json",
                  R"([{"timestamp":1000,"icao24":"a","latitude":45.0,"longitude":7.0,"altitude":1000},
                      {"timestamp":1010,"icao24":"a","latitude":45.1,"longitude":7.1,"altitude":null},
                      {"timestamp":1020,"icao24":"a","latitude":45.2,"longitude":7.2,"altitude":1200}])");
  test::writeText(dir / "columns.json",
                  R"({"timestamp":{"0":1000,"1":1010,"2":1020},"icao24":{"0":"a","1":"a","2":"a"},
                      "latitude":{"0":45.0,"1":45.1,"2":45.2},"longitude":{"0":7.0,"1":7.1,"2":7.2},
                      "altitude":{"0":1000,"1":null,"2":1200}})");
  test::writeText(dir / "lists.json",
                  R"({"timestamp":[1000,1010,1020],"icao24":["a","a","a"],"latitude":[45.0,45.1,45.2],
                      "longitude":[7.0,7.1,7.2],"altitude":[1000,null,1200]})");
  const PolylineSet records = readPolylines(dir / "records.json");
  EXPECT_EQ(records.points.size(), 2u);
  EXPECT_EQ(readPolylines(dir / "columns.json").points, records.points);
  EXPECT_EQ(readPolylines(dir / "lists.json").points, records.points);
}

TEST(Polylines, FilterByLengthAndBounds) {
  PolylineSet set;
  set.add({Vec3f(0, 0, 0), Vec3f(1, 0, 0)});
  set.add({Vec3f(0, 0, 0), Vec3f(5, 0, 0)});
  set.add({Vec3f(0, 0, 0), Vec3f(0, 30, 0)});
  PolylineFilter filter;
  filter.minLength = 2.0;
  EXPECT_EQ(filterPolylines(set, filter).count(), 2u);
  filter.bounds = openvdb::BBoxd(Vec3d(-1), Vec3d(10));
  const PolylineSet kept = filterPolylines(set, filter);
  ASSERT_EQ(kept.count(), 1u);
  EXPECT_DOUBLE_EQ(kept.length(0), 5.0);
  EXPECT_EQ(kept.attributes.at("dropped_outside_bounds"), "1");
}

/// A minimal TrackVis header for n_count tracks, then raw track bytes.
std::string trackVisHeader(std::int32_t count) {
  std::string h(1000, '\0');
  std::memcpy(h.data(), "TRACK", 5);
  const std::int16_t dims[3] = {10, 10, 10};
  const float voxel[3] = {1, 1, 1};
  std::memcpy(h.data() + 6, dims, 6);
  std::memcpy(h.data() + 12, voxel, 12);
  std::memcpy(h.data() + 948, "RAS", 3);
  const std::int32_t version = 2, size = 1000;
  std::memcpy(h.data() + 988, &count, 4);
  std::memcpy(h.data() + 992, &version, 4);
  std::memcpy(h.data() + 996, &size, 4);
  return h;
}

std::string track(const std::vector<float>& xyz) {
  std::string t(4 + 4 * xyz.size(), '\0');
  const std::int32_t n = std::int32_t(xyz.size() / 3);
  std::memcpy(t.data(), &n, 4);
  std::memcpy(t.data() + 4, xyz.data(), 4 * xyz.size());
  return t;
}

TEST(Polylines, ABinaryLegacyFileWithStrayBytesAfterBinaryIsCheckedAsBinary) {
  // Found by the fuzz label: VTK reads "BINARY" and two stray bytes as BINARY, and crashed on
  // its damaged cells, which the layout check skipped as not binary.
  const fs::path file = fs::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions/vtk-polylines-binary-with-stray-bytes-crashes-vtk.vtk";
  EXPECT_EQ(errorOf([&] { readVtkPolylines(file); }), file.string() + ": LINES cell 20 refers to a point beyond the 60 points");
}

TEST(Polylines, MalformedInputsGetOneLineErrors) {
  TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    test::writeText(dir / name, text);
    return dir / name;
  };
  auto expectError = [](const fs::path& path, const std::string& part, const PolylineReadOptions& options = {}) {
    const std::string message = errorOf([&] { readPolylines(path, options); });
    EXPECT_NE(message.find(path.string() + ": "), std::string::npos) << message;
    EXPECT_NE(message.find(part), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  };
  // Empty and missing files, unknown formats.
  expectError(write("empty.trk", ""), "is empty");
  expectError(dir / "missing.tck", "no such file");
  expectError(write("lines.obj", "v 0 0 0\n"), "not a polyline format");
  // TrackVis: bad magic, truncated track, NaN point, wrong declared count, header only.
  expectError(write("bad.trk", std::string(1000, 'x')), "not a TrackVis file");
  expectError(write("cut.trk", trackVisHeader(1) + track({0, 0, 0, 1, 1, 1}).substr(0, 20)), "truncated");
  expectError(write("nan.trk", trackVisHeader(1) + track({0, 0, 0, NAN, 1, 1})), "NaN");
  expectError(write("count.trk", trackVisHeader(3) + track({0, 0, 0, 1, 1, 1})), "header declares 3 tracks");
  expectError(write("none.trk", trackVisHeader(0)), "holds no tracks");
  // MRtrix: bad header, bad datatype, no end marker, NaN inside a point.
  expectError(write("bad.tck", "not mrtrix\n"), "not an MRtrix .tck file");
  expectError(write("type.tck", "mrtrix tracks\ndatatype: Int16LE\nfile: . 60\nEND\n"), "datatype 'Int16LE'");
  {
    std::string tck = "mrtrix tracks\ndatatype: Float32LE\nfile: . 64\ncount: 1\nEND\n";
    tck.resize(64, '\0');
    const float data[] = {0, 0, 0, 1, NAN, 1};
    tck.append(reinterpret_cast<const char*>(data), sizeof(data));
    expectError(write("nan.tck", tck), "NaN");
  }
  // VTK: not VTK, polydata without lines, a scalar image without vectors.
  expectError(write("text.vtk", "hello\n"), "not a VTK legacy file");
  expectError(write("points.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0 1 1 1\n"),
              "holds no lines");
  expectError(sharedData("volumes/ironProt.vtk"), "holds neither lines nor a vector field");
  // Trajectories: CSV and JSON without the named fields, invalid JSON, corrupt gzip.
  expectError(write("nofield.csv", "time,lat,lon\n1,2,3\n"), "CSV has no column 'timestamp'");
  expectError(write("nofield.json", R"([{"timestamp": 1, "latitude": 2}])"), "no JSON record has the field 'longitude'");
  expectError(write("broken.json", R"([{"timestamp": 1,)"), "not valid JSON");
  expectError(write("columns.json", R"({"timestamp": [1, 2]})"), "JSON has no column 'latitude'");
  expectError(write("ragged.csv", "timestamp,icao24,latitude,longitude,altitude\n1,a,2,3\n"), "CSV row 2 has 4 cells");
  expectError(write("allbad.csv", "timestamp,icao24,latitude,longitude,altitude\n1,a,200,3,1000\n2,a,1,3,1000\n"),
              "fewer than two usable positions");
  expectError(write("corrupt.json.gz", std::string("\x1f\x8b\x08\x00garbage-garbage", 19)), "gzip");
}

}  // namespace
}  // namespace voxlens
