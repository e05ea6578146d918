// DICOM element lengths walked before GDCM trusts them: headers are read and values skipped,
// so the walk costs a few reads per element whatever the size of the pixel data.
#include "DicomLayout.h"

#include <voxlens/sparse/Error.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>

namespace voxlens::ingest_internal {

namespace {

constexpr std::uint32_t kUndefinedLength = 0xffffffff;
constexpr std::uint32_t kPixelData = 0x7fe00010;
constexpr std::uint32_t kTransferSyntax = 0x00020010;
constexpr std::uint32_t kItem = 0xfffee000, kSequenceEnd = 0xfffee0dd;

std::string tagText(std::uint32_t tag) {
  char text[16];
  std::snprintf(text, sizeof text, "(%04X,%04X)", unsigned(tag >> 16), unsigned(tag & 0xffff));
  return text;
}

bool isCapital(char c) { return c >= 'A' && c <= 'Z'; }

/// The explicit VRs whose length takes 4 bytes after 2 reserved ones (PS3.5 7.1.2).
bool hasLongLength(const std::string& vr) {
  for (const char* v : {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"})
    if (vr == v) return true;
  return false;
}

class ElementWalk {
 public:
  explicit ElementWalk(const std::filesystem::path& path) : path_(path), in_(path, std::ios::binary) {
    std::error_code ec;
    size_ = std::filesystem::file_size(path, ec);
    if (!in_ || ec) throw errorAbout(path.string(), "cannot be opened");
  }

  void run() {
    // Part 10: a 128-byte preamble and "DICM", then the meta group. Other files start with the
    // meta group or the data set (group 8); explicit VR is told by two capitals after the tag.
    std::uint64_t at = 0;
    bool meta = false;
    if (bytesAt(128, 4) == "DICM") {
      at = 132;
      meta = true;
    } else {
      const std::uint16_t group = u16(0, false);
      if (group != 0x0002 && group != 0x0008) return;  // not DICOM as far as the walk can tell: GDCM decides
      const std::string vr = bytesAt(4, 2);
      explicit_ = vr.size() == 2 && isCapital(vr[0]) && isCapital(vr[1]);
      meta = group == 0x0002;
    }
    bool inFragments = false;  // after an undefined-length Pixel Data: items hold bytes, not elements
    while (at + 8 <= size_) {
      if (meta && u16(at, false) != 0x0002) {  // the meta group is over: the data set's syntax now
        meta = false;
        if (!useTransferSyntax()) return;
      }
      const bool bigEndian = bigEndian_ && !meta;
      const bool explicitVr = explicit_ || meta;
      const std::uint32_t tag = std::uint32_t(u16(at, bigEndian)) << 16 | u16(at + 2, bigEndian);
      if (tag >> 16 == 0xfffe) {  // items and delimiters: no VR, a 4-byte length
        const std::uint32_t length = u32(at + 4, bigEndian);
        at += 8;
        if (tag == kSequenceEnd) inFragments = false;
        if (tag != kItem || length == kUndefinedLength) continue;
        fits(tag, at, length);
        if (inFragments) at += length;  // a fragment's bytes; an item's elements are walked
        continue;
      }
      std::string vr;
      std::uint32_t length = 0;
      std::uint64_t header = 8;
      if (explicitVr) {
        vr = bytesAt(at + 4, 2);
        if (vr.size() != 2 || !isCapital(vr[0]) || !isCapital(vr[1])) {
          if (onlyZerosFrom(at)) return;  // padding after the last element
          throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " at byte " + std::to_string(at) +
                                               " has no valid VR");
        }
        if (hasLongLength(vr)) {
          length = u32(at + 8, bigEndian);
          header = 12;
        } else {
          length = u16(at + 6, bigEndian);
        }
      } else {
        length = u32(at + 4, bigEndian);
      }
      at += header;
      if (length == kUndefinedLength) {
        if (vr == "UN") return;  // its content is implicit VR whatever the syntax (PS3.5 6.2.2)
        inFragments = tag == kPixelData;
        continue;  // a sequence's items, or pixel data's fragments, follow
      }
      fits(tag, at, length);
      if (tag == kTransferSyntax) transferSyntax_ = bytesAt(at, length);
      const bool sequence = vr == "SQ" || (vr.empty() && length >= 8 && u32(at, bigEndian) == kItem);
      if (!sequence) at += length;
    }
  }

 private:
  /// Sets the data set's encoding from the meta group; false where the walk cannot follow it.
  bool useTransferSyntax() {
    std::string uid = transferSyntax_;
    while (!uid.empty() && (uid.back() == '\0' || uid.back() == ' ')) uid.pop_back();
    if (uid == "1.2.840.10008.1.2.1.99") return false;  // deflated: GDCM inflates it
    explicit_ = uid != "1.2.840.10008.1.2";
    bigEndian_ = uid == "1.2.840.10008.1.2.2";
    return true;
  }

  void fits(std::uint32_t tag, std::uint64_t at, std::uint32_t length) const {
    if (at + length <= size_) return;
    const std::string left = std::to_string(size_ > at ? size_ - at : 0);
    if (tag == kPixelData)
      throw errorAbout(path_.string(), "truncated pixel data: " + std::to_string(length) + " bytes declared, " + left +
                                           " left in the file");
    throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " declares " + std::to_string(length) +
                                         " bytes, past the end of the file (" + left + " left)");
  }

  bool onlyZerosFrom(std::uint64_t at) {
    for (; at < size_; at += 4096) {
      const std::string bytes = bytesAt(at, 4096);
      if (bytes.find_first_not_of('\0') != std::string::npos) return false;
    }
    return true;
  }

  std::string bytesAt(std::uint64_t at, std::uint64_t count) {
    if (at >= size_) return {};
    std::string bytes(std::size_t(std::min<std::uint64_t>(count, size_ - at)), '\0');
    in_.seekg(std::streamoff(at));
    in_.read(bytes.data(), std::streamsize(bytes.size()));
    return bytes;
  }
  std::uint32_t number(std::uint64_t at, int size, bool bigEndian) {
    const std::string bytes = bytesAt(at, std::uint64_t(size));
    std::uint32_t value = 0;
    for (int i = 0; i < int(bytes.size()); ++i) {
      const auto byte = std::uint32_t(static_cast<unsigned char>(bytes[std::size_t(i)]));
      value |= byte << (8 * (bigEndian ? size - 1 - i : i));
    }
    return value;
  }
  std::uint16_t u16(std::uint64_t at, bool bigEndian) { return std::uint16_t(number(at, 2, bigEndian)); }
  std::uint32_t u32(std::uint64_t at, bool bigEndian) { return number(at, 4, bigEndian); }

  std::filesystem::path path_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
  bool explicit_ = true, bigEndian_ = false;
  std::string transferSyntax_;
};

}  // namespace

void checkDicomLengths(const std::filesystem::path& path) { ElementWalk(path).run(); }

bool hasDicomPreamble(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[4] = {};
  in.seekg(128);
  return in.read(magic, 4) && std::string(magic, 4) == "DICM";
}

}  // namespace voxlens::ingest_internal
