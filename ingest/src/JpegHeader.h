// The header of a JPEG stream inside DICOM pixel data, checked before GDCM's JPEG codecs read it.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace voxlens::ingest_internal {

/// @brief Walks the marker segments of a JPEG stream (ITU T.81 B.1) from its start-of-image up to
/// its first scan, and says what in them GDCM's JPEG codecs (IJG libjpeg 8, 12 and 16 bit) cannot
/// take. GDCM asserts on every libjpeg warning raised while it reads a header, except the one that
/// sends a lossless stream to a wider codec; and on colour spaces it does not expect. So the walk
/// refuses what raises those: bytes between segments, a header that ends before its scan, a JFIF
/// version other than 1, an Adobe colour transform libjpeg does not know, and frames of other than
/// 1 or 3 components. It also refuses precisions GDCM has no codec for (8 or 12 bits for DCT
/// processes, 2 to 16 for lossless) and processes it does not decode (hierarchical, arithmetic).
/// Errors libjpeg raises itself (a bad table, a bad length within a segment) are left to it.
/// @param stream a frame's first fragment, starting at its start-of-image marker.
/// @param lastFragment whether the frame's bytes end with this fragment (a header may run on
/// into the next one).
/// @return what is wrong, with the byte offset in the stream; nothing when the header is one
/// GDCM can read.
std::optional<std::string> jpegHeaderProblem(std::string_view stream, bool lastFragment);

}  // namespace voxlens::ingest_internal
