// GDCM's walk (gdcmJPEG2000Codec.cxx, parsej2k_imp and parsejp2_imp), step for step, with the
// checks it leaves out.
#include "J2kHeader.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>

namespace voxlens::ingest_internal {

namespace {

constexpr unsigned kSoc = 0xff4f, kSiz = 0xff51, kCod = 0xff52, kEph = 0xff92, kSod = 0xff93, kEoc = 0xffd9;
constexpr std::uint64_t kContiguousCodestream = 0x6a703263;  // 'jp2c'
constexpr std::string_view kJp2Signature("\0\0\0\x0cjP  \r\n\x87\n", 12);

std::uint64_t bigEndian(std::string_view s, std::size_t at, int bytes) {
  std::uint64_t value = 0;
  for (int i = 0; i < bytes; ++i) value = value << 8 | std::uint8_t(s[at + std::size_t(i)]);
  return value;
}

std::string problem(std::size_t at, const std::string& what) { return what + " at byte " + std::to_string(at); }

std::string hex(unsigned marker) {
  char text[8];
  std::snprintf(text, sizeof text, "%04X", marker);
  return text;
}

/// The codestream in [at, end), up to the first tile's data.
std::optional<std::string> codestreamProblem(std::string_view s, std::size_t at, std::size_t end, std::optional<J2kSize>& size) {
  while (at + 2 <= end) {
    const auto marker = unsigned(bigEndian(s, at, 2));
    const std::size_t segment = at;
    at += 2;
    if (marker == kSod) return std::nullopt;
    if (marker == kSoc || marker == kEoc || marker == kEph) continue;  // no length
    if (at + 2 > end) return std::nullopt;
    const std::size_t length = std::size_t(bigEndian(s, at, 2));
    at += 2;
    if (length < 2) return std::nullopt;  // GDCM stops
    if (marker == kCod) {
      if (end - at < 10) return problem(segment, "a coding style (COD) too short for its transform");
      const auto transforms = std::uint8_t(s[at + 4]), wavelet = std::uint8_t(s[at + 9]);
      if (transforms > 1 || wavelet != 1) return std::nullopt;  // GDCM stops: not lossless, or not a value it knows
    }
    if (marker == kSiz && length >= 20 && length - 2 <= end - at)  // Rsiz, then Xsiz, Ysiz, XOsiz, YOsiz
      size = J2kSize{bigEndian(s, at + 2, 4) - std::min(bigEndian(s, at + 10, 4), bigEndian(s, at + 2, 4)),
                     bigEndian(s, at + 6, 4) - std::min(bigEndian(s, at + 14, 4), bigEndian(s, at + 6, 4))};
    if (length - 2 > end - at)
      return problem(segment, "a marker segment " + hex(marker) + " of " + std::to_string(length) + " bytes, past the stream's end (" +
                                  std::to_string(end - at) + " left)");
    at += length - 2;
  }
  return std::nullopt;
}

}  // namespace

bool startsJ2kStream(std::string_view fragment) {
  return (fragment.size() >= 4 && bigEndian(fragment, 0, 2) == kSoc && bigEndian(fragment, 2, 2) == kSiz) ||
         fragment.substr(0, kJp2Signature.size()) == kJp2Signature;
}

std::optional<std::string> j2kHeaderProblem(std::string_view s, std::optional<J2kSize>& size) {
  if (s.substr(0, kJp2Signature.size()) != kJp2Signature) return codestreamProblem(s, 0, s.size(), size);
  for (std::size_t at = 0; at + 8 <= s.size();) {
    const std::size_t box = at;
    std::uint64_t length = bigEndian(s, at, 4);
    const std::uint64_t type = bigEndian(s, at + 4, 4);
    at += 8;
    if (length == 1) {  // a 64-bit length follows, which counts it
      if (at + 8 > s.size()) return problem(box, "a box cut short in its length");
      length = bigEndian(s, at, 8) - 8;
      at += 8;
    }
    if (type == kContiguousCodestream && length == 0) return codestreamProblem(s, at, s.size(), size);  // to the end
    if (length < 8) return problem(box, "a box of " + std::to_string(length) + " bytes, shorter than its header");
    if (length - 8 > s.size() - at) return problem(box, "a box of " + std::to_string(length) + " bytes, past the stream's end");
    if (type == kContiguousCodestream) return codestreamProblem(s, at, at + std::size_t(length - 8), size);
    at += std::size_t(length - 8);
  }
  // GDCM reads on past the stream for the codestream box (it does not count the boxes it skips).
  return problem(s.size(), "no contiguous codestream box before the stream's end");
}

}  // namespace voxlens::ingest_internal
