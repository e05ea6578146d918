// MetaImage (.mhd header with a detached data file, or .mha with the data after the header).
// A small parser of its own, rather than vtkMetaImageReader, so that the payload goes through the
// shared decoder (size checks before allocation, zlib, one-line errors naming the file).
#include "Payload.h"

#include <fstream>
#include <map>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

namespace {

ScalarType metaElementType(const std::string& file, const std::string& name) {
  static const std::map<std::string, ScalarType> types = {
      {"MET_UCHAR", ScalarType::U8},  {"MET_CHAR", ScalarType::I8},   {"MET_USHORT", ScalarType::U16},
      {"MET_SHORT", ScalarType::I16}, {"MET_UINT", ScalarType::U32},  {"MET_INT", ScalarType::I32},
      {"MET_FLOAT", ScalarType::F32}, {"MET_DOUBLE", ScalarType::F64}};
  const auto it = types.find(name);
  if (it == types.end()) throw errorAbout(file, "ElementType " + name + " is not supported");
  return it->second;
}

}  // namespace

Scan readMetaImage(const fs::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw errorAbout(file, "cannot open for reading");

  std::map<std::string, std::string> fields;
  long long dataOffset = 0;
  bool sawDataFile = false;
  for (std::string line; !sawDataFile && std::getline(in, line);) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) {
      if (trim(line).empty()) continue;
      throw errorAbout(file, "not a MetaImage header (line '" + trim(line).substr(0, 40) + "')");
    }
    const std::string keyName = trim(line.substr(0, eq));
    fields[keyName] = trim(line.substr(eq + 1));
    if (keyName == "ElementDataFile") {  // always the last field: the data follows
      sawDataFile = true;
      dataOffset = (long long)in.tellg();
    }
    if (fields.size() > 200) throw errorAbout(file, "not a MetaImage header (too many fields)");
  }
  if (!sawDataFile) throw errorAbout(file, "not a MetaImage header (no ElementDataFile)");
  auto field = [&](const std::string& name) -> const std::string* {
    const auto it = fields.find(name);
    return it == fields.end() ? nullptr : &it->second;
  };

  const std::string* ndims = field("NDims");
  if (!ndims || (*ndims != "3" && *ndims != "2"))
    throw errorAbout(file, "NDims must be 2 or 3 (found " + (ndims ? *ndims : std::string("none")) + ")");
  const size_t n = *ndims == "3" ? 3 : 2;
  if (!field("DimSize")) throw errorAbout(file, "no DimSize");
  if (!field("ElementType")) throw errorAbout(file, "no ElementType");
  if (const auto* channels = field("ElementNumberOfChannels"); channels && *channels != "1")
    throw errorAbout(file, "has " + *channels + " channels per voxel; voxlens reads scalar volumes");

  auto vec3 = [&](const std::string& name, double fill) {
    std::vector<double> v = parseNumbers(file + ": " + name, *field(name), n);
    v.resize(3, fill);
    return v;
  };
  const auto size = vec3("DimSize", 1.0);
  openvdb::Coord dims;
  for (int a = 0; a < 3; ++a) {
    if (size[size_t(a)] < 1 || size[size_t(a)] > 1e9 || size[size_t(a)] != double(int(size[size_t(a)])))
      throw errorAbout(file, "DimSize must hold positive integers");
    dims[a] = int(size[size_t(a)]);
  }

  VolumeInfo info;
  info.source = file;
  for (const char* name : {"ElementSpacing", "ElementSize"})
    if (field(name)) {
      const auto s = vec3(name, 1.0);
      info.spacing = openvdb::Vec3d(s[0], s[1], s[2]);
      break;
    }
  for (const char* name : {"Offset", "Position", "Origin"})
    if (field(name)) {
      const auto o = vec3(name, 0.0);
      info.origin = openvdb::Vec3d(o[0], o[1], o[2]);
      break;
    }
  for (const char* name : {"TransformMatrix", "Rotation", "Orientation"})
    if (field(name) && n == 3) {
      // Stored axis by axis: the first three numbers are the world direction of i, and so on.
      const auto m = parseNumbers(file + ": " + name, *field(name), 9);
      for (int axis = 0; axis < 3; ++axis)
        for (int row = 0; row < 3; ++row) info.orientation[row][axis] = m[size_t(axis * 3 + row)];
      break;
    }
  // ITK writes MetaImage in its LPS world; a header that names an anatomical orientation says it is one.
  if (field("AnatomicalOrientation")) info.frame = "LPS";
  if (const auto* modality = field("Modality")) info.modality = lower(*modality).find("ct") != std::string::npos ? "CT" : *modality;

  bool msb = false;
  for (const char* name : {"ElementByteOrderMSB", "BinaryDataByteOrderMSB"})
    if (field(name)) msb = lower(*field(name)) == "true";
  const bool compressed = field("CompressedData") && lower(*field("CompressedData")) == "true";

  const std::string& dataFile = *field("ElementDataFile");
  fs::path dataPath = path;
  long long offset = dataOffset;
  if (dataFile == "LIST" || dataFile.find('%') != std::string::npos)
    throw errorAbout(file, "ElementDataFile " + dataFile + " (one file per slice) is not supported");
  if (dataFile != "LOCAL") {
    dataPath = fs::path(dataFile).is_absolute() ? fs::path(dataFile) : path.parent_path() / dataFile;
    offset = 0;
  }
  if (const auto* headerSize = field("HeaderSize"); headerSize && dataFile != "LOCAL")
    offset = parseInteger(file + ": HeaderSize", *headerSize);  // -1: the data ends the file

  return decodePayload(dataPath, dims, metaElementType(file, *field("ElementType")),
                       msb ? Endian::Big : Endian::Little,
                       compressed ? Encoding::Deflate : Encoding::Raw, offset,
                       /*exactSize=*/false, info);
}

}  // namespace voxlens
