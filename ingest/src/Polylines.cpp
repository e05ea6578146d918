// Polyline readers: TrackVis, MRtrix, VTK polydata and flow fields (traced with VTK), and the
// generic filter. Trajectories live in Trajectories.cpp.
#include <voxlens/ingest/Polylines.h>

#include "Payload.h"
#include "TextFile.h"
#include "VtkErrors.h"
#include "Streamlines.h"
#include "VtkLegacyLayout.h"

#include <vtkCellArray.h>
#include <vtkDataSet.h>
#include <vtkGenericDataObjectReader.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataReader.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;
using openvdb::Vec3d;
using openvdb::Vec3f;

void PolylineSet::add(const std::vector<Vec3f>& polyline, int tag) {
  points.insert(points.end(), polyline.begin(), polyline.end());
  starts.push_back(points.size());
  if (!tags.empty() || tag != 0) {
    tags.resize(count() - 1, 0);
    tags.push_back(tag);
  }
}

double PolylineSet::length(std::size_t i) const {
  double sum = 0.0;
  const Vec3f* p = begin(i);
  for (std::size_t s = 1; s < size(i); ++s) sum += (p[s] - p[s - 1]).length();
  return sum;
}

double PolylineSet::totalLength() const {
  double sum = 0.0;
  for (std::size_t i = 0; i < count(); ++i) sum += length(i);
  return sum;
}

openvdb::BBoxd PolylineSet::bounds() const {
  openvdb::BBoxd box;  // starts inverted: empty
  for (const Vec3f& p : points) box.expand(Vec3d(p));
  return box;
}

PolylineSet filterPolylines(const PolylineSet& set, const PolylineFilter& filter) {
  PolylineSet kept;
  kept.lengthUnit = set.lengthUnit;
  kept.source = set.source;
  kept.attributes = set.attributes;
  std::size_t tooShort = 0, outside = 0;
  for (std::size_t i = 0; i < set.count(); ++i) {
    if (set.length(i) < filter.minLength) { ++tooShort; continue; }
    const Vec3f* p = set.begin(i);
    if (filter.bounds && !std::all_of(p, p + set.size(i), [&](const Vec3f& q) { return filter.bounds->isInside(Vec3d(q)); })) {
      ++outside;
      continue;
    }
    kept.add(std::vector<Vec3f>(p, p + set.size(i)), set.tags.empty() ? 0 : set.tags[i]);
  }
  if (!set.tags.empty()) kept.tags.resize(kept.count(), 0);
  if (filter.minLength > 0.0) kept.attributes["dropped_shorter_than_min_length"] = std::to_string(tooShort);
  if (filter.bounds) kept.attributes["dropped_outside_bounds"] = std::to_string(outside);
  return kept;
}

namespace {

/// @throw Error naming the first non-finite point.
void checkFinite(const PolylineSet& set) {
  for (std::size_t i = 0; i < set.count(); ++i)
    for (std::size_t s = 0; s < set.size(i); ++s) {
      const Vec3f& p = set.begin(i)[s];
      if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z()))
        throw errorAbout(set.source, "polyline " + std::to_string(i + 1) + " point " + std::to_string(s + 1) +
                                         " has a coordinate that is NaN or infinite");
    }
}

template <typename T>
T readValue(const std::string& bytes, std::size_t at, bool swap) {
  T value;
  std::memcpy(&value, bytes.data() + at, sizeof(T));
  if (swap) {
    auto* b = reinterpret_cast<unsigned char*>(&value);
    std::reverse(b, b + sizeof(T));
  }
  return value;
}

/// World axis (0 = R/L, 1 = A/P, 2 = S/I) and sign of an axis code letter; axis -1 if unknown.
std::pair<int, int> axisCode(char c) {
  switch (std::toupper(static_cast<unsigned char>(c))) {
    case 'R': return {0, 1};
    case 'L': return {0, -1};
    case 'A': return {1, 1};
    case 'P': return {1, -1};
    case 'S': return {2, 1};
    case 'I': return {2, -1};
    default: return {-1, 0};
  }
}

}  // namespace

