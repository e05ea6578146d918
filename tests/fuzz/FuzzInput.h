// What every fuzz target shares: the input as a file (the readers read paths, as users give
// them), and the rule that a damaged input may only end in voxlens::Error. Any other exception,
// a crash, a hang or a leak is a finding.
#pragma once

#include <voxlens/sparse/Error.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace voxlens::fuzz {

/// The input written to the temporary file `name`, one per fuzz target (two may run at once),
/// reused for every input and by every run; the readers choose by its extension.
inline std::filesystem::path asFile(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const auto path = std::filesystem::temp_directory_path() / name;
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
