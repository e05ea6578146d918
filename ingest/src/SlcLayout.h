// The layout of a VolVis SLC file checked before VTK's reader sees it.
#pragma once

#include <filesystem>

namespace voxlens::ingest_internal {

/// @brief The header (magic 11111, dims, 8 bits per voxel, spacing, three skipped fields,
/// compression 0 or 1), the icon (width, height, X, three colour planes) and every slice fit in
/// the file, and every run-length slice decodes to exactly one plane: VTK's reader decodes runs
/// without bounds and would write past its plane.
/// @throw Error naming the file and the part at fault.
void checkSlcLayout(const std::filesystem::path& path);

}  // namespace voxlens::ingest_internal