PolylineSet readTrackVis(const fs::path& path) {
  const std::string file = path.string();
  const std::string bytes = readWholeFile(path);
  constexpr std::size_t kHeader = 1000;
  if (bytes.size() < kHeader || std::memcmp(bytes.data(), "TRACK", 5) != 0)
    throw errorAbout(file, "not a TrackVis file (no 'TRACK' header of 1000 bytes)");
  const bool swap = readValue<std::int32_t>(bytes, 996, false) != 1000;
  if (readValue<std::int32_t>(bytes, 996, swap) != 1000)
    throw errorAbout(file, "TrackVis header size is not 1000 in either byte order");
  int dims[3];
  Vec3d voxelSize;
  for (int a = 0; a < 3; ++a) {
    dims[a] = readValue<std::int16_t>(bytes, 6 + 2 * std::size_t(a), swap);
    voxelSize[a] = readValue<float>(bytes, 12 + 4 * std::size_t(a), swap);
    if (!(voxelSize[a] > 0.0) || !std::isfinite(voxelSize[a]))
      throw errorAbout(file, "TrackVis voxel size " + std::to_string(voxelSize[a]) + " is not positive");
  }
  const int scalars = readValue<std::int16_t>(bytes, 36, swap);
  const int properties = readValue<std::int16_t>(bytes, 238, swap);
  if (scalars < 0 || scalars > 10 || properties < 0 || properties > 10)
    throw errorAbout(file, "TrackVis header counts " + std::to_string(scalars) + " scalars and " +
                               std::to_string(properties) + " properties (0..10 allowed)");
  openvdb::Mat4d voxelToRas;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) voxelToRas[r][c] = readValue<float>(bytes, 440 + 4 * std::size_t(4 * r + c), swap);
  if (voxelToRas[3][3] == 0.0) voxelToRas = openvdb::Mat4d::identity();  // version 1 files leave it empty
  std::string voxelOrder(bytes.data() + 948, 3);
  if (voxelOrder[0] == '\0') voxelOrder = "LPS";  // TrackVis' default, as nibabel assumes
  const std::int32_t declared = readValue<std::int32_t>(bytes, 988, swap);

  // voxmm -> voxel index (centres at integers), flipped where the voxel order disagrees with
  // the matrix' own axes, then through the matrix: nibabel's trackvis-to-rasmm affine.
  int flipOf[3], target[3];
  for (int a = 0; a < 3; ++a) {
    const auto [world, sign] = axisCode(voxelOrder[size_t(a)]);
    if (world < 0) throw errorAbout(file, "TrackVis voxel order '" + voxelOrder + "' is not made of R/L, A/P, S/I");
    target[a] = -1;
    for (int j = 0; j < 3; ++j) {
      int best = 0;
      for (int w = 1; w < 3; ++w)
        if (std::abs(voxelToRas[w][j]) > std::abs(voxelToRas[best][j])) best = w;
      if (best == world) {
        target[a] = j;
        flipOf[a] = (voxelToRas[best][j] < 0.0 ? -1 : 1) != sign;
      }
    }
    if (target[a] < 0) throw errorAbout(file, "TrackVis voxel order '" + voxelOrder + "' does not match vox_to_ras");
  }
  auto toRas = [&](const float* p) {
    Vec3d index;
    for (int a = 0; a < 3; ++a) {
      const double v = double(p[a]) / voxelSize[a] - 0.5;
      index[target[a]] = flipOf[a] ? double(dims[a] - 1) - v : v;
    }
    const openvdb::Vec4d ras = voxelToRas * openvdb::Vec4d(index.x(), index.y(), index.z(), 1.0);
    return Vec3f(float(ras[0]), float(ras[1]), float(ras[2]));
  };

  PolylineSet set;
  set.source = file;
  set.attributes["frame"] = "RAS+ mm (TrackVis vox_to_ras, voxel order " + voxelOrder + ")";
  const std::size_t pointFloats = 3 + std::size_t(scalars);
  std::vector<Vec3f> line;
  std::vector<float> raw(pointFloats);
  for (std::size_t at = kHeader; at < bytes.size();) {
    const std::size_t track = set.count() + 1;
    if (bytes.size() - at < 4) throw errorAbout(file, "truncated: track " + std::to_string(track) + " has no point count");
    const std::int32_t n = readValue<std::int32_t>(bytes, at, swap);
    at += 4;
    const std::size_t need = (std::size_t(std::max(n, 0)) * pointFloats + std::size_t(properties)) * 4;
    if (n <= 0) throw errorAbout(file, "track " + std::to_string(track) + " has " + std::to_string(n) + " points");
    if (bytes.size() - at < need)
      throw errorAbout(file, "truncated: track " + std::to_string(track) + " needs " + std::to_string(need) +
                                 " bytes, " + std::to_string(bytes.size() - at) + " are left");
    line.resize(std::size_t(n));
    for (std::int32_t i = 0; i < n; ++i) {
      for (std::size_t f = 0; f < pointFloats; ++f) raw[f] = readValue<float>(bytes, at + 4 * f, swap);
      at += 4 * pointFloats;
      line[std::size_t(i)] = toRas(raw.data());
    }
    at += 4 * std::size_t(properties);
    set.add(line);
  }
  if (set.count() == 0) throw errorAbout(file, "TrackVis file holds no tracks");
  if (declared != 0 && std::size_t(declared) != set.count())
    throw errorAbout(file, "header declares " + std::to_string(declared) + " tracks, the file holds " +
                               std::to_string(set.count()));
  checkFinite(set);
  return set;
}

