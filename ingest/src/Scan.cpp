#include "Payload.h"

#include <voxlens/ingest/Nifti.h>
#include <voxlens/ingest/Polylines.h>

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <unistd.h>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

ScalarType parseScalarType(const std::string& name) {
  static const std::pair<const char*, ScalarType> names[] = {
      {"u8", ScalarType::U8},   {"i8", ScalarType::I8},   {"u16", ScalarType::U16},
      {"i16", ScalarType::I16}, {"u32", ScalarType::U32}, {"i32", ScalarType::I32},
      {"f32", ScalarType::F32}, {"f64", ScalarType::F64}};
  for (const auto& [n, t] : names)
    if (name == n) return t;
  throw Error("--type " + name + ": unknown voxel type (use u8, i8, u16, i16, u32, i32, f32 or f64)");
}

const char* scalarTypeName(ScalarType type) {
  static const char* names[] = {"u8", "i8", "u16", "i16", "u32", "i32", "f32", "f64"};
  return names[int(type)];
}

std::size_t scalarSize(ScalarType type) {
  static const std::size_t sizes[] = {1, 1, 2, 2, 4, 4, 4, 8};
  return sizes[int(type)];
}

std::size_t checkedArrayBytes(const std::string& what, const openvdb::Coord& dims, ScalarType type) {
  if (dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0)
    throw errorAbout(what, "dimensions " + std::to_string(dims.x()) + "x" + std::to_string(dims.y()) +
                               "x" + std::to_string(dims.z()) + " must all be positive");
  std::size_t bytes = scalarSize(type);
  for (int axis = 0; axis < 3; ++axis)
    if (__builtin_mul_overflow(bytes, std::size_t(dims[axis]), &bytes))
      throw errorAbout(what, "dimensions overflow a 64-bit size");
  const std::size_t memory = std::size_t(::sysconf(_SC_PHYS_PAGES)) * std::size_t(::sysconf(_SC_PAGESIZE));
  if (bytes > memory / 2)
    throw errorAbout(what, "a " + std::to_string(dims.x()) + "x" + std::to_string(dims.y()) + "x" +
                               std::to_string(dims.z()) + " " + scalarTypeName(type) + " array needs " +
                               std::to_string(bytes >> 20) + " MiB, more than half of this machine's " +
                               std::to_string(memory >> 20) + " MiB");
  return bytes;
}

DenseSource Scan::source() const {
  DenseSource src;
  src.dims = dims;
  const std::size_t slice = std::size_t(dims.x()) * std::size_t(dims.y());
  const std::byte* base = bytes.data();
  const ScalarType t = type;
  src.fill = [=](int z0, int z1, float* out) {
    const std::size_t first = std::size_t(z0) * slice, count = std::size_t(z1 - z0) * slice;
    auto convert = [&](auto tag) {
      using T = decltype(tag);
      const T* in = reinterpret_cast<const T*>(base) + first;
      for (std::size_t i = 0; i < count; ++i) out[i] = float(in[i]);
    };
    switch (t) {
      case ScalarType::U8: convert(std::uint8_t{}); break;
      case ScalarType::I8: convert(std::int8_t{}); break;
      case ScalarType::U16: convert(std::uint16_t{}); break;
      case ScalarType::I16: convert(std::int16_t{}); break;
      case ScalarType::U32: convert(std::uint32_t{}); break;
      case ScalarType::I32: convert(std::int32_t{}); break;
      case ScalarType::F32: convert(float{}); break;
      case ScalarType::F64: convert(double{}); break;
    }
  };
  return src;
}

