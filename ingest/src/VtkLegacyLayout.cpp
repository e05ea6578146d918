// A check of a legacy VTK file's binary layout before VTK reads it. VTK 9.1's legacy readers
// accept truncated binary arrays without a word (the missing values are left as they were
// allocated) and crash on cell arrays whose counts or point ids were damaged.
#include "VtkLegacyLayout.h"

#include "Payload.h"
#include "TextFile.h"

#include <voxlens/sparse/Error.h>

#include <cctype>
#include <cstring>
#include <iomanip>
#include <map>
#include <sstream>

namespace voxlens::ingest_internal {

namespace {

std::size_t vtkTypeSize(const std::string& file, const std::string& type) {
  static const std::map<std::string, std::size_t> sizes = {
      {"bit", 0}, {"unsigned_char", 1}, {"char", 1}, {"signed_char", 1}, {"unsigned_short", 2}, {"short", 2},
      {"unsigned_int", 4}, {"int", 4}, {"unsigned_long", 8}, {"long", 8}, {"float", 4}, {"double", 8},
      {"vtkidtype", 8}, {"vtktypeint64", 8}, {"vtktypeuint64", 8}, {"vtktypeint32", 4}, {"vtktypeuint32", 4}};
  const auto it = sizes.find(lower(type));
  if (it == sizes.end() || it->second == 0) {
    std::string shown;
    for (char c : type.substr(0, 32)) shown += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
    throw errorAbout(file, "VTK data type '" + shown + "' is not supported");
  }
  return it->second;
}

/// The section a keyword names as VTK's legacy readers take it: by its first letters, so that
/// "field" followed by binary garbage up to the next space is FIELD to them (a fuzz finding:
/// its header then crashed vtkStructuredPointsReader). Another word is returned as it is.
std::string sectionNamed(const std::string& word) {
  for (const char* section : {"metadata", "points", "vertices", "lines", "polygons", "triangle_strips", "cells", "cell_types",
                              "point_data", "cell_data", "scalars", "vectors", "normals", "tensors", "texture_coordinates",
                              "color_scalars", "lookup_table", "field"})
    if (word.rfind(section, 0) == 0) return section;
  return word;
}

/// Walks the sections of a BINARY legacy file, skipping each array after checking it fits.
class LayoutWalker {
 public:
  LayoutWalker(std::string file, std::string bytes) : file_(std::move(file)), bytes_(std::move(bytes)) {}

  void run() {
    const std::string version = line();
    if (version.rfind("# vtk DataFile Version", 0) != 0) throw errorAbout(file_, "not a VTK legacy file");
    line();  // the title
    std::string encoding;
    while (encoding.empty() && at_ < bytes_.size()) encoding = trim(line());
    // VTK takes any line that starts with "binary" for BINARY (a fuzz finding: "BINARY" and two
    // stray bytes crashed it unchecked); ASCII files are parsed as text, and VTK reports what it
    // cannot parse.
    if (lower(encoding).rfind("binary", 0) != 0) return;
    const bool offsetsAndConnectivity = std::strtod(version.c_str() + 22, nullptr) >= 5.0;
    std::uint64_t points = 0, count = 0;
    while (at_ < bytes_.size()) {
      std::istringstream words(line());
      std::string keyword;
      if (!(words >> keyword)) continue;
      keyword = sectionNamed(lower(keyword));
      if (keyword == "metadata") return;  // text blocks VTK skips itself; nothing binary is checked past them
      if (keyword == "points") {
        std::string type;
        words >> points >> type;
        skipArray("POINTS", points, 3, vtkTypeSize(file_, type));
      } else if (keyword == "vertices" || keyword == "lines" || keyword == "polygons" || keyword == "triangle_strips" ||
                 keyword == "cells") {
        std::uint64_t cells = 0, size = 0;
        words >> cells >> size;
        std::string section = keyword;
        for (char& c : section) c = char(std::toupper(static_cast<unsigned char>(c)));
        if (offsetsAndConnectivity) checkOffsetCells(section, cells, size, points);
        else checkCountedCells(section, cells, size, points);
      } else if (keyword == "cell_types") {
        std::uint64_t cells = 0;
        words >> cells;
        skipArray("CELL_TYPES", cells, 1, 4);
      } else if (keyword == "point_data" || keyword == "cell_data") {
        words >> count;
      } else if (keyword == "scalars") {
        std::string name, type;
        int components = 1;
        words >> name >> type;
        if (!(words >> components)) components = 1;
        const std::string table = line();  // LOOKUP_TABLE name
        if (lower(table).rfind("lookup_table", 0) != 0) throw errorAbout(file_, "SCALARS without a LOOKUP_TABLE line");
        skipArray("SCALARS", count, std::uint64_t(std::max(components, 1)), vtkTypeSize(file_, type));
      } else if (keyword == "vectors" || keyword == "normals") {
        std::string name, type;
        words >> name >> type;
        skipArray("VECTORS", count, 3, vtkTypeSize(file_, type));
      } else if (keyword == "tensors") {
        std::string name, type;
        words >> name >> type;
        skipArray("TENSORS", count, 9, vtkTypeSize(file_, type));
      } else if (keyword == "texture_coordinates") {
        std::string name, type;
        std::uint64_t dims = 0;
        words >> name >> dims >> type;
        skipArray("TEXTURE_COORDINATES", count, dims, vtkTypeSize(file_, type));
      } else if (keyword == "color_scalars") {
        std::string name;
        std::uint64_t components = 0;
        words >> name >> components;
        skipArray("COLOR_SCALARS", count, components, 1);
      } else if (keyword == "lookup_table") {
        std::string name;
        std::uint64_t entries = 0;
        words >> name >> entries;
        skipArray("LOOKUP_TABLE", entries, 4, 1);
      } else if (keyword == "field") {
        std::string name;
        int arrays = -1;
        if (!(words >> name >> arrays) || arrays < 0) throw errorAbout(file_, "FIELD header is malformed (expected FIELD NAME ARRAYS)");
        for (int a = 0; a < arrays; ++a) {
          std::istringstream array(line());
          std::string arrayName, type;
          std::uint64_t components = 0, tuples = 0;
          if (!(array >> arrayName >> components >> tuples >> type)) throw errorAbout(file_, "FIELD array header is malformed");
          skipArray("FIELD array " + arrayName, tuples, components, vtkTypeSize(file_, type));
        }
      }
      // Everything else (DATASET, DIMENSIONS, SPACING, ORIGIN, ...) is a line of text.
    }
  }

