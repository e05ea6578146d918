// What every fuzz target shares: the input as a file (the readers read paths, as users give
// them), and the rule that a damaged input may only end in voxlens::Error. Any other exception,
// a crash, a hang or a leak is a finding.
#pragma once

#include <voxlens/sparse/Error.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace voxlens::fuzz {

/// A temporary path of this process's own (two runs of a target may share the machine: one
/// run's input must not change under the other's reader), removed when the process exits.
inline std::filesystem::path ownTemporary(const std::string& stem, const std::string& extension = "") {
  struct Removal {
    std::vector<std::filesystem::path> paths;
    ~Removal() {
      std::error_code ignored;
      for (const auto& path : paths) std::filesystem::remove_all(path, ignored);
    }
  };
  static Removal removal;
  const auto path = std::filesystem::temp_directory_path() / (stem + "-" + std::to_string(::getpid()) + extension);
  if (std::find(removal.paths.begin(), removal.paths.end(), path) == removal.paths.end()) removal.paths.push_back(path);
  return path;
}

/// The input written to this process's temporary file `stem` + `extension` (the readers choose
/// by the extension), reused for every input.
inline std::filesystem::path asFile(const std::uint8_t* data, std::size_t size, const std::string& stem, const std::string& extension) {
  const auto path = ownTemporary(stem, extension);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

/// Runs a read; a clean refusal (voxlens::Error) is an expected outcome of damaged input.
template <typename Read>
void expectReadOrError(Read&& read) {
  try {
    read();
  } catch (const Error&) {
  }
}

}  // namespace voxlens::fuzz
