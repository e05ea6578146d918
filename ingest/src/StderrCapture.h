/// @file StderrCapture.h
/// @brief What a library prints straight to stderr, caught so that it reaches the user as
/// voxlens warnings instead (libjpeg inside GDCM prints its complaints with fprintf).
#pragma once

#include <cstdio>
#include <string>
#include <vector>

namespace voxlens::ingest_internal {

/// While it lives, file descriptor 2 writes to a temporary file; lines() restores stderr and
/// returns what was written, one entry per line. Descriptor 2 is the process's: readers hold a
/// capture only around their own single-threaded library calls. A child process forked meanwhile
/// writes into the capture too.
class StderrCapture {
 public:
  StderrCapture();
  ~StderrCapture();
  StderrCapture(const StderrCapture&) = delete;
  StderrCapture& operator=(const StderrCapture&) = delete;

  /// Ends the capture (once) and returns the non-empty lines written during it, the first 64.
  std::vector<std::string> lines();

 private:
  void restore();
  std::FILE* file_ = nullptr;
  int saved_ = -1;
};

}  // namespace voxlens::ingest_internal
