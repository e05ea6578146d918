// The volume model: sparse build semantics, statistics, metadata and file round trips, bad files.
#include "TestUtil.h"

#include <voxlens/sparse/Volume.h>

#include <openvdb/io/File.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace voxlens {
namespace {

using test::TempDir;
using openvdb::Coord;

/// A dense test field with structure (a ball of rising values in a corner) and empty space.
struct Field {
  Coord dims{37, 21, 19};
  std::vector<float> values;
  Field() {
    values.resize(size_t(dims.x()) * dims.y() * dims.z());
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) {
          const double r = std::sqrt(double(i * i + j * j + k * k));
          values[index(i, j, k)] = r < 14.0 ? float(100.0 - 5.0 * r) : -10.0f + float((i + j + k) % 3);
        }
  }
  size_t index(int i, int j, int k) const { return size_t(i) + size_t(dims.x()) * (size_t(j) + size_t(dims.y()) * size_t(k)); }
  DenseSource source() const {
    return {dims, [this](int z0, int z1, float* out) {
              std::copy(values.begin() + std::ptrdiff_t(index(0, 0, z0)), values.begin() + std::ptrdiff_t(index(0, 0, z1)), out);
            }};
  }
};

TEST(SparseBuild, ActiveIffAboveThresholdAndStoredBlocksKeepOriginalValues) {
  const Field field;
  const float threshold = 20.0f, background = -10.0f;
  const auto grid = buildSparseGrid(field.source(), threshold, background);
  const auto acc = grid->getConstAccessor();
  size_t active = 0;
  for (int k = 0; k < field.dims.z(); ++k)
    for (int j = 0; j < field.dims.y(); ++j)
      for (int i = 0; i < field.dims.x(); ++i) {
        const Coord c(i, j, k);
        const float v = field.values[field.index(i, j, k)];
        EXPECT_EQ(acc.isValueOn(c), v > threshold) << c;
        active += v > threshold;
        // A block is stored iff one of its voxels is active; stored blocks hold every value.
        bool blockActive = false;
        const Coord origin(i & ~7, j & ~7, k & ~7);
        for (int dz = 0; dz < 8; ++dz)
          for (int dy = 0; dy < 8; ++dy)
            for (int dx = 0; dx < 8; ++dx) {
              const Coord b = origin + Coord(dx, dy, dz);
              if (b.x() < field.dims.x() && b.y() < field.dims.y() && b.z() < field.dims.z())
                blockActive |= field.values[field.index(b.x(), b.y(), b.z())] > threshold;
            }
        EXPECT_EQ(acc.getValue(c), blockActive ? v : background) << c;
      }
  EXPECT_EQ(grid->activeVoxelCount(), active);
  EXPECT_GT(active, 100u);
  EXPECT_LT(grid->tree().leafCount(), size_t(5 * 3 * 3));  // empty blocks are not stored
}

TEST(SparseBuild, UniformBlocksArePrunedToTiles) {
  const Coord dims(32, 32, 32);
  DenseSource source{dims, [](int z0, int z1, float* out) { std::fill(out, out + 32 * 32 * (z1 - z0), 7.0f); }};
  const auto grid = buildSparseGrid(source, 0.0f, 0.0f);
  EXPECT_EQ(grid->tree().leafCount(), 0u);
  EXPECT_GT(grid->tree().activeTileCount(), 0u);
  EXPECT_EQ(grid->activeVoxelCount(), 32u * 32u * 32u);
  EXPECT_EQ(grid->getConstAccessor().getValue(Coord(17, 3, 30)), 7.0f);
}

TEST(Statistics, MatchBruteForceAndDoNotDependOnThreadCount) {
  const Field field;
  ValueStatistics one, many;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = computeStatistics(field.source(), 16);
  }
  many = computeStatistics(field.source(), 16);
  const auto [lo, hi] = std::minmax_element(field.values.begin(), field.values.end());
  double sum = 0.0;
  for (float v : field.values) sum += v;
  EXPECT_EQ(many.min, *lo);
  EXPECT_EQ(many.max, *hi);
  EXPECT_NEAR(many.mean, sum / double(field.values.size()), 1e-9);
  EXPECT_EQ(many.histogram.total(), field.values.size());
  EXPECT_EQ(one.histogram.counts, many.histogram.counts);
  EXPECT_EQ(one.mean, many.mean);
  // The top bin holds the maximum.
  EXPECT_GE(many.histogram.counts.back(), 1u);
}

