// Whole small files in memory, gzip-inflated when they start with the gzip magic: the polyline
// and trajectory readers parse from one buffer.
#pragma once

#include <filesystem>
#include <string>

namespace voxlens::ingest_internal {

/// The bytes of path, inflated if gzip-compressed. @throw Error naming the file when it is
/// missing, a folder, empty, corrupt or truncated gzip, or would not fit in half this machine's memory.
std::string readWholeFile(const std::filesystem::path& path);

}  // namespace voxlens::ingest_internal
