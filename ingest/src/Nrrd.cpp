// NRRD (.nrrd with attached data, .nhdr with a detached data file): raw, gzip and ASCII
// encodings, "space directions" for oblique scans. World coordinates are LPS (as DICOM);
// a RAS header is converted.
#include "Payload.h"

#include <fstream>
#include <map>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

namespace {

ScalarType nrrdType(const std::string& file, const std::string& name) {
  static const std::map<std::string, ScalarType> types = {
      {"uchar", ScalarType::U8},         {"unsigned char", ScalarType::U8}, {"uint8", ScalarType::U8},
      {"uint8_t", ScalarType::U8},       {"signed char", ScalarType::I8},   {"int8", ScalarType::I8},
      {"int8_t", ScalarType::I8},        {"short", ScalarType::I16},        {"short int", ScalarType::I16},
      {"signed short", ScalarType::I16}, {"signed short int", ScalarType::I16}, {"int16", ScalarType::I16},
      {"int16_t", ScalarType::I16},      {"ushort", ScalarType::U16},       {"unsigned short", ScalarType::U16},
      {"unsigned short int", ScalarType::U16}, {"uint16", ScalarType::U16}, {"uint16_t", ScalarType::U16},
      {"int", ScalarType::I32},          {"signed int", ScalarType::I32},   {"int32", ScalarType::I32},
      {"int32_t", ScalarType::I32},      {"uint", ScalarType::U32},         {"unsigned int", ScalarType::U32},
      {"uint32", ScalarType::U32},       {"uint32_t", ScalarType::U32},     {"float", ScalarType::F32},
      {"double", ScalarType::F64}};
  const auto it = types.find(lower(name));
  if (it == types.end()) throw errorAbout(file, "NRRD type '" + name + "' is not supported");
  return it->second;
}

}  // namespace

Scan readNrrd(const fs::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw errorAbout(file, "cannot open for reading");
  std::string magic;
  std::getline(in, magic);
  if (magic.rfind("NRRD000", 0) != 0) throw errorAbout(file, "not a NRRD file (no NRRD000x magic)");

  std::map<std::string, std::string> fields;
  for (std::string line; std::getline(in, line);) {
    if (trim(line).empty()) break;  // a blank line ends the header
    if (line[0] == '#') continue;
    if (line.find(":=") != std::string::npos) continue;  // key/value pairs carry no geometry
    const auto colon = line.find(": ");
    if (colon == std::string::npos) throw errorAbout(file, "malformed NRRD header line '" + trim(line).substr(0, 40) + "'");
    fields[lower(trim(line.substr(0, colon)))] = trim(line.substr(colon + 2));
    if (fields.size() > 200) throw errorAbout(file, "not a NRRD header (too many fields)");
  }
  const long long attachedOffset = (long long)in.tellg();
  auto field = [&](const std::string& name) -> const std::string* {
    const auto it = fields.find(name);
    return it == fields.end() ? nullptr : &it->second;
  };
  for (const char* required : {"type", "dimension", "sizes", "encoding"})
    if (!field(required)) throw errorAbout(file, std::string("NRRD header has no '") + required + "' field");

  const long long dimension = parseInteger(file + ": dimension", *field("dimension"));
  if (dimension != 3) throw errorAbout(file, "dimension " + std::to_string(dimension) + ": voxlens reads 3D scalar volumes");
  const auto sizes = parseNumbers(file + ": sizes", *field("sizes"), 3);
  openvdb::Coord dims;
  for (int a = 0; a < 3; ++a) {
    if (sizes[size_t(a)] < 1 || sizes[size_t(a)] > 1e9) throw errorAbout(file, "sizes must be positive integers");
    dims[a] = int(sizes[size_t(a)]);
  }

  VolumeInfo info;
  info.source = file;
  const std::string space = field("space") ? lower(*field("space")) : "";
  const bool ras = space == "right-anterior-superior" || space == "ras";
  if (ras || space == "left-posterior-superior" || space == "lps") info.frame = "LPS";
  if (const auto* directions = field("space directions")) {
    const auto d = parseNumbers(file + ": space directions", *directions, 9);
    for (int axis = 0; axis < 3; ++axis) {
      openvdb::Vec3d column(d[size_t(axis * 3)], d[size_t(axis * 3 + 1)], d[size_t(axis * 3 + 2)]);
      if (ras) column = openvdb::Vec3d(-column.x(), -column.y(), column.z());
      const double length = column.length();
      if (!(length > 0.0)) throw errorAbout(file, "space directions hold a zero vector");
      info.spacing[axis] = length;
      for (int row = 0; row < 3; ++row) info.orientation[row][axis] = column[row] / length;
    }
  } else if (const auto* spacings = field("spacings")) {
    const auto s = parseNumbers(file + ": spacings", *spacings, 3);
    info.spacing = openvdb::Vec3d(s[0], s[1], s[2]);
  }
  if (const auto* origin = field("space origin")) {
    const auto o = parseNumbers(file + ": space origin", *origin, 3);
    info.origin = ras ? openvdb::Vec3d(-o[0], -o[1], o[2]) : openvdb::Vec3d(o[0], o[1], o[2]);
  }

  const std::string encoding = lower(*field("encoding"));
  Encoding enc;
  if (encoding == "raw") enc = Encoding::Raw;
  else if (encoding == "gzip" || encoding == "gz") enc = Encoding::Deflate;
  else if (encoding == "ascii" || encoding == "text" || encoding == "txt") enc = Encoding::Ascii;
  else throw errorAbout(file, "NRRD encoding '" + encoding + "' is not supported (raw, gzip, ascii)");
  const Endian endian = field("endian") && lower(*field("endian")) == "big" ? Endian::Big : Endian::Little;

  fs::path dataPath = path;
  long long offset = attachedOffset;
  const std::string* dataFile = field("data file") ? field("data file") : field("datafile");
  if (dataFile) {
    if (dataFile->rfind("LIST", 0) == 0 || dataFile->find('%') != std::string::npos)
      throw errorAbout(file, "data file '" + *dataFile + "' (several files) is not supported");
    dataPath = fs::path(*dataFile).is_absolute() ? fs::path(*dataFile) : path.parent_path() / *dataFile;
    offset = 0;
  }
  if (const auto* skip = field("byte skip")) {
    const long long bytes = parseInteger(file + ": byte skip", *skip);
    offset = bytes < 0 ? -1 : offset + bytes;
  }
  if (field("line skip") && parseInteger(file + ": line skip", *field("line skip")) != 0)
    throw errorAbout(file, "'line skip' is not supported");

  return decodePayload(dataPath, dims, nrrdType(file, *field("type")), endian, enc, offset,
                       /*exactSize=*/false, info);
}

}  // namespace voxlens
