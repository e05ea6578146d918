/// @file VdbLayout.h
/// @brief A .vdb file's framing walked before OpenVDB reads it. OpenVDB sizes strings and
/// metadata by the lengths the file declares, zero-filled before it reads them: a damaged grid
/// name length made it fill 2 GB for a 20 KB file (a fuzz finding).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace voxlens::sparse_internal {

/// Walks what OpenVDB 10 reads, in its order: the header, the file's metadata, and each grid's
/// descriptor, compression, metadata, transform and tree (nodes, masks, value chunks and leaf
/// buffers). Every length and count must fit where it stands, and every raw chunk must be the
/// size of its node. Returns the names of the grids whose trees it does not follow (point data
/// and other value types): read their metadata only.
/// @throw Error naming the file, the byte and what it declares, for a file that is not so
/// made; nothing for a file that is not a .vdb at all (OpenVDB says so).
std::vector<std::string> checkVdbLayout(const std::filesystem::path& path);

}  // namespace voxlens::sparse_internal
