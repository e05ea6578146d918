/// @file Payload.h
/// @brief Decoding of a scan's voxel payload, shared by the raw, MetaImage and NRRD readers.
#pragma once

#include <voxlens/ingest/Ingest.h>

#include <string>

namespace voxlens::ingest_internal {

enum class Encoding { Raw, Deflate /* gzip or zlib stream */, Ascii };

/// @brief Reads a dims x type array stored at offset in path.
/// @param offset bytes to skip; negative means the array ends the file (MetaImage HeaderSize -1).
/// @param exactSize whether bytes left after the array are an error (raw files: the user's dims
///        must explain the whole file).
Scan decodePayload(const std::filesystem::path& path, const openvdb::Coord& dims, ScalarType type,
                   Endian endian, Encoding encoding, long long offset, bool exactSize,
                   VolumeInfo info);

/// Whitespace-trimmed copy.
std::string trim(const std::string& s);
/// Lower-case copy.
std::string lower(std::string s);
/// Parses exactly n numbers from text (separators: spaces, commas, parentheses). @throw Error.
std::vector<double> parseNumbers(const std::string& what, const std::string& text, size_t n);
/// Parses one integer (of magnitude below 2^53). @throw Error naming `what`.
long long parseInteger(const std::string& what, const std::string& text);

}  // namespace voxlens::ingest_internal