 private:
  std::string line() {
    const auto end = bytes_.find('\n', at_);
    const std::string text = bytes_.substr(at_, end == std::string::npos ? std::string::npos : end - at_);
    at_ = end == std::string::npos ? bytes_.size() : end + 1;
    return text;
  }

  const char* take(const std::string& what, std::uint64_t n, std::uint64_t width, std::size_t size) {
    const long double need = (long double)n * (long double)width * (long double)size;
    const std::size_t left = bytes_.size() - at_;
    if (need > (long double)left) {
      std::ostringstream bytes;  // as digits: a damaged count can need more bytes than 64 bits hold
      bytes << std::fixed << std::setprecision(0) << need;
      throw errorAbout(file_, "truncated: " + what + " needs " + bytes.str() + " bytes, " + std::to_string(left) + " are left");
    }
    const char* data = bytes_.data() + at_;
    at_ += std::size_t(need);
    return data;
  }

  void skipArray(const std::string& what, std::uint64_t n, std::uint64_t width, std::size_t size) {
    take(what, n, width, size);
  }

  static std::uint64_t bigEndian(const char* p, std::size_t size) {
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < size; ++i) v = (v << 8) | static_cast<unsigned char>(p[i]);
    return v;
  }

  /// Version <= 4.2: each cell is its point count then its ids, all int32.
  void checkCountedCells(const std::string& what, std::uint64_t cells, std::uint64_t size, std::uint64_t points) {
    const char* data = take(what, size, 1, 4);
    std::uint64_t i = 0, seen = 0;
    while (i < size) {
      const std::uint64_t n = bigEndian(data + 4 * i, 4);
      if (n > size - i - 1) throw errorAbout(file_, what + " cell " + std::to_string(seen + 1) + " runs past the cell array");
      for (std::uint64_t k = 1; k <= n; ++k)
        if (bigEndian(data + 4 * (i + k), 4) >= points)
          throw errorAbout(file_, what + " cell " + std::to_string(seen + 1) + " refers to a point beyond the " +
                                      std::to_string(points) + " points");
      i += n + 1;
      ++seen;
    }
    if (seen != cells)
      throw errorAbout(file_, what + " declares " + std::to_string(cells) + " cells, its array holds " + std::to_string(seen));
  }

  /// Version 5: OFFSETS (cells + 1 entries) and CONNECTIVITY (size ids).
  void checkOffsetCells(const std::string& what, std::uint64_t offsetCount, std::uint64_t size, std::uint64_t points) {
    auto typed = [&](const char* section) {
      std::istringstream words(line());
      std::string keyword, type;
      words >> keyword >> type;
      if (lower(keyword) != section) throw errorAbout(file_, what + " lacks its " + std::string(section) + " array");
      return vtkTypeSize(file_, type);
    };
    const std::size_t offsetSize = typed("offsets");
    const char* offsets = take(what + " OFFSETS", offsetCount, 1, offsetSize);
    std::uint64_t previous = 0;
    for (std::uint64_t i = 0; i < offsetCount; ++i) {
      const std::uint64_t o = bigEndian(offsets + offsetSize * i, offsetSize);
      if (o < previous || o > size) throw errorAbout(file_, what + " offsets are not increasing within the connectivity");
      previous = o;
    }
    if (at_ < bytes_.size() && bytes_[at_] == '\n') ++at_;
    const std::size_t idSize = typed("connectivity");
    const char* ids = take(what + " CONNECTIVITY", size, 1, idSize);
    for (std::uint64_t i = 0; i < size; ++i)
      if (bigEndian(ids + idSize * i, idSize) >= points)
        throw errorAbout(file_, what + " refers to a point beyond the " + std::to_string(points) + " points");
  }

  std::string file_, bytes_;
  std::size_t at_ = 0;
};

}  // namespace

void checkLegacyVtkLayout(const std::filesystem::path& path) {
  LayoutWalker(path.string(), readWholeFile(path)).run();
}

}  // namespace voxlens::ingest_internal
