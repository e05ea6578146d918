// SLC files are read by VTK's vtkSLCReader, which trusts every size and run in the file; this
// walks the same layout first (numbers as its fscanf reads them) and decodes nothing twice.
#include "SlcLayout.h"

#include <voxlens/sparse/Error.h>

#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace voxlens::ingest_internal {

namespace {

/// A cursor over the file's bytes that reads what fscanf's "%d", "%lf" and " X" read.
class SlcCursor {
 public:
  SlcCursor(std::string bytes, std::string file) : bytes_(std::move(bytes)), file_(std::move(file)) {}

  long integer(const char* what) {
    const std::string token = number(what);
    char* end = nullptr;
    const long value = std::strtol(token.c_str(), &end, 10);
    if (*end != '\0') refuse(std::string(what) + " '" + token + "' is not an integer");
    return value;
  }
  double real(const char* what) {
    const std::string token = number(what);
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (*end != '\0') refuse(std::string(what) + " '" + token + "' is not a number");
    return value;
  }
  /// Whitespace, then the letter X that ends a size before binary data.
  void marker(const char* what) {
    skipSpace();
    if (at_ >= bytes_.size() || bytes_[at_] != 'X') refuse(std::string("no X after the ") + what);
    ++at_;
  }
  /// The next `count` bytes (the caller reads them through data()).
  std::size_t take(std::size_t count, const std::string& what) {
    if (count > bytes_.size() - at_) refuse(what + " needs " + std::to_string(count) + " bytes, " + std::to_string(bytes_.size() - at_) + " are left (truncated?)");
    const std::size_t start = at_;
    at_ += count;
    return start;
  }
  const unsigned char* data(std::size_t start) const { return reinterpret_cast<const unsigned char*>(bytes_.data()) + start; }
  [[noreturn]] void refuse(const std::string& why) const { throw errorAbout(file_, "SLC " + why); }

 private:
  void skipSpace() {
    while (at_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[at_]))) ++at_;
  }
  std::string number(const char* what) {
    skipSpace();
    const std::size_t start = at_;
    while (at_ < bytes_.size() && (std::isalnum(static_cast<unsigned char>(bytes_[at_])) || bytes_[at_] == '.' ||
                                   bytes_[at_] == '-' || bytes_[at_] == '+') && bytes_[at_] != 'X')
      ++at_;
    if (at_ == start) refuse(std::string("header ends before its ") + what);
    return bytes_.substr(start, at_ - start);
  }

  std::string bytes_, file_;
  std::size_t at_ = 0;
};

}  // namespace

void checkSlcLayout(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw errorAbout(path.string(), "cannot open");
  SlcCursor slc(std::string(std::istreambuf_iterator<char>(in), {}), path.string());
  if (slc.integer("magic number") != 11111) slc.refuse("magic number is not 11111");
  long dims[3];
  for (long& d : dims) {
    d = slc.integer("dimensions");
    if (d < 1 || d > 8192) slc.refuse("dimension " + std::to_string(d) + " is out of range [1, 8192]");
  }
  if (double(dims[0]) * double(dims[1]) * double(dims[2]) > 4294967296.0) slc.refuse("volume of more than 2^32 voxels");
  if (slc.integer("bits per voxel") != 8) slc.refuse("voxels must be 8 bits (VTK reads no other)");
  for (int axis = 0; axis < 3; ++axis) slc.real("spacing");
  for (const char* skipped : {"unit type", "data origin", "data modification"}) slc.integer(skipped);
  const long compression = slc.integer("compression");
  if (compression != 0 && compression != 1) slc.refuse("compression " + std::to_string(compression) + " is neither 0 (none) nor 1 (run-length)");
  const long iconWidth = slc.integer("icon width"), iconHeight = slc.integer("icon height");
  if (iconWidth < 0 || iconHeight < 0 || iconWidth > 8192 || iconHeight > 8192) slc.refuse("icon size is out of range");
  slc.marker("icon size");
  slc.take(std::size_t(3 * iconWidth * iconHeight), "the icon");
  const std::size_t plane = std::size_t(dims[0]) * std::size_t(dims[1]);
  for (long z = 0; z < dims[2]; ++z) {
    const std::string slice = "slice " + std::to_string(z);
    if (compression == 0) {
      slc.take(plane, slice);
      continue;
    }
    const long size = slc.integer("compressed slice size");
    if (size < 1) slc.refuse(slice + " has a compressed size of " + std::to_string(size));
    slc.marker("compressed slice size");
    const unsigned char* run = slc.data(slc.take(std::size_t(size), slice));
    const unsigned char* end = run + size;
    // Runs: a count byte (0 ends the slice); with the high bit, that many literal bytes follow,
    // else one byte repeated that many times.
    std::size_t decoded = 0;
    while (run < end && (*run & 0x7f) != 0) {
      const std::size_t count = *run & 0x7f;
      const std::size_t follows = (*run & 0x80) ? count : 1;
      ++run;
      if (follows > std::size_t(end - run)) slc.refuse(slice + " has a run past its compressed bytes");
      run += follows;
      decoded += count;
      if (decoded > plane) slc.refuse(slice + " decodes to more than its " + std::to_string(plane) + " voxels");
    }
    if (decoded != plane) slc.refuse(slice + " decodes to " + std::to_string(decoded) + " of its " + std::to_string(plane) + " voxels");
  }
}

}  // namespace voxlens::ingest_internal
