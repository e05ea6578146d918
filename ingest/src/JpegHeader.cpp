// JPEG marker segments up to the first scan (ITU T.81 B.1.1): a marker is 0xFF, any number of
// 0xFF fill bytes, then its code; all but the standalone markers carry a 2-byte big-endian length
// that counts itself.
#include "JpegHeader.h"

#include <cstdint>
#include <cstdio>

namespace voxlens::ingest_internal {

namespace {

constexpr unsigned kSoi = 0xd8, kEoi = 0xd9, kSos = 0xda, kApp0 = 0xe0, kApp14 = 0xee;

std::string hex(unsigned marker) {
  char text[8];
  std::snprintf(text, sizeof text, "FF%02X", marker);
  return text;
}

bool isStandalone(unsigned marker) { return marker == 0x01 || (marker >= 0xd0 && marker <= 0xd7); }

/// Start-of-frame markers: C0..CF but for DHT (C4), JPG (C8) and DAC (CC).
bool isStartOfFrame(unsigned marker) {
  return marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
}

/// Baseline, extended, progressive and lossless: the processes GDCM's codecs decode.
bool isDecodedProcess(unsigned marker) { return marker <= 0xc3; }

class HeaderWalk {
 public:
  HeaderWalk(std::string_view stream, bool lastFragment) : s_(stream), last_(lastFragment) {}

  std::optional<std::string> run() {
    std::size_t at = 2;  // after the start-of-image
    bool sawFrame = false;
    for (;;) {
      if (at >= s_.size()) return endsEarly(at);
      if (byte(at) != 0xff) {
        std::size_t stray = at;
        while (stray < s_.size() && byte(stray) != 0xff) ++stray;
        return problem(at, std::to_string(stray - at) + " stray bytes before a marker");
      }
      while (at < s_.size() && byte(at) == 0xff) ++at;  // fill bytes
      if (at >= s_.size()) return endsEarly(at);
      const unsigned marker = byte(at);
      const std::size_t segment = at - 1;
      ++at;
      if (marker == 0x00) return problem(segment, "a stuffed zero where a marker belongs");
      if (isStandalone(marker)) continue;
      if (marker == kSoi) return problem(segment, "a second start of image");
      if (marker == kEoi) return problem(segment, "an end of image before any scan");
      if (at + 2 > s_.size()) return endsEarly(at);
      const std::size_t length = std::size_t(byte(at)) << 8 | byte(at + 1);
      if (length < 2) return problem(segment, "marker " + hex(marker) + " of length " + std::to_string(length));
      if (at + length > s_.size()) return endsEarly(at + length);
      const std::string_view data = s_.substr(at + 2, length - 2);
      if (isStartOfFrame(marker)) {
        if (sawFrame) return problem(segment, "a second start of frame");
        sawFrame = true;
        if (auto frameProblem = checkFrame(marker, data, segment)) return frameProblem;
      } else if (marker == kApp0 && data.size() >= 14 && data.substr(0, 5) == std::string_view("JFIF\0", 5)) {
        sawJfif_ = true;
        if (std::uint8_t(data[5]) != 1)  // libjpeg warns, and GDCM asserts
          return problem(segment, "JFIF version " + std::to_string(std::uint8_t(data[5])) + " (libjpeg reads 1)");
      } else if (marker == kApp14 && data.size() >= 12 && data.substr(0, 5) == "Adobe") {
        adobeTransform_ = std::uint8_t(data[11]);
      } else if (marker == kSos) {
        if (!sawFrame) return problem(segment, "a scan before any start of frame");
        return checkColour(segment);
      }
      at += length;
    }
  }

 private:
  std::optional<std::string> checkFrame(unsigned marker, std::string_view data, std::size_t segment) {
    if (!isDecodedProcess(marker))
      return problem(segment, "a hierarchical or arithmetic-coded frame (" + hex(marker) + "), which GDCM does not decode");
    if (data.size() < 6) return problem(segment, "a start of frame of " + std::to_string(data.size()) + " bytes");
    const int precision = std::uint8_t(data[0]);
    const int rows = std::uint8_t(data[1]) << 8 | std::uint8_t(data[2]);
    const int columns = std::uint8_t(data[3]) << 8 | std::uint8_t(data[4]);
    components_ = std::uint8_t(data[5]);
    const bool lossless = marker == 0xc3;
    if (lossless ? precision < 2 || precision > 16 : precision != 8 && precision != 12)
      return problem(segment, std::to_string(precision) + "-bit samples in a " + (lossless ? "lossless frame (2 to 16 bits)" : "DCT frame (8 or 12 bits)"));
    if (rows == 0 || columns == 0)
      return problem(segment, "a frame of " + std::to_string(columns) + " x " + std::to_string(rows) + " samples");
    if (components_ != 1 && components_ != 3)
      return problem(segment, std::to_string(components_) + " components (DICOM's JPEG frames have 1 or 3)");
    if (data.size() != 6 + 3 * std::size_t(components_))
      return problem(segment, "a start of frame of " + std::to_string(data.size()) + " bytes for " +
                                  std::to_string(components_) + " components");
    for (int c = 0; c < components_; ++c) {
      const int sampling = std::uint8_t(data[7 + 3 * std::size_t(c)]);
      if (sampling >> 4 < 1 || sampling >> 4 > 4 || (sampling & 15) < 1 || (sampling & 15) > 4)
        return problem(segment, "a component with sampling factors outside 1 to 4");
    }
    return std::nullopt;
  }

  /// libjpeg takes the colour space of 3 components from JFIF, else from an Adobe marker's
  /// transform (0 RGB, 1 YCbCr), and warns at any other transform.
  std::optional<std::string> checkColour(std::size_t segment) const {
    if (components_ == 3 && !sawJfif_ && adobeTransform_ && *adobeTransform_ > 1)
      return problem(segment, "Adobe colour transform " + std::to_string(*adobeTransform_) + ", which libjpeg does not know");
    return std::nullopt;
  }

  /// A header cut short: libjpeg warns at the end of its data (and GDCM asserts), unless the
  /// frame goes on in a fragment of its own.
  std::optional<std::string> endsEarly(std::size_t at) const {
    if (!last_) return std::nullopt;
    return problem(std::min(at, s_.size()), "no scan before its end");
  }

  std::optional<std::string> problem(std::size_t at, const std::string& what) const {
    return what + " at byte " + std::to_string(at);
  }

  unsigned byte(std::size_t at) const { return std::uint8_t(s_[at]); }

  std::string_view s_;
  bool last_;
  bool sawJfif_ = false;
  std::optional<int> adobeTransform_;
  int components_ = 0;
};

}  // namespace

std::optional<std::string> jpegHeaderProblem(std::string_view stream, bool lastFragment) {
  return HeaderWalk(stream, lastFragment).run();
}

}  // namespace voxlens::ingest_internal
