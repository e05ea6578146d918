// The binary layout of a legacy VTK file checked before VTK's reader sees it.
#pragma once

#include <filesystem>

namespace voxlens::ingest_internal {

/// @brief For BINARY legacy files: every declared array (points, cells, attributes, fields) fits
/// in the bytes that follow it, and cell arrays are consistent (counts add up, point ids exist).
/// ASCII files pass unchecked. @throw Error naming the file and the section at fault.
void checkLegacyVtkLayout(const std::filesystem::path& path);

}  // namespace voxlens::ingest_internal
