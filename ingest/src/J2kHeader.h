// The header of a JPEG 2000 stream inside DICOM pixel data, checked before GDCM reads it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace voxlens::ingest_internal {

/// Whether a fragment starts a JPEG 2000 stream: a codestream's SOC and SIZ markers, or a JP2
/// file's signature box.
bool startsJ2kStream(std::string_view fragment);

/// @brief Walks a JPEG 2000 stream as GDCM does to tell whether it is lossless, and says where
/// GDCM would read past it. GDCM steps over the boxes of a JP2 file (ISO 15444-1 I.4) to its
/// contiguous codestream, then over the codestream's marker segments (A.2) to the first tile's
/// data (SOD), reading each coding style's (COD) transform on the way; it checks none of the
/// lengths against what is left (a fuzz finding: a damaged segment length sent it reading far
/// past the stream). Errors inside the segments are left to OpenJPEG, which checks them.
/// The image's size as its SIZ marker segment (A.5.1) gives it: the reference grid less its offset.
struct J2kSize {
  std::uint64_t width = 0, height = 0;
};

/// @param stream one fragment, from its first byte: GDCM walks each fragment alone.
/// @param size set to the image's size once the walk has passed the SIZ.
/// @return what is wrong, with the byte offset in the stream; nothing when GDCM can walk it.
std::optional<std::string> j2kHeaderProblem(std::string_view stream, std::optional<J2kSize>& size);

}  // namespace voxlens::ingest_internal