TEST(Statistics, DefaultThresholdSeparatesBackgroundPeakFromObject) {
  Histogram h;
  h.lo = 0.0;
  h.hi = 256.0;
  h.counts.assign(256, 0);
  for (int i = 0; i < 6; ++i) h.counts[size_t(i)] = 100000 >> i;  // noisy background peak
  for (int i = 120; i < 160; ++i) h.counts[size_t(i)] = 2000;      // the object
  const float t = defaultThreshold(h, "MR", "raw");
  EXPECT_GT(t, 5.0f);
  EXPECT_LT(t, 120.0f);
  EXPECT_EQ(defaultThreshold(h, "CT", "HU"), 0.0f);  // -900 HU clamped into this range
  h.lo = -1024;
  h.hi = 3000;
  EXPECT_EQ(defaultThreshold(h, "CT", "HU"), -900.0f);
}

TEST(Volume, RefusesNonFiniteValues) {
  const Coord dims(8, 8, 8);
  DenseSource source{dims, [](int z0, int z1, float* out) {
                       std::fill(out, out + 64 * (z1 - z0), 1.0f);
                       if (z0 == 0) out[5] = std::nanf("");
                     }};
  VolumeInfo info;
  info.source = "nan.raw";
  try {
    makeVolume(source, info);
    FAIL() << "NaN accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nan.raw: 1 voxels are NaN"), std::string::npos) << e.what();
  }
}