PolylineSet readTck(const fs::path& path) {
  const std::string file = path.string();
  const std::string bytes = readWholeFile(path);
  if (bytes.rfind("mrtrix tracks", 0) != 0) throw errorAbout(file, "not an MRtrix .tck file (no 'mrtrix tracks' line)");
  const auto end = bytes.find("\nEND\n");
  if (end == std::string::npos) throw errorAbout(file, "MRtrix header has no END line");
  std::map<std::string, std::string> header;
  std::istringstream lines(bytes.substr(0, end));
  for (std::string text; std::getline(lines, text);) {
    const auto colon = text.find(':');
    if (colon != std::string::npos) header[trim(text.substr(0, colon))] = trim(text.substr(colon + 1));
  }
  const std::string datatype = header["datatype"];
  if (datatype != "Float32LE" && datatype != "Float32BE" && datatype != "Float64LE" && datatype != "Float64BE")
    throw errorAbout(file, "MRtrix datatype '" + datatype + "' is not Float32LE/BE or Float64LE/BE");
  const std::string where = header["file"];
  if (where.rfind(". ", 0) != 0) throw errorAbout(file, "MRtrix 'file:' entry '" + where + "' is not '. OFFSET'");
  char* stop = nullptr;
  const unsigned long long offset = std::strtoull(where.c_str() + 2, &stop, 10);
  if (*stop != '\0' || offset < end + 5 || offset > bytes.size())
    throw errorAbout(file, "MRtrix data offset '" + where.substr(2) + "' lies outside the file");
  const bool doubles = datatype.rfind("Float64", 0) == 0;
  const bool swap = (datatype.back() == 'E' && datatype[datatype.size() - 2] == 'B');  // this machine is little-endian
  const std::size_t width = doubles ? 8 : 4;

  PolylineSet set;
  set.source = file;
  set.attributes["frame"] = "scanner RAS+ mm (MRtrix)";
  std::vector<Vec3f> line;
  bool finished = false;
  for (std::size_t at = offset; at + 3 * width <= bytes.size(); at += 3 * width) {
    double p[3];
    for (int a = 0; a < 3; ++a)
      p[a] = doubles ? readValue<double>(bytes, at + width * std::size_t(a), swap)
                     : double(readValue<float>(bytes, at + width * std::size_t(a), swap));
    if (std::isinf(p[0]) && std::isinf(p[1]) && std::isinf(p[2])) { finished = true; break; }
    if (std::isnan(p[0]) && std::isnan(p[1]) && std::isnan(p[2])) {
      if (!line.empty()) set.add(line);
      line.clear();
      continue;
    }
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw errorAbout(file, "track " + std::to_string(set.count() + 1) + " has a coordinate that is NaN or infinite");
    line.emplace_back(float(p[0]), float(p[1]), float(p[2]));
  }
  if (!finished) throw errorAbout(file, "truncated: the track data has no end marker");
  if (!line.empty()) throw errorAbout(file, "truncated: the last track has no separator");
  if (set.count() == 0) throw errorAbout(file, "MRtrix file holds no tracks");
  if (header.count("count")) {
    const std::string declared = header["count"];
    char* last = nullptr;
    const unsigned long long value = std::strtoull(declared.c_str(), &last, 10);
    if (*last != '\0' || value != set.count())
      throw errorAbout(file, "header declares " + declared + " tracks, the file holds " + std::to_string(set.count()));
  }
  return set;
}

/// The lines of a polydata as polylines (polylines of one point are left out).
PolylineSet ingest_internal::linesOf(vtkPolyData* data, const std::string& file) {
  PolylineSet set;
  set.source = file;
  vtkCellArray* lines = data->GetLines();
  if (!lines || lines->GetNumberOfCells() == 0) throw errorAbout(file, "VTK polydata holds no lines");
  vtkPoints* points = data->GetPoints();
  vtkNew<vtkIdList> ids;
  std::vector<Vec3f> line;
  for (lines->InitTraversal(); lines->GetNextCell(ids);) {
    line.clear();
    for (vtkIdType k = 0; k < ids->GetNumberOfIds(); ++k) {
      const vtkIdType id = ids->GetId(k);
      if (id < 0 || id >= points->GetNumberOfPoints())
        throw errorAbout(file, "a line refers to point " + std::to_string(id) + " of " +
                                   std::to_string(points->GetNumberOfPoints()));
      double p[3];
      points->GetPoint(id, p);
      line.emplace_back(float(p[0]), float(p[1]), float(p[2]));
    }
    if (line.size() >= 2) set.add(line);
  }
  if (set.count() == 0) throw errorAbout(file, "VTK polydata holds no line with two or more points");
  checkFinite(set);
  return set;
}

