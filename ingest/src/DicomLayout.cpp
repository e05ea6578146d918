// DICOM element lengths walked before GDCM trusts them: headers are read and values skipped,
// so the walk costs a few reads per element whatever the size of the pixel data.
#include "DicomLayout.h"

#include "J2kHeader.h"
#include "JpegHeader.h"

#include <voxlens/sparse/Error.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <zlib.h>

namespace voxlens::ingest_internal {

namespace {

constexpr std::uint32_t kUndefinedLength = 0xffffffff;
constexpr std::uint32_t kPixelData = 0x7fe00010;
constexpr std::uint32_t kTransferSyntax = 0x00020010;
constexpr std::uint32_t kSamplesPerPixel = 0x00280002;
constexpr std::uint32_t kBitsAllocated = 0x00280100;
constexpr std::uint32_t kRows = 0x00280010, kColumns = 0x00280011;
constexpr std::uint32_t kMediaStorageSopClass = 0x00020002, kSopClass = 0x00080016;
constexpr std::uint32_t kGridFrameOffsets = 0x3004000C;
constexpr const char* kRtDoseStorage = "1.2.840.10008.5.1.4.1.1.481.2";
constexpr std::uint32_t kItem = 0xfffee000, kItemEnd = 0xfffee00d, kSequenceEnd = 0xfffee0dd;
constexpr std::uint64_t kNoEnd = ~std::uint64_t(0);
constexpr std::size_t kMaxInflatedBytes = std::size_t(1) << 30;

std::string tagText(std::uint32_t tag) {
  char text[16];
  std::snprintf(text, sizeof text, "(%04X,%04X)", unsigned(tag >> 16), unsigned(tag & 0xffff));
  return text;
}

/// Bytes as a message shows them: printable ASCII as it is, any other byte as \xNN.
std::string printable(const std::string& bytes) {
  std::string text;
  for (const unsigned char c : bytes) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "\\x%02X", unsigned(c));
    text += c >= 0x20 && c < 0x7f ? std::string(1, char(c)) : std::string(hex);
  }
  return text;
}

/// The value representations DICOM defines (PS3.5 6.2). Another pair of capitals is not one:
/// GDCM reads its length differently from the walk (a 4-byte length from the value's bytes: a
/// "UH" for "UI" once made it zero-fill 800 MB), so the walk could not vouch for the file.
bool isDefinedVr(const std::string& vr) {
  for (const char* v : {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV",
                        "OW", "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"})
    if (vr == v) return true;
  return false;
}