TEST(Volume, RefusesGeometryNoTransformCanHold) {
  const auto errorFor = [](const VolumeInfo& info) {
    try {
      makeTransform(info);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  VolumeInfo info;
  info.source = "scan.nii";
  // Each axis alone is a plausible size, but a 1e-18 cubic voxel is below OpenVDB's tolerance,
  // which would otherwise throw its own ArithmeticError from deep inside the map.
  info.spacing = openvdb::Vec3d(1e-6);
  EXPECT_EQ(errorFor(info), "scan.nii: voxel spacing 0.000001 x 0.000001 x 0.000001 is too small for OpenVDB to place "
                            "(ArithmeticError: Tried to initialize an affine transform from a nearly singular matrix)");
  info.spacing = openvdb::Vec3d(1e-4);  // 0.1 micrometre voxels still place
  EXPECT_EQ(errorFor(info), "accepted");
  info.origin = openvdb::Vec3d(0, std::numeric_limits<double>::infinity(), 0);
  EXPECT_EQ(errorFor(info), "scan.nii: its origin is not a finite position");
  info.origin = openvdb::Vec3d(0);
  info.spacing = openvdb::Vec3d(0, 1, 1);
  EXPECT_EQ(errorFor(info), "scan.nii: voxel spacing 0.000000 x 1.000000 x 1.000000 is not a positive size per voxel");
}

TEST(VolumeFile, RoundTripKeepsValuesAndFacts) {
  TempDir dir;
  const Field field;
  VolumeInfo info;
  info.spacing = openvdb::Vec3d(0.5, 0.75, 2.0);
  info.origin = openvdb::Vec3d(-10, 4, 100);
  info.orientation = openvdb::math::rotation<openvdb::Mat3d>(openvdb::Vec3d(0, 0, 1), 0.3);
  info.modality = "CT";
  info.frame = "LPS";
  info.units = "HU";
  info.source = "field";
  const float threshold = 20.0f;
  const Volume volume = makeVolume(field.source(), info, &threshold);
  const auto path = dir / "v.vdb";
  writeVolume(volume, path);
  for (const auto& entry : std::filesystem::directory_iterator(dir.path()))
    EXPECT_EQ(entry.path(), path) << "left a temporary file";

  const Volume back = readVolume(path);
  EXPECT_EQ(back.info.dims, field.dims);
  EXPECT_EQ(back.info.spacing, info.spacing);
  EXPECT_EQ(back.info.origin, info.origin);
  EXPECT_TRUE(back.info.orientation.eq(info.orientation));
  EXPECT_EQ(back.info.modality, "CT");
  EXPECT_EQ(back.info.frame, "LPS");
  EXPECT_EQ(back.info.units, "HU");
  EXPECT_EQ(back.info.threshold, 20.0f);
  EXPECT_EQ(back.info.valueMin, volume.info.valueMin);
  EXPECT_EQ(back.info.valueMax, volume.info.valueMax);
  EXPECT_EQ(back.info.histogram.counts, volume.info.histogram.counts);
  EXPECT_EQ(toDense(*back.grid, field.dims), toDense(*volume.grid, field.dims));
  // Index-to-world follows spacing, orientation and origin.
  const openvdb::Vec3d world = back.grid->indexToWorld(openvdb::Vec3d(2, 0, 0));
  EXPECT_TRUE(world.eq(info.origin + info.orientation * openvdb::Vec3d(1.0, 0, 0), 1e-9)) << world;
}

TEST(VolumeFile, WriteToMissingDirectoryFailsCleanly) {
  TempDir dir;
  const Field field;
  const Volume volume = makeVolume(field.source(), VolumeInfo{});
  const auto path = dir / "missing" / "v.vdb";
  try {
    writeVolume(volume, path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "missing"));
}

void expectReadError(const std::filesystem::path& path, const std::string& fragment) {
  try {
    readVolume(path);
    FAIL() << "read " << path;
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
  }
}

TEST(VolumeFile, BadFilesGiveOneLineErrorsNamingTheFile) {
  TempDir dir;
  expectReadError(dir / "none.vdb", "no such file");
  test::writeText(dir / "text.vdb", "this is not a vdb file at all");
  expectReadError(dir / "text.vdb", "not a readable OpenVDB file");
  // A real file cut short.
  const Field field;
  writeVolume(makeVolume(field.source(), VolumeInfo{}), dir / "whole.vdb");
  const auto bytes = test::readBytes(dir / "whole.vdb");
  test::writeBytes(dir / "cut.vdb", bytes.data(), bytes.size() / 2);
  expectReadError(dir / "cut.vdb", "not a readable OpenVDB file");
  // The framing OpenVDB trusts is walked first (sparse/src/VdbLayout.cpp), on a file of one
  // grid and one root-level tile.
  {
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->tree().addTile(3, openvdb::Coord(4096, 8192, 12288), 7.0f, true);
    openvdb::io::File((dir / "tile.vdb").string()).write({grid});
    const auto tile = test::readBytes(dir / "tile.vdb");
    const auto find = [&](const void* pattern, std::size_t size) {
      const auto* begin = static_cast<const char*>(pattern);
      const auto at = std::search(tile.begin(), tile.end(), begin, begin + size);
      if (at == tile.end()) ADD_FAILURE() << "the pattern is not in the file";
      return at == tile.end() ? 0 : std::size_t(at - tile.begin());
    };
    const auto damaged = [&](std::size_t at, std::int32_t value, const std::string& name) {
      auto bytes = tile;
      std::memcpy(bytes.data() + at, &value, sizeof value);
      test::writeBytes(dir / name, bytes.data(), bytes.size());
      return dir / name;
    };
    // The grid's name (first in its descriptor) damaged to claim 2 GB: OpenVDB zero-filled a
    // string that long for a 20 KB file (a fuzz finding).
    const std::size_t name = find("\x07\0\0\0density", 11);
    expectReadError(damaged(name, 0x78787878, "name.vdb"), "not a readable OpenVDB file (grid 1's name at byte " +
                                                               std::to_string(name) + " declares 2021161080 bytes; " +
                                                               std::to_string(tile.size() - name - 4) + " are left)");
    // The root's tile count (after its background) damaged into 2^31 - 1: its topology read
    // loops over the count whatever the stream holds (a fuzz finding ran over 10 minutes).
    const std::int32_t root[] = {0, 1, 0, 4096, 8192, 12288};  // background, 1 tile, 0 children, origin
    const std::size_t tiles = find(root, sizeof root) + 4;
    expectReadError(damaged(tiles, 0x7fffffff, "tiles.vdb"),
                    "grid 1's root at byte " + std::to_string(tiles) + " declares 2147483647 tiles and 0 children");
    EXPECT_EQ(readVolume(dir / "tile.vdb").grid->tree().activeTileCount(), 1u);  // the file as written reads
  }
  // The fuzz findings, each refused for what it damaged.
  const std::filesystem::path findings = std::filesystem::path(VOXLENS_SOURCE_DIR) / "tests/fuzz/regressions";
  expectReadError(findings / "vdb-raw-chunk-longer-than-its-node-overflows-openvdb.vdb",
                  "grid 1's node values at byte 11139 are 256 raw bytes where the node holds 0");
  expectReadError(findings / "vdb-root-tile-count-past-the-file-hung-openvdb.vdb",
                  "grid 2's root at byte 11535 declares 2231369728 tiles");
  expectReadError(findings / "vdb-damaged-topology-leaks-in-openvdb.vdb", "is 248, not one OpenVDB writes");
  // A delayed-load value shorter than its declared size, the rest of which OpenVDB skips: the
  // walk, which did not, passed a file whose next "string" OpenVDB read as 1 GB, twice.
  expectReadError(findings / "vdb-delayed-load-size-unskipped-allocates-2-gb.vdb",
                  "grid 1's metadata type at byte 510 declares 1072693248 bytes; 10846 are left");
  // A raw chunk's length of -2^63, whose negation the walk once overflowed (UBSan).
  expectReadError(findings / "vdb-raw-chunk-length-minus-2-to-the-63.vdb",
                  "grid 1's node values at byte 10802 are 9223372036854775808 raw bytes where the node holds 2");
  // A foreign file: Houdini's point data grid holds no float volume.
  expectReadError(test::sharedData("volumes/sphere_points.vdb"), "no float grid");
}

// The walk before OpenVDB reads (VdbLayout.cpp) must pass whatever OpenVDB itself writes: every
// value type it follows, every compression, half floats, tiles, inactive values of both signs.
TEST(VolumeFile, FilesOpenVdbWritesPassTheWalkBeforeItReads) {
  TempDir dir;
  auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(6.0f, openvdb::Vec3f(1.5f, -2.0f, 3.0f), 0.5f);
  sphere->setName("density");
  sphere->tree().addTile(2, Coord(4096, 0, 0), 1.0f, true);  // an active tile in a child of the root
  auto mask = openvdb::MaskGrid::create();
  mask->setName("selection");
  mask->topologyUnion(*sphere);
  auto flags = openvdb::BoolGrid::create(false);
  flags->setName("flags");
  flags->tree().setValue(Coord(3, 4, 5), true);
  flags->tree().setValueOn(Coord(9, 9, 9), false);
  auto labels = openvdb::Int32Grid::create(-1);
  labels->setName("labels");
  labels->tree().setValue(Coord(-20, 7, 300), 4);
  auto flow = openvdb::Vec3SGrid::create();
  flow->setName("flow");
  flow->tree().setValue(Coord(1, 2, 3), openvdb::Vec3s(0.5f, -1.0f, 2.0f));
  auto wide = openvdb::DoubleGrid::create(0.25);
  wide->setName("wide");
  wide->tree().setValue(Coord(0, 0, 0), 1e100);
  const std::vector<std::string> names = {"density", "flags", "flow", "labels", "selection", "wide"};  // OpenVDB lists by name
  for (const std::uint32_t compression : std::vector<std::uint32_t>{openvdb::io::COMPRESS_NONE, openvdb::io::COMPRESS_ZIP, openvdb::io::COMPRESS_ACTIVE_MASK,
       openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK}) {
    for (const bool half : {false, true}) {
      SCOPED_TRACE("compression " + std::to_string(compression) + (half ? ", half floats" : ""));
      for (const auto& grid : std::vector<openvdb::GridBase::Ptr>{sphere, flow, wide}) grid->setSaveFloatAsHalf(half);
      const auto path = dir / ("all-" + std::to_string(compression) + (half ? "-half" : "") + ".vdb");
      openvdb::io::File file(path.string());
      file.setCompression(compression);
      file.write({sphere, mask, flags, labels, flow, wide});
      std::vector<std::string> listed;
      for (const auto& [name, type] : listGrids(path)) listed.push_back(name);
      EXPECT_EQ(listed, names);
      const Volume volume = readVolume(path);
      EXPECT_EQ(volume.grid->activeVoxelCount(), sphere->activeVoxelCount());
      EXPECT_EQ(volume.grid->tree().activeTileCount(), sphere->tree().activeTileCount());
      const Coord inside(1, -2, 3), outside(1, -2, 20);
      EXPECT_NEAR(volume.grid->tree().getValue(inside), sphere->tree().getValue(inside), 1e-3);
      EXPECT_NEAR(volume.grid->tree().getValue(outside), sphere->tree().getValue(outside), 1e-3);  // inactive, -background
      EXPECT_EQ(readMaskGrids(path).at("selection")->activeVoxelCount(), mask->activeVoxelCount());
    }
  }
}

TEST(VolumeFile, ListsGridsOfForeignFiles) {
  const auto grids = listGrids(test::sharedData("volumes/sphere_points.vdb"));
  ASSERT_EQ(grids.size(), 1u);
  EXPECT_EQ(grids[0].first, "points");
  EXPECT_NE(grids[0].second.find("ptdataidx32"), std::string::npos) << grids[0].second;
}

}  // namespace
}  // namespace voxlens
