// NRRD (.nrrd with attached data, .nhdr with detached data: one file, a printf-style list or a
// LIST of files, one slab each): raw, gzip and ASCII encodings, "space directions" for oblique scans. World coordinates are LPS (as DICOM);
// a RAS header is converted.
#include "Payload.h"

#include <cctype>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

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

// More data files than a header may name: a volume of single slices has some thousands.
constexpr size_t kMostDataFiles = 100000;

/// The data files a detached header names, and the dimension of the slab each holds.
struct DataFiles {
  std::vector<std::string> names;
  int subdim = 3;
};

/// name%03d.raw with one integer: the name for i, written here (never through printf, since the
/// format comes from the file); %% is a percent sign.
std::string formatName(const std::string& file, const std::string& format, long long i) {
  std::string out;
  int conversions = 0;
  for (size_t at = 0; at < format.size(); ++at) {
    if (format[at] != '%') {
      out += format[at];
      continue;
    }
    if (at + 1 < format.size() && format[at + 1] == '%') {
      out += '%';
      ++at;
      continue;
    }
    size_t end = at + 1;
    const bool zeros = end < format.size() && format[end] == '0';
    size_t width = 0;
    while (end < format.size() && std::isdigit(static_cast<unsigned char>(format[end])) && width < 100) width = width * 10 + size_t(format[end++] - '0');
    if (end >= format.size() || (format[end] != 'd' && format[end] != 'i' && format[end] != 'u') || ++conversions > 1)
      throw errorAbout(file, "data file format '" + format + "' must hold one integer conversion such as %03d");
    const std::string digits = std::to_string(i);
    if (digits.size() < width) out += std::string(width - digits.size(), zeros ? '0' : ' ');
    out += digits;
    at = end;
  }
  if (conversions != 1) throw errorAbout(file, "data file format '" + format + "' must hold one integer conversion such as %03d");
  return out;
}

/// "data file: NAME", "data file: FORMAT MIN MAX STEP [SUBDIM]" or "data file: LIST [SUBDIM]"
/// (the names on the lines after it), as the NRRD format defines them; SUBDIM defaults to 2,
/// one slice a file, and the single name holds all 3 dimensions.
DataFiles dataFiles(const std::string& file, const std::string& field, const std::vector<std::string>& listed) {
  std::istringstream words(field);
  std::vector<std::string> parts;
  for (std::string word; words >> word;) parts.push_back(word);
  const auto subdimFrom = [&](size_t at) {
    if (parts.size() <= at) return 2;
    const long long subdim = parseInteger(file + ": data file subdim", parts[at]);
    if (subdim < 1 || subdim > 3) throw errorAbout(file, "data file subdim " + parts[at] + " must be 1, 2 or 3");
    return int(subdim);
  };
  DataFiles out;
  if (!parts.empty() && parts[0] == "LIST") {
    if (listed.empty()) throw errorAbout(file, "data file: LIST is followed by no file names");
    out.names = listed;
    out.subdim = subdimFrom(1);
  } else if (field.find('%') != std::string::npos && parts.size() >= 4) {
    const long long first = parseInteger(file + ": data file min", parts[1]), last = parseInteger(file + ": data file max", parts[2]),
                    step = parseInteger(file + ": data file step", parts[3]);
    if (step == 0 || (last - first) / step < 0)
      throw errorAbout(file, "data file " + parts[1] + " to " + parts[2] + " by " + parts[3] + " names no files");
    if ((last - first) / step >= (long long)kMostDataFiles)
      throw errorAbout(file, "data file names more than " + std::to_string(kMostDataFiles) + " files");
    for (long long i = first; step > 0 ? i <= last : i >= last; i += step) out.names.push_back(formatName(file, parts[0], i));
    out.subdim = subdimFrom(4);
  } else {
    out.names = {field};
  }
  return out;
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
  std::vector<std::string> listedFiles;  // after "data file: LIST", every further line names one
  bool listing = false;
  for (std::string line; std::getline(in, line);) {
    if (listing) {
      if (!trim(line).empty()) listedFiles.push_back(trim(line));
      if (listedFiles.size() > kMostDataFiles) throw errorAbout(file, "lists more than " + std::to_string(kMostDataFiles) + " data files");
      continue;
    }
    if (trim(line).empty()) break;  // a blank line ends the header
    if (line[0] == '#') continue;
    if (line.find(":=") != std::string::npos) continue;  // key/value pairs carry no geometry
    const auto colon = line.find(": ");
    if (colon == std::string::npos) throw errorAbout(file, "malformed NRRD header line '" + trim(line).substr(0, 40) + "'");
    const std::string name = lower(trim(line.substr(0, colon)));
    fields[name] = trim(line.substr(colon + 2));
    listing = (name == "data file" || name == "datafile") && fields[name].rfind("LIST", 0) == 0;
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

  const ScalarType type = nrrdType(file, *field("type"));
  long long skip = 0;  // byte skip, in each data file; -1: the data end the file
  if (const auto* bytes = field("byte skip")) {
    skip = parseInteger(file + ": byte skip", *bytes);
    if (skip < -1) throw errorAbout(file, "byte skip " + std::to_string(skip) + " is neither -1 nor a count of bytes");
  }
  if (field("line skip") && parseInteger(file + ": line skip", *field("line skip")) != 0)
    throw errorAbout(file, "'line skip' is not supported");
  const std::string* dataFile = field("data file") ? field("data file") : field("datafile");
  if (!dataFile) return decodePayload(path, dims, type, endian, enc, skip < 0 ? -1 : attachedOffset + skip, /*exactSize=*/false, info);

  // Detached data: one file, or several that each hold a slab of the first `subdim` axes.
  const DataFiles data = dataFiles(file, *dataFile, listedFiles);
  const auto resolve = [&](const std::string& name) { return fs::path(name).is_absolute() ? fs::path(name) : path.parent_path() / name; };
  if (data.names.size() == 1 && data.subdim == 3) return decodePayload(resolve(data.names[0]), dims, type, endian, enc, skip, false, info);
  openvdb::Coord slab = dims;
  for (int a = data.subdim; a < 3; ++a) slab[a] = 1;
  const long long slabs = (long long)dims.x() * dims.y() * dims.z() / ((long long)slab.x() * slab.y() * slab.z());
  if ((long long)data.names.size() != slabs)
    throw errorAbout(file, "data file names " + std::to_string(data.names.size()) + " files, but the sizes make " + std::to_string(slabs) +
                               " slabs of " + std::to_string(data.subdim) + " dimensions");
  Scan scan;
  scan.bytes.reserve(checkedArrayBytes(file, dims, type));
  for (const auto& name : data.names) {
    const Scan part = decodePayload(resolve(name), slab, type, endian, enc, skip, false, info);
    scan.bytes.insert(scan.bytes.end(), part.bytes.begin(), part.bytes.end());
  }
  scan.dims = dims;
  scan.type = type;
  info.dims = dims;
  info.attributes["data_files"] = std::to_string(data.names.size()) + " (" + data.names.front() + " ... " + data.names.back() + ")";
  scan.info = std::move(info);
  return scan;
}

}  // namespace voxlens