/// The explicit VRs whose length takes 4 bytes after 2 reserved ones (PS3.5 7.1.2).
bool hasLongLength(const std::string& vr) {
  for (const char* v : {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"})
    if (vr == v) return true;
  return false;
}

/// The VR of each element GDCM reads to describe an image (size, sampling, geometry, rescale),
/// through gdcm::Attribute, which asserts when the file's VR is another (a fuzz finding:
/// RescaleSlope as DA).
const std::map<std::uint32_t, const char*> kImageElementVrs = {
    {0x00180050, "DS"}, {0x00180088, "DS"}, {0x00181164, "DS"}, {0x00200013, "IS"}, {0x00200032, "DS"},
    {0x00200037, "DS"}, {0x00280002, "US"}, {0x00280004, "CS"}, {0x00280006, "US"}, {0x00280008, "IS"},
    {0x00280010, "US"}, {0x00280011, "US"}, {0x00280030, "DS"}, {0x00280034, "IS"}, {0x00280100, "US"},
    {0x00280101, "US"}, {0x00280102, "US"}, {0x00280103, "US"}, {0x00281050, "DS"}, {0x00281051, "DS"},
    {0x00281052, "DS"}, {0x00281053, "DS"}, {0x00281054, "LO"}, {0x3004000C, "DS"}, {0x3004000E, "DS"}};

class ElementWalk {
 public:
  explicit ElementWalk(const std::filesystem::path& path) : path_(path), in_(path, std::ios::binary) {
    std::error_code ec;
    size_ = std::filesystem::file_size(path, ec);
    if (!in_ || ec) throw errorAbout(path.string(), "cannot be opened");
  }

  void run() {
    // Part 10: a 128-byte preamble and "DICM", then the meta group. Other files start with the
    // meta group or the data set (group 8); explicit VR is told by a defined VR after the tag.
    std::uint64_t at = 0;
    bool meta = false;
    if (bytesAt(128, 4) == "DICM") {
      at = 132;
      meta = true;
    } else {
      const std::uint16_t group = u16(0, false);
      // GDCM reads on whatever it meets, and allocated a 1.6 GB element of a damaged preamble
      // (a fuzz finding): what the walk cannot tell for DICOM never reaches it.
      if (group != 0x0002 && group != 0x0008)
        throw errorAbout(path_.string(), "not a DICOM file (no DICM after a 128-byte preamble, and no element of group "
                                         "0002 or 0008 at its start)");
      const std::string vr = bytesAt(4, 2);
      explicit_ = isDefinedVr(vr);
      meta = group == 0x0002;
    }
    bool inFragments = false;  // after an undefined-length Pixel Data: items hold bytes, not elements
    // What is being walked, innermost last: the file's data set, then each item entered and each
    // defined-length sequence. Tags ascend within a data set (GDCM's look-ups go wrong
    // otherwise). Whatever a level holds ends by its end, and so by every end around it: GDCM
    // reads an item that claims more into the elements after its sequence and asserts on what it
    // meets there (a fuzz finding). A sequence delimiter ends an undefined-length sequence of the
    // innermost data set: GDCM asserts on one that comes while an item of that sequence is still open.
    struct Level {
      bool sequence;  // a defined-length sequence: it holds items only
      std::uint32_t lastTag;
      std::uint64_t end;  // its own end or an enclosing one, whichever comes first
      int openSequences = 0;  // undefined-length sequences begun in this data set, not yet ended
    };
    std::vector<Level> sets{{false, 0, kNoEnd}};
    const auto enter = [&](bool sequence, std::uint64_t end) { sets.push_back({sequence, 0, std::min(end, sets.back().end)}); };
    while (at + 8 <= size_) {
      if (meta && u16(at, false) != 0x0002) {  // the meta group is over: the data set's syntax now
        meta = false;
        useTransferSyntax(at);
        continue;
      }
      while (sets.size() > 1 && at >= sets.back().end) sets.pop_back();
      const bool bigEndian = bigEndian_ && !meta;
      const bool explicitVr = explicit_ || meta;
      const std::uint32_t tag = std::uint32_t(u16(at, bigEndian)) << 16 | u16(at + 2, bigEndian);
      if (tag >> 16 == 0xfffe) {  // items and delimiters: no VR, a 4-byte length
        const std::uint32_t length = u32(at + 4, bigEndian);
        if (tag != kItem && tag != kItemEnd && tag != kSequenceEnd)  // GDCM asserts on what follows
          throw errorAbout(path_.string(), "damaged DICOM: " + tagText(tag) + " at byte " + std::to_string(at) +
                                               " is neither an item nor a delimiter");
        // A delimiter's length is 0 (PS3.5 7.5). GDCM allocates what one claims after pixel data's
        // fragments as a fragment of its own (a fuzz finding: 4 GB for a 6 KB file).
        if (tag != kItem && length != 0)
          throw errorAbout(path_.string(), std::string("damaged DICOM: the ") + (tag == kItemEnd ? "item" : "sequence") +
                                               " delimiter at byte " + std::to_string(at) + " has length " +
                                               std::to_string(length) + ", where a delimiter's is 0");
        if (tag == kSequenceEnd && !inFragments) {
          if (sets.back().openSequences == 0)
            throw errorAbout(path_.string(), "damaged DICOM: a sequence delimiter at byte " + std::to_string(at) +
                                                 (sets.size() > 1 ? " ends no sequence: an item is still open" : " ends no sequence"));
          --sets.back().openSequences;
        }
        at += 8;
        if (tag == kSequenceEnd) inFragments = false;
        if (tag == kItemEnd && sets.size() > 1 && !sets.back().sequence) sets.pop_back();
        if (tag != kItem) continue;
        if (length != kUndefinedLength) fits(tag, at, length, sets.back().end);
        if (inFragments) {  // a fragment's bytes; an item's elements are walked
          checkJpegFragment(at, length, bigEndian);
          if (fragmentsSeen_++ > 0) checkRleFrame(at, length);  // after the basic offset table
          at += length;
        }
        else enter(false, length == kUndefinedLength ? kNoEnd : at + length);
        continue;
      }
      if (sets.back().sequence)
        throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " at byte " + std::to_string(at) +
                                             " lies in a sequence outside its items");
      if (tag <= sets.back().lastTag)
        throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " at byte " + std::to_string(at) +
                                             " follows " + tagText(sets.back().lastTag) + "; a data set's tags must ascend");
      sets.back().lastTag = tag;
      std::string vr;
      std::uint32_t length = 0;
      std::uint64_t header = 8;
      if (explicitVr) {
        vr = bytesAt(at + 4, 2);
        if (!isDefinedVr(vr))
          throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " at byte " + std::to_string(at) +
                                               " has no VR DICOM defines ('" + printable(vr) + "')");
        const auto image = kImageElementVrs.find(tag);
        if (image != kImageElementVrs.end() && vr != image->second && vr != "UN")
          throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " at byte " + std::to_string(at) + " has VR " +
                                               vr + " where DICOM defines " + image->second);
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
        const bool pixelData = tag == kPixelData && (vr == "OB" || vr == "OW");
        if (!vr.empty() && vr != "SQ" && !pixelData)  // GDCM asserts on the others (OB elsewhere: a fuzz finding)
          throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " (" + vr +
                                               ") has an undefined length, which only sequences and pixel data may have");
        inFragments = tag == kPixelData;
        fragmentsSeen_ = 0;
        imagePixels_ = sets.size() == 1;
        if (!inFragments) ++sets.back().openSequences;
        continue;  // a sequence's items, or pixel data's fragments, follow
      }
      fits(tag, at, length, sets.back().end);
      if (tag == kTransferSyntax) transferSyntax_ = bytesAt(at, length);
      if (tag == kSamplesPerPixel && length == 2) {  // GDCM asserts on any other count (a fuzz finding)
        const std::uint16_t samples = u16(at, bigEndian);
        if (samples != 1 && samples != 3 && samples != 4)
          throw errorAbout(path_.string(), "damaged DICOM: SamplesPerPixel " + std::to_string(samples) +
                                               " is not 1, 3 or 4, the counts DICOM allows");
        if (rle_ && samples == 4)  // GDCM's RLE decoder asserts on it
          throw errorAbout(path_.string(), "damaged DICOM: SamplesPerPixel 4 in RLE Lossless, which GDCM decodes for 1 or 3");
      }
      if (tag == kBitsAllocated && length == 2) checkCodecBits(u16(at, bigEndian));
      if ((tag == kRows || tag == kColumns) && length == 2 && sets.size() == 1) (tag == kRows ? rows_ : columns_) = u16(at, bigEndian);
      if (tag == kMediaStorageSopClass || tag == kSopClass) rtDose_ = rtDose_ || trimmed(bytesAt(at, length)) == kRtDoseStorage;
      checkImageNumbers(tag, at, length);
      const bool sequence = vr == "SQ" || (vr.empty() && length >= 8 && u32(at, bigEndian) == kItem);
      if (sequence) enter(true, at + length);
      else at += length;
    }
    // GDCM reads a meta group on to the next group, and asserts where the file ends first (a
    // fuzz finding: a file cut after its meta group's third element).
    if (meta)
      throw errorAbout(path_.string(), "damaged DICOM: the file ends inside its meta group (0002), before any data set");
    if (at < size_)  // GDCM asserts on a partial element header, zeros included
      throw errorAbout(path_.string(), "damaged DICOM: " + std::to_string(size_ - at) + " stray bytes after the last element");
    // GDCM asserts on an undefined-length item, sequence or pixel data the file ends in (a fuzz finding).
    while (sets.size() > 1 && at >= sets.back().end) sets.pop_back();
    const bool open = inFragments || sets.size() > 1 ||
                      std::any_of(sets.begin(), sets.end(), [](const Level& level) { return level.openSequences > 0; });
    if (open)
      throw errorAbout(path_.string(), "damaged DICOM: the file ends inside an item, sequence or pixel data of undefined "
                                       "length, before its delimiter");
  }

 private:
  /// Sets the data set's encoding from the meta group, which ends at `at` (for a deflated data
  /// set, 0 afterwards: its walk starts in the inflated bytes).
  void useTransferSyntax(std::uint64_t& at) {
    const std::string uid = trimmed(transferSyntax_);
    if (uid == "1.2.840.10008.1.2.1.99") {  // deflated explicit VR little endian: walked inflated
      inflateDataSet(at);
      at = 0;
    }
    explicit_ = uid != "1.2.840.10008.1.2";
    bigEndian_ = uid == "1.2.840.10008.1.2.2";
    jpegProcess_ = isJpegProcessSyntax(uid);
    rle_ = uid == "1.2.840.10008.1.2.5";
    j2k_ = uid.size() == 22 && uid.rfind("1.2.840.10008.1.2.4.9", 0) == 0;  // .90 to .93, JPEG 2000
  }

  /// The JPEG processes' syntaxes (1.2.840.10008.1.2.4.50 to .70), whose frames GDCM reads with
  /// libjpeg; JPEG-LS and JPEG 2000 (.80 and up) have codecs of their own.
  static bool isJpegProcessSyntax(const std::string& uid) {
    const std::string prefix = "1.2.840.10008.1.2.4.";
    if (uid.rfind(prefix, 0) != 0 || uid.size() != prefix.size() + 2) return false;
    const std::string process = uid.substr(prefix.size());
    return process >= "50" && process <= "70";
  }

  /// The sample sizes GDCM's codecs decode: its JPEG codecs 8, 12 and 16 bits (it sets up none for
  /// more and asserts: a fuzz finding, 24 bits in JPEG lossless); its RLE decoder asserts on
  /// other than 8, 16 or 32.
  void checkCodecBits(std::uint16_t bits) const {
    if (jpegProcess_ && bits > 16)
      throw errorAbout(path_.string(), "damaged DICOM: BitsAllocated " + std::to_string(bits) +
                                           " in a JPEG transfer syntax, whose samples have at most 16 bits");
    if (rle_ && bits != 8 && bits != 16 && bits != 32)
      throw errorAbout(path_.string(), "damaged DICOM: BitsAllocated " + std::to_string(bits) +
                                           " in RLE Lossless, which GDCM decodes for 8, 16 or 32");
  }

  /// The decimal and integer strings (DS, IS) GDCM parses to describe an image hold the
  /// characters DICOM allows them (PS3.5 6.2), NUL padding included: a value that does not parse
  /// leaves GDCM fewer numbers than it reads (a fuzz finding: an RT dose's first frame offset
  /// damaged, and GDCM asserted). An RT dose's spacing between frames is its first two offsets.
  void checkImageNumbers(std::uint32_t tag, std::uint64_t at, std::uint32_t length) {
    const auto image = kImageElementVrs.find(tag);
    if (image == kImageElementVrs.end()) return;
    const std::string vr = image->second;
    if (vr != "DS" && vr != "IS") return;
    const std::string value = bytesAt(at, length);
    // The decimal repertoire for IS too: "1.0" for an instance number is seen in real files.
    const std::string allowed("0123456789+-.Ee \\\0", 18);
    if (value.find_first_not_of(allowed) != std::string::npos)
      throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " (" + vr + ") at byte " + std::to_string(at) +
                                           " holds '" + printable(value.substr(0, 64)) + "', which is no list of numbers");
    if (tag == kGridFrameOffsets && rtDose_ && std::count(value.begin(), value.end(), '\\') == 0)
      throw errorAbout(path_.string(), "damaged DICOM: the RT dose's GridFrameOffsetVector (3004,000C) at byte " + std::to_string(at) +
                                           " holds one offset; GDCM reads the spacing between frames from the first two");
  }

  static std::string trimmed(std::string uid) {
    while (!uid.empty() && (uid.back() == '\0' || uid.back() == ' ')) uid.pop_back();
    return uid;
  }

  /// A fragment that starts a JPEG frame (with its start-of-image) has its header walked: GDCM's
  /// codecs assert on what libjpeg only warns about (JpegHeader.h).
  /// So is one that starts a JPEG 2000 stream: GDCM walks its lengths unchecked (J2kHeader.h).
  void checkJpegFragment(std::uint64_t at, std::uint32_t length, bool bigEndian) {
    std::optional<std::string> problem;
    if (jpegProcess_ && length >= 2 && bytesAt(at, 2) == "\xff\xd8") {
      const std::uint32_t next = std::uint32_t(u16(at + length, bigEndian)) << 16 | u16(at + length + 2, bigEndian);
      problem = jpegHeaderProblem(bytesAt(at, length), next != kItem);
    } else if (j2k_ && startsJ2kStream(bytesAt(at, std::min<std::uint32_t>(length, 12)))) {
      std::optional<J2kSize> size;
      problem = j2kHeaderProblem(bytesAt(at, length), size);
      // GDCM decodes a frame of another size than the image's into its buffer, and frees what it
      // did not allocate (a fuzz finding: the stream's width damaged from 64 into 320).
      if (!problem && size && imagePixels_ && rows_ && columns_ && (size->width != *columns_ || size->height != *rows_))
        problem = "a frame of " + std::to_string(size->width) + " x " + std::to_string(size->height) + " where Columns x Rows say " +
                  std::to_string(*columns_) + " x " + std::to_string(*rows_);
    }
    if (problem)
      throw errorAbout(path_.string(), "damaged DICOM: the JPEG" + std::string(jpegProcess_ ? "" : " 2000") +
                                           " stream of the pixel data fragment at byte " + std::to_string(at) + " has " + *problem);
  }

  /// An RLE Lossless frame starts with a header of 16 little-endian words (PS3.5 G.5): 1 to 15
  /// segments, then their offsets, the first 64, ascending within the frame. GDCM indexes and
  /// divides by the count unchecked (a fuzz finding: a count of 65538, and GDCM crashed).
  void checkRleFrame(std::uint64_t at, std::uint32_t length) {
    if (!rle_) return;
    const auto refuse = [&](const std::string& what) {
      return errorAbout(path_.string(), "damaged DICOM: the RLE frame at byte " + std::to_string(at) + " has " + what);
    };
    if (length < 64) throw refuse("a header of " + std::to_string(length) + " bytes, not 64");
    const std::uint32_t segments = u32(at, false);
    if (segments < 1 || segments > 15) throw refuse(std::to_string(segments) + " segments (RLE has 1 to 15)");
    std::uint32_t previous = 0;
    for (std::uint32_t i = 0; i < segments; ++i) {
      const std::uint32_t offset = u32(at + 4 + 4 * i, false);
      if ((i == 0 && offset != 64) || offset <= previous || offset >= length)
        throw refuse("segment " + std::to_string(i + 1) + " at offset " + std::to_string(offset) +
                     " (the first at 64, each after the one before, within the frame's " + std::to_string(length) + " bytes)");
      previous = offset;
    }
  }

  /// `length` bytes from `at` must end by `end` (that of the item or sequence that holds them)
  /// and by the file's end.
  void fits(std::uint32_t tag, std::uint64_t at, std::uint32_t length, std::uint64_t end) const {
    if (end < size_ && at + length > end)
      throw errorAbout(path_.string(), "damaged DICOM: " + std::string(tag == kItem ? "item " : "element ") + tagText(tag) +
                                           " declares " + std::to_string(length) + " bytes from byte " + std::to_string(at) +
                                           ", past the end of the item or sequence that holds it (byte " +
                                           std::to_string(end) + ")");
    if (at + length <= size_) return;
    const std::string left = std::to_string(size_ > at ? size_ - at : 0);
    if (tag == kPixelData)
      throw errorAbout(path_.string(), "truncated pixel data: " + std::to_string(length) + " bytes declared, " + left +
                                           " left in the file");
    throw errorAbout(path_.string(), "damaged DICOM: element " + tagText(tag) + " declares " + std::to_string(length) +
                                         " bytes, past the end of the file (" + left + " left)");
  }

  /// Replaces the file's bytes from `at` on by the raw deflate stream they hold, inflated.
  void inflateDataSet(std::uint64_t at) {
    const std::string deflated = bytesAt(at, size_ - at);
    z_stream zs{};
    if (inflateInit2(&zs, -15) != Z_OK) throw errorAbout(path_.string(), "cannot start zlib");
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(deflated.data()));
    zs.avail_in = uInt(deflated.size());
    std::string inflated;
    char chunk[1 << 16];
    int status = Z_OK;
    while (status == Z_OK) {
      zs.next_out = reinterpret_cast<Bytef*>(chunk);
      zs.avail_out = sizeof chunk;
      status = inflate(&zs, Z_NO_FLUSH);
      inflated.append(chunk, sizeof chunk - zs.avail_out);
      if (inflated.size() > kMaxInflatedBytes) status = Z_MEM_ERROR;
    }
    inflateEnd(&zs);
    if (status != Z_STREAM_END)
      throw errorAbout(path_.string(), inflated.size() > kMaxInflatedBytes
                                           ? "damaged DICOM: its deflated data set inflates past 1 GiB"
                                           : "damaged DICOM: its deflated data set does not inflate (zlib " +
                                                 std::string(zs.msg ? zs.msg : "stream ends early") + ")");
    memory_ = std::move(inflated);
    size_ = memory_->size();
  }

  std::string bytesAt(std::uint64_t at, std::uint64_t count) {
    if (at >= size_) return {};
    std::string bytes(std::size_t(std::min<std::uint64_t>(count, size_ - at)), '\0');
    if (memory_) return memory_->substr(std::size_t(at), bytes.size());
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
  bool jpegProcess_ = false;  // the data set's pixel data is in a JPEG process libjpeg decodes
  bool rtDose_ = false;       // an RT dose, by its meta group's or its data set's SOP class
  bool rle_ = false;          // the data set's pixel data is RLE Lossless
  bool j2k_ = false;          // or JPEG 2000
  bool imagePixels_ = false;  // the pixel data being walked is the image's, not an icon's
  std::optional<std::uint16_t> rows_, columns_;  // the image's, from the data set (not its items)
  int fragmentsSeen_ = 0;     // of the pixel data being walked, the basic offset table first
  std::string transferSyntax_;
  std::optional<std::string> memory_;  // an inflated data set, walked in place of the file
};

}  // namespace

void checkDicomLayout(const std::filesystem::path& path) { ElementWalk(path).run(); }

bool startsLikeDicom(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char head[132] = {};
  if (!in.read(head, sizeof head)) in.clear();
  const auto group = std::uint16_t(std::uint8_t(head[0]) | std::uint8_t(head[1]) << 8);
  return std::string(head + 128, 4) == "DICM" || group == 0x0002 || group == 0x0008;
}

}  // namespace voxlens::ingest_internal