PolylineSet readVtkPolylines(const fs::path& path, const StreamlineSeeding& seeding) {
  const std::string file = path.string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw errorAbout(file, "no such file");
  if (fs::file_size(path, ec) == 0) throw errorAbout(file, "is empty");
  vtkObject::GlobalWarningDisplayOff();
  if (lower(path.extension().string()) == ".vtp") {
    vtkNew<vtkXMLPolyDataReader> reader;
    if (!reader->CanReadFile(file.c_str())) throw errorAbout(file, "not a VTK XML PolyData file");
    reader->SetFileName(file.c_str());
    updateOrThrow(file, "VTK cannot read it", reader);
    return linesOf(reader->GetOutput(), file);
  }
  vtkNew<vtkGenericDataObjectReader> reader;
  reader->SetFileName(file.c_str());
  if (!reader->OpenVTKFile() || !reader->ReadHeader()) throw errorAbout(file, "not a VTK legacy file");
  reader->CloseVTKFile();
  checkLegacyVtkLayout(path);
  reader->ReadAllVectorsOn();
  updateOrThrow(file, "VTK cannot read it", reader);
  if (auto* poly = vtkPolyData::SafeDownCast(reader->GetOutput())) return linesOf(poly, file);
  auto* field = vtkDataSet::SafeDownCast(reader->GetOutput());
  if (!field || field->GetNumberOfPoints() == 0) throw errorAbout(file, "VTK file holds neither lines nor a vector field");
  return traceStreamlines(field, file, seeding);
}

namespace {

/// The lower-case extension under an optional ".gz": "tracts.TRK.gz" -> ".trk".
std::string extensionUnderGzip(const fs::path& path) {
  std::string name = lower(path.filename().string());
  if (name.size() > 3 && name.compare(name.size() - 3, 3, ".gz") == 0) name.resize(name.size() - 3);
  return fs::path(name).extension().string();
}

}  // namespace

bool isPolylineFile(const fs::path& path) {
  const std::string ext = extensionUnderGzip(path);
  return ext == ".trk" || ext == ".tck" || ext == ".trx" || ext == ".vtp" || ext == ".csv" || ext == ".json";
}

PolylineSet withoutOutlierPoints(const PolylineSet& set) {
  std::vector<float> segments;
  for (std::size_t i = 0; i < set.count(); ++i)
    for (std::size_t s = 1; s < set.size(i); ++s) segments.push_back((set.begin(i)[s] - set.begin(i)[s - 1]).length());
  if (segments.empty()) return set;
  std::nth_element(segments.begin(), segments.begin() + std::ptrdiff_t(segments.size() / 2), segments.end());
  const double tooFar = 1000.0 * std::max(double(segments[segments.size() / 2]), 1e-30);
  PolylineSet kept = set;
  kept.points.clear();
  kept.starts = {0};
  kept.tags.clear();
  std::size_t dropped = 0;
  std::vector<Vec3f> line;
  for (std::size_t i = 0; i < set.count(); ++i) {
    const Vec3f* p = set.begin(i);
    const std::size_t n = set.size(i);
    const auto far = [&](std::size_t a, std::size_t b) { return double((p[a] - p[b]).length()) > tooFar; };
    line.clear();
    for (std::size_t s = 0; s < n; ++s) {
      const bool outlier = n > 1 && (s == 0 ? far(0, 1) && (n == 2 || !far(1, 2))
                                     : s + 1 == n ? far(s, s - 1) && (n == 2 || !far(s - 1, s - 2))
                                                  : far(s, s - 1) && far(s, s + 1) && !far(s - 1, s + 1));
      if (outlier) ++dropped;
      else line.push_back(p[s]);
    }
    if (line.size() >= 2) kept.add(line, set.tags.empty() ? 0 : set.tags[i]);
  }
  if (!set.tags.empty()) kept.tags.resize(kept.count(), 0);
  if (dropped > 0) kept.attributes["dropped_outlier_points"] = std::to_string(dropped);
  return kept;
}

PolylineSet readPolylines(const fs::path& path, const PolylineReadOptions& options) {
  const std::string ext = extensionUnderGzip(path);
  if (ext == ".trk") return withoutOutlierPoints(readTrackVis(path));
  if (ext == ".tck") return withoutOutlierPoints(readTck(path));
  if (ext == ".trx") return withoutOutlierPoints(readTrx(path));
  if (ext == ".vtk" || ext == ".vtp") return withoutOutlierPoints(readVtkPolylines(path, options.seeding));
  if (ext == ".csv" || ext == ".json") return withoutOutlierPoints(readTrajectories(path, options.trajectories));
  throw errorAbout(path.string(), "not a polyline format voxlens reads (.vtk, .vtp, .trk, .tck, .trx, .csv, .json; .gz of .trk, .csv, .json)");
}

}  // namespace voxlens