namespace ingest_internal {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string lower(std::string s) {
  for (auto& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::vector<double> parseNumbers(const std::string& what, const std::string& text, size_t n) {
  std::string cleaned = text;
  for (auto& c : cleaned)
    if (c == ',' || c == '(' || c == ')') c = ' ';
  std::istringstream in(cleaned);
  std::vector<double> values;
  std::string token;
  while (in >> token) {
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0')
      throw errorAbout(what, "'" + trim(text) + "' is not a list of numbers");
    values.push_back(v);
  }
  if (values.size() != n)
    throw errorAbout(what, "expected " + std::to_string(n) + " numbers, found " +
                               std::to_string(values.size()) + " in '" + trim(text) + "'");
  return values;
}

long long parseInteger(const std::string& what, const std::string& text) {
  const double v = parseNumbers(what, text, 1).front();
  if (!(std::abs(v) < 9007199254740992.0) || v != std::floor(v)) throw errorAbout(what, "'" + trim(text) + "' is not an integer");
  return (long long)v;
}

namespace {

void swapBytes(std::vector<std::byte>& bytes, std::size_t size) {
  if (size == 1) return;
  for (std::size_t i = 0; i + size <= bytes.size(); i += size)
    std::reverse(bytes.begin() + std::ptrdiff_t(i), bytes.begin() + std::ptrdiff_t(i + size));
}

std::string sizeText(std::uintmax_t bytes) { return std::to_string(bytes) + " bytes"; }

void inflateInto(const fs::path& path, std::ifstream& in, std::vector<std::byte>& out) {
  z_stream zs{};
  if (inflateInit2(&zs, 15 + 32) != Z_OK)  // 15+32: accept both gzip and zlib headers
    throw errorAbout(path.string(), "cannot start zlib");
  std::vector<char> chunk(1 << 20);
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = uInt(out.size());
  int status = Z_OK;
  while (status != Z_STREAM_END) {
    if (zs.avail_in == 0) {
      in.read(chunk.data(), std::streamsize(chunk.size()));
      zs.avail_in = uInt(in.gcount());
      zs.next_in = reinterpret_cast<Bytef*>(chunk.data());
      if (zs.avail_in == 0) break;
    }
    if (zs.avail_out == 0) {
      // The stream holds more data than the dimensions explain.
      inflateEnd(&zs);
      throw errorAbout(path.string(), "compressed data holds more than the " + sizeText(out.size()) +
                                          " the dimensions and type describe");
    }
    status = inflate(&zs, Z_NO_FLUSH);
    if (status != Z_OK && status != Z_STREAM_END && status != Z_BUF_ERROR) {
      inflateEnd(&zs);
      throw errorAbout(path.string(), std::string("corrupt compressed data (zlib: ") +
                                          (zs.msg ? zs.msg : "error") + ")");
    }
  }
  const std::size_t produced = out.size() - zs.avail_out;
  inflateEnd(&zs);
  if (produced != out.size())
    throw errorAbout(path.string(), "compressed data is truncated: it inflates to " + sizeText(produced) +
                                        ", the dimensions and type need " + sizeText(out.size()));
}

template <typename T>
void parseAscii(const fs::path& path, std::ifstream& in, std::vector<std::byte>& out) {
  T* values = reinterpret_cast<T*>(out.data());
  const std::size_t n = out.size() / sizeof(T);
  for (std::size_t i = 0; i < n; ++i) {
    double v;
    if (!(in >> v))
      throw errorAbout(path.string(), "ASCII data ends after " + std::to_string(i) + " of " +
                                          std::to_string(n) + " values");
    // A value the type cannot hold (a fuzz finding: converting it is undefined behaviour).
    if (!(v >= double(std::numeric_limits<T>::lowest()) && v <= double(std::numeric_limits<T>::max()))) {
      std::ostringstream m;
      m << "ASCII value " << i + 1 << " (" << v << ") does not fit the voxel type";
      throw errorAbout(path.string(), m.str());
    }
    values[i] = T(v);
  }
}

}  // namespace

Scan decodePayload(const fs::path& path, const openvdb::Coord& dims, ScalarType type, Endian endian,
                   Encoding encoding, long long offset, bool exactSize, VolumeInfo info) {
  const std::size_t need = checkedArrayBytes(path.string(), dims, type);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw errorAbout(path.string(), "no such file");
  const std::uintmax_t fileSize = fs::file_size(path, ec);
  if (ec) throw errorAbout(path.string(), "cannot read its size (" + ec.message() + ")");
  if (offset < 0) {
    if (encoding != Encoding::Raw || fileSize < need)
      throw errorAbout(path.string(), "is " + sizeText(fileSize) + ", smaller than the " + sizeText(need) +
                                          " of voxel data the header describes");
    offset = (long long)(fileSize - need);
  }
  if (std::uintmax_t(offset) > fileSize)
    throw errorAbout(path.string(), "header of " + sizeText(std::uintmax_t(offset)) +
                                        " is longer than the file (" + sizeText(fileSize) + ")");
  const std::uintmax_t available = fileSize - std::uintmax_t(offset);
  if (encoding == Encoding::Raw) {
    if (available < need)
      throw errorAbout(path.string(), "is truncated: " + sizeText(available) + " of voxel data, but " +
                                          std::to_string(dims.x()) + "x" + std::to_string(dims.y()) + "x" +
                                          std::to_string(dims.z()) + " " + scalarTypeName(type) + " needs " +
                                          sizeText(need));
    if (exactSize && available > need)
      throw errorAbout(path.string(), "dimensions do not match the file: " + sizeText(available) +
                                          " of voxel data, but " + std::to_string(dims.x()) + "x" +
                                          std::to_string(dims.y()) + "x" + std::to_string(dims.z()) + " " +
                                          scalarTypeName(type) + " needs " + sizeText(need));
  }

  std::ifstream in(path, std::ios::binary);
  if (!in) throw errorAbout(path.string(), "cannot open for reading");
  in.seekg(offset);
  Scan scan;
  scan.dims = dims;
  scan.type = type;
  scan.bytes.resize(need);
  switch (encoding) {
    case Encoding::Raw:
      in.read(reinterpret_cast<char*>(scan.bytes.data()), std::streamsize(need));
      if (std::size_t(in.gcount()) != need) throw errorAbout(path.string(), "read error");
      break;
    case Encoding::Deflate: inflateInto(path, in, scan.bytes); break;
    case Encoding::Ascii:
      switch (type) {
        case ScalarType::U8: parseAscii<std::uint8_t>(path, in, scan.bytes); break;
        case ScalarType::I8: parseAscii<std::int8_t>(path, in, scan.bytes); break;
        case ScalarType::U16: parseAscii<std::uint16_t>(path, in, scan.bytes); break;
        case ScalarType::I16: parseAscii<std::int16_t>(path, in, scan.bytes); break;
        case ScalarType::U32: parseAscii<std::uint32_t>(path, in, scan.bytes); break;
        case ScalarType::I32: parseAscii<std::int32_t>(path, in, scan.bytes); break;
        case ScalarType::F32: parseAscii<float>(path, in, scan.bytes); break;
        case ScalarType::F64: parseAscii<double>(path, in, scan.bytes); break;
      }
      break;
  }
  if (encoding != Encoding::Ascii && endian == Endian::Big) swapBytes(scan.bytes, scalarSize(type));
  info.dims = dims;
  scan.info = std::move(info);
  return scan;
}

}  // namespace ingest_internal

Scan readRaw(const fs::path& path, const RawLayout& layout) {
  VolumeInfo info;
  info.spacing = layout.spacing;
  info.source = path.string();
  for (int axis = 0; axis < 3; ++axis)
    if (!(layout.spacing[axis] > 0.0) || !std::isfinite(layout.spacing[axis]))
      throw Error("--spacing: every voxel size must be a positive number of mm");
  return decodePayload(path, layout.dims, layout.type, layout.endian, Encoding::Raw,
                       (long long)layout.headerBytes, /*exactSize=*/true, info);
}

namespace {

bool hasExtension(const fs::path& path, std::initializer_list<const char*> extensions) {
  const std::string ext = lower(path.extension().string());
  for (const char* e : extensions)
    if (ext == e) return true;
  return false;
}

}  // namespace

Scan readScan(const std::vector<fs::path>& inputs, const ScanOptions& options) {
  if (inputs.empty()) throw Error("no input given");
  const fs::path& first = inputs.front();
  std::error_code ec;
  for (const auto& input : inputs)
    if (!fs::exists(input, ec)) throw errorAbout(input.string(), "no such file or folder");
  if (options.raw) {
    if (inputs.size() != 1) throw Error("raw ingest takes exactly one file");
    return readRaw(first, *options.raw);
  }
  const auto volumeFormats = {".mhd", ".mha", ".nrrd", ".nhdr", ".vtk", ".vti", ".slc", ".raw", ".bin", ".dat", ".vdb", ".nii"};
  if (inputs.size() > 1) {
    // Several files are the slices of one DICOM series; a volume file among them is a mistake.
    std::vector<std::string> volumes;
    for (const auto& input : inputs)
      if (!fs::is_directory(input, ec) && (hasExtension(input, volumeFormats) || isNiftiPath(input)))
        volumes.push_back(input.filename().string());
    if (!volumes.empty()) {
      std::string names;
      for (const auto& name : volumes) names += (names.empty() ? "" : ", ") + name;
      throw Error(std::to_string(inputs.size()) + " inputs given (" + names +
                  (volumes.size() < inputs.size() ? ", ..." : "") + "): ingest takes one volume file, or the files of one DICOM series");
    }
  }
  if (inputs.size() == 1 && !fs::is_directory(first, ec)) {
    if (hasExtension(first, {".mhd", ".mha"})) return readMetaImage(first);
    if (hasExtension(first, {".nrrd", ".nhdr"})) return readNrrd(first);
    if (hasExtension(first, {".vtk", ".vti", ".slc"})) return readVtkImage(first);
    if (isNiftiPath(first)) return readNifti(first, options.frame);
    if (isPlot3dGrid(first))
      throw errorAbout(first.string(), "a PLOT3D grid (XYZ file) without its flow solution: give the Q file after it "
                                       "(voxlens ingest GRID Q -o flow.vdb) to trace its velocity");
    if (hasExtension(first, {".raw", ".bin", ".dat"}))
      throw errorAbout(first.string(), "raw data needs its layout: give --dims and --type");
  }
  return readDicom(inputs, options.dicom, options.progress, options.warn);
}

Volume ingest(const Scan& scan, std::optional<float> threshold) {
  return makeVolume(scan.source(), scan.info, threshold ? &*threshold : nullptr);
}

}  // namespace voxlens
