// TRX tractograms (tee-ar-ex/trx-spec): a zip whose header.json gives VOXEL_TO_RASMM,
// DIMENSIONS, NB_VERTICES and NB_STREAMLINES, with positions.3.<dtype> (RAS+ mm, little-endian
// float16/32/64) and offsets.<uint32|uint64> (each streamline's first vertex). The zip through
// libzip; data per vertex or streamline and groups are left unread.
#include <voxlens/ingest/Polylines.h>

#include <nlohmann/json.hpp>
#include <zip.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <unistd.h>

namespace voxlens {

namespace fs = std::filesystem;

namespace {

struct ZipClose {
  void operator()(zip_t* archive) const { zip_discard(archive); }
};
using ZipPtr = std::unique_ptr<zip_t, ZipClose>;

/// An IEEE 754 half as a float. libhwy 1.0.3 converts halves only in vectors, so here by hand.
float halfToFloat(std::uint16_t half) {
  const int sign = half >> 15, exponent = (half >> 10) & 0x1f, mantissa = half & 0x3ff;
  float magnitude;
  if (exponent == 0) magnitude = std::ldexp(float(mantissa), -24);  // zero and subnormals
  else if (exponent == 31) magnitude = mantissa ? NAN : INFINITY;
  else magnitude = std::ldexp(float(mantissa | 0x400), exponent - 25);
  return sign ? -magnitude : magnitude;
}

/// The one member of the archive whose name starts with prefix (positions.3. or offsets.), with
/// the dtype its name ends in.
std::pair<zip_uint64_t, std::string> member(zip_t* archive, const std::string& file, const std::string& prefix) {
  std::optional<std::pair<zip_uint64_t, std::string>> found;
  const zip_int64_t count = zip_get_num_entries(archive, 0);
  for (zip_int64_t i = 0; i < count; ++i) {
    const char* name = zip_get_name(archive, zip_uint64_t(i), 0);
    if (!name || std::strncmp(name, prefix.c_str(), prefix.size()) != 0) continue;
    if (found) throw errorAbout(file, "TRX holds two " + prefix + "* arrays");
    found = std::pair{zip_uint64_t(i), std::string(name + prefix.size())};
  }
  if (!found) throw errorAbout(file, "TRX holds no " + prefix + "* array");
  return *found;
}

/// A member's bytes, which must be exactly `expected` long (checked before they are read).
std::vector<char> readMember(zip_t* archive, zip_uint64_t index, std::uint64_t expected, const std::string& file) {
  zip_stat_t stat;
  const char* name = zip_get_name(archive, index, 0);
  if (zip_stat_index(archive, index, 0, &stat) != 0 || !(stat.valid & ZIP_STAT_SIZE))
    throw errorAbout(file, std::string("TRX member ") + name + " has no readable size");
  if (stat.size != expected)
    throw errorAbout(file, std::string("TRX member ") + name + " holds " + std::to_string(stat.size) + " bytes where the header's counts need " +
                               std::to_string(expected));
  const std::uint64_t memory = std::uint64_t(::sysconf(_SC_PHYS_PAGES)) * std::uint64_t(::sysconf(_SC_PAGESIZE));
  if (expected > memory / 2) throw errorAbout(file, std::string("TRX member ") + name + " is larger than half of this machine's memory");
  std::vector<char> bytes(expected);
  zip_file_t* in = zip_fopen_index(archive, index, 0);
  if (!in) throw errorAbout(file, std::string("TRX member ") + name + " cannot be opened (" + zip_strerror(archive) + ")");
  const zip_int64_t read = expected ? zip_fread(in, bytes.data(), expected) : 0;
  zip_fclose(in);
  if (read < 0 || std::uint64_t(read) != expected) throw errorAbout(file, std::string("TRX member ") + name + " is damaged (short or bad CRC)");
  return bytes;
}

template <typename T>
T little(const std::vector<char>& bytes, std::size_t index) {
  T value;
  std::memcpy(&value, bytes.data() + index * sizeof(T), sizeof(T));  // this machine is little-endian
  return value;
}

}  // namespace

PolylineSet readTrx(const fs::path& path) {
  const std::string file = path.string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw errorAbout(file, "no such file");
  int error = 0;
  ZipPtr archive(zip_open(file.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &error));
  if (!archive) {
    zip_error_t why;
    zip_error_init_with_code(&why, error);
    const std::string text = zip_error_strerror(&why);
    zip_error_fini(&why);
    throw errorAbout(file, "not a readable TRX zip (" + text + ")");
  }

  const zip_int64_t headerIndex = zip_name_locate(archive.get(), "header.json", 0);
  if (headerIndex < 0) throw errorAbout(file, "TRX has no header.json");
  zip_stat_t stat;
  if (zip_stat_index(archive.get(), zip_uint64_t(headerIndex), 0, &stat) != 0 || stat.size > (1u << 20))
    throw errorAbout(file, "TRX header.json is missing its size or larger than 1 MiB");
  const std::vector<char> headerBytes = readMember(archive.get(), zip_uint64_t(headerIndex), stat.size, file);
  nlohmann::json header;
  std::uint64_t vertices = 0, streamlines = 0;
  try {
    header = nlohmann::json::parse(headerBytes.begin(), headerBytes.end());
    vertices = header.at("NB_VERTICES").get<std::uint64_t>();
    streamlines = header.at("NB_STREAMLINES").get<std::uint64_t>();
  } catch (const nlohmann::json::exception& e) {
    throw errorAbout(file, std::string("TRX header.json is not valid: ") + e.what());
  }
  // VOXEL_TO_RASMM and DIMENSIONS: the reference anatomy's grid; positions are already RAS+ mm.
  std::string reference;
  try {
    const auto& affine = header.at("VOXEL_TO_RASMM");
    const auto& dims = header.at("DIMENSIONS");
    if (!affine.is_array() || affine.size() != 4 || !dims.is_array() || dims.size() != 3) throw std::invalid_argument("shape");
    for (int r = 0; r < 4; ++r) {
      if (!affine[size_t(r)].is_array() || affine[size_t(r)].size() != 4) throw std::invalid_argument("shape");
      for (int c = 0; c < 4; ++c)
        if (!std::isfinite(affine[size_t(r)][size_t(c)].get<double>())) throw std::invalid_argument("finite");
    }
    reference = "DIMENSIONS " + dims.dump() + ", VOXEL_TO_RASMM " + affine.dump();
  } catch (const std::exception&) {
    throw errorAbout(file, "TRX header.json needs VOXEL_TO_RASMM (4x4 finite numbers) and DIMENSIONS (3 numbers)");
  }

  const auto [positionsIndex, positionType] = member(archive.get(), file, "positions.3.");
  const std::size_t width = positionType == "float16" ? 2 : positionType == "float32" ? 4 : positionType == "float64" ? 8 : 0;
  if (!width) throw errorAbout(file, "TRX positions of type '" + positionType + "' (float16, float32 or float64 expected)");
  const auto [offsetsIndex, offsetType] = member(archive.get(), file, "offsets.");
  const std::size_t offsetWidth = offsetType == "uint32" ? 4 : offsetType == "uint64" ? 8 : 0;
  if (!offsetWidth) throw errorAbout(file, "TRX offsets of type '" + offsetType + "' (uint32 or uint64 expected)");
  if (vertices > (std::uint64_t(1) << 40) || streamlines > vertices)
    throw errorAbout(file, "TRX header counts " + std::to_string(vertices) + " vertices in " + std::to_string(streamlines) + " streamlines");

  const std::vector<char> positions = readMember(archive.get(), positionsIndex, vertices * 3 * width, file);
  // Older writers end the offsets with NB_VERTICES: one entry more.
  zip_stat_t offsetStat;
  zip_stat_index(archive.get(), offsetsIndex, 0, &offsetStat);
  const std::uint64_t entries = offsetStat.size == (streamlines + 1) * offsetWidth ? streamlines + 1 : streamlines;
  const std::vector<char> offsetBytes = readMember(archive.get(), offsetsIndex, entries * offsetWidth, file);

  PolylineSet set;
  set.source = file;
  set.attributes["frame"] = "RAS+ mm (TRX)";
  set.attributes["trx_reference"] = reference;
  set.attributes["trx_positions"] = positionType;
  set.points.resize(vertices);
  for (std::uint64_t v = 0; v < vertices; ++v) {
    double p[3];
    for (int a = 0; a < 3; ++a) {
      const std::size_t at = std::size_t(v * 3 + std::uint64_t(a));
      p[a] = width == 2 ? double(halfToFloat(little<std::uint16_t>(positions, at)))
           : width == 4 ? double(little<float>(positions, at))
                        : little<double>(positions, at);
    }
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw errorAbout(file, "TRX vertex " + std::to_string(v) + " has a coordinate that is NaN or infinite");
    set.points[v] = openvdb::Vec3f(float(p[0]), float(p[1]), float(p[2]));
  }
  set.starts.clear();
  for (std::uint64_t s = 0; s < streamlines; ++s) {
    const std::uint64_t start = offsetWidth == 4 ? little<std::uint32_t>(offsetBytes, s) : little<std::uint64_t>(offsetBytes, s);
    if (start > vertices || (!set.starts.empty() && start < set.starts.back()))
      throw errorAbout(file, "TRX offset " + std::to_string(s) + " (" + std::to_string(start) + ") is out of order or past the " +
                                 std::to_string(vertices) + " vertices");
    set.starts.push_back(start);
  }
  if (set.starts.empty() || set.starts.front() != 0) throw errorAbout(file, "TRX offsets must start at vertex 0");
  set.starts.push_back(vertices);
  return set;
}

}  // namespace voxlens
