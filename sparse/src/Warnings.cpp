#include <voxlens/sparse/Warnings.h>

#include <cstdio>
#include <unistd.h>

namespace voxlens {

Warnings stderrWarnings(bool quiet) {
  if (quiet) return {};
  // On a terminal a progress bar may be half drawn on the current line: clear it first.
  const char* clearLine = ::isatty(STDERR_FILENO) ? "\r\x1b[K" : "";
  return [clearLine](const std::string& line) { std::fprintf(stderr, "%svoxlens: warning: %s\n", clearLine, line.c_str()); };
}

}  // namespace voxlens
