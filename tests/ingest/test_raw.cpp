// Raw ingest: exact round trips for every type and byte order, and every bad layout.
#include "TestUtil.h"

#include <voxlens/ingest/Ingest.h>

#include <algorithm>
#include <cstring>

namespace voxlens {
namespace {

using test::TempDir;
using openvdb::Coord;

const Coord kDims(13, 9, 10);  // not a multiple of the 8^3 block size

/// Deterministic values exactly representable in both T and float, covering negatives for
/// signed types, with an empty (zero) region so the grid is sparse.
template <typename T>
std::vector<T> pattern() {
  std::vector<T> v(size_t(kDims.x()) * kDims.y() * kDims.z());
  for (size_t n = 0; n < v.size(); ++n) {
    const bool empty = (n % 13) < 4 && (n / 117) % 2 == 0;
    double x = double((n * 2654435761u) % 20011) - (std::is_signed_v<T> ? 10005.0 : 0.0);
    if constexpr (sizeof(T) == 1) x = double(std::int64_t(x) % 120);
    if constexpr (std::is_floating_point_v<T>) x = x / 8.0;
    v[n] = empty ? T(0) : T(x);
  }
  return v;
}

template <typename T>
void writeRaw(const std::filesystem::path& path, const std::vector<T>& values, Endian endian, size_t header) {
  std::vector<char> bytes(header, 'H');
  for (T value : values) {
    char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    if (endian == Endian::Big) std::reverse(b, b + sizeof(T));
    bytes.insert(bytes.end(), b, b + sizeof(T));
  }
  test::writeBytes(path, bytes.data(), bytes.size());
}

template <typename T>
void expectRoundTrip(ScalarType type) {
  TempDir dir;
  const auto values = pattern<T>();
  for (Endian endian : {Endian::Little, Endian::Big}) {
    const auto path = dir / "scan.raw";
    writeRaw(path, values, endian, 7);
    RawLayout layout;
    layout.dims = kDims;
    layout.type = type;
    layout.endian = endian;
    layout.headerBytes = 7;
    const Scan scan = readRaw(path, layout);
    const auto lowest = *std::min_element(values.begin(), values.end());
    // A cut below every value keeps everything: the round trip is exact.
    const Volume all = ingest(scan, float(lowest) - 1.0f);
    writeVolume(all, dir / "scan.vdb");
    const auto dense = toDense(*readVolume(dir / "scan.vdb").grid, kDims);
    for (size_t n = 0; n < values.size(); ++n)
      ASSERT_EQ(dense[n], float(values[n])) << scalarTypeName(type) << " voxel " << n;
    // With an air cut at 0, voxels above it are exact and active; the rest are air.
    const Volume cut = ingest(scan, 0.0f);
    const auto sparse = toDense(*cut.grid, kDims);
    const auto acc = cut.grid->getConstAccessor();
    for (int k = 0, n = 0; k < kDims.z(); ++k)
      for (int j = 0; j < kDims.y(); ++j)
        for (int i = 0; i < kDims.x(); ++i, ++n) {
          const float v = float(values[size_t(n)]);
          ASSERT_EQ(acc.isValueOn(Coord(i, j, k)), v > 0.0f);
          if (v > 0.0f) {
            ASSERT_EQ(sparse[size_t(n)], v);
          }
        }
  }
}

TEST(RawIngest, RoundTripIsExactForEveryTypeAndByteOrder) {
  expectRoundTrip<std::uint8_t>(ScalarType::U8);
  expectRoundTrip<std::int8_t>(ScalarType::I8);
  expectRoundTrip<std::uint16_t>(ScalarType::U16);
  expectRoundTrip<std::int16_t>(ScalarType::I16);
  expectRoundTrip<std::uint32_t>(ScalarType::U32);
  expectRoundTrip<std::int32_t>(ScalarType::I32);
  expectRoundTrip<float>(ScalarType::F32);
  expectRoundTrip<double>(ScalarType::F64);
}

TEST(RawIngest, KeepsSpacingAsTransform) {
  TempDir dir;
  writeRaw(dir / "s.raw", pattern<std::uint16_t>(), Endian::Little, 0);
  RawLayout layout;
  layout.dims = kDims;
  layout.type = ScalarType::U16;
  layout.spacing = openvdb::Vec3d(0.5, 0.5, 2.5);
  const Volume v = ingest(readRaw(dir / "s.raw", layout));
  EXPECT_TRUE(v.grid->voxelSize().eq(openvdb::Vec3d(0.5, 0.5, 2.5)));
  EXPECT_EQ(v.info.dims, kDims);
}

std::string rawError(const std::filesystem::path& path, RawLayout layout) {
  try {
    readRaw(path, layout);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST(RawIngest, BadLayoutsAreRefusedWithTheFileNamed) {
  TempDir dir;
  const auto path = dir / "s.raw";
  writeRaw(path, pattern<std::uint16_t>(), Endian::Little, 0);
  RawLayout layout;
  layout.dims = kDims;
  layout.type = ScalarType::U16;

  auto expect = [&](RawLayout l, const std::string& fragment) {
    const std::string message = rawError(path, l);
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
  };
  RawLayout bigger = layout;
  bigger.dims = Coord(13, 9, 11);
  expect(bigger, "truncated");
  RawLayout smaller = layout;
  smaller.dims = Coord(13, 9, 9);
  expect(smaller, "do not match");
  RawLayout header = layout;
  header.headerBytes = 10;
  expect(header, "truncated");
  RawLayout zero = layout;
  zero.dims = Coord(13, 0, 10);
  expect(zero, "must all be positive");
  RawLayout overflow = layout;
  overflow.dims = Coord(2147483647, 2147483647, 2147483647);
  overflow.type = ScalarType::F64;
  expect(overflow, "overflow");
  RawLayout huge = layout;
  huge.dims = Coord(100000, 100000, 100000);
  expect(huge, "more than half of this machine's");
  EXPECT_NE(rawError(dir / "absent.raw", layout).find("no such file"), std::string::npos);
}

TEST(RawIngest, NonFiniteFloatsAreRefused) {
  TempDir dir;
  auto values = pattern<float>();
  values[40] = std::numeric_limits<float>::infinity();
  values[41] = std::nanf("");
  writeRaw(dir / "f.raw", values, Endian::Little, 0);
  RawLayout layout;
  layout.dims = kDims;
  layout.type = ScalarType::F32;
  try {
    ingest(readRaw(dir / "f.raw", layout));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("2 voxels are NaN or infinite"), std::string::npos) << e.what();
  }
}

TEST(RawIngest, ScalarTypeNames) {
  for (const char* name : {"u8", "i8", "u16", "i16", "u32", "i32", "f32", "f64"})
    EXPECT_STREQ(scalarTypeName(parseScalarType(name)), name);
  EXPECT_THROW(parseScalarType("u12"), Error);
}

}  // namespace
}  // namespace voxlens
