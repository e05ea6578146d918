/// @file Error.h
/// @brief The one exception type voxlens libraries throw for bad input.
///
/// Libraries never exit or print: they throw voxlens::Error with a one-line message that names
/// the file (or argument) and the problem, and apps/ decides what the user sees.
#pragma once

#include <stdexcept>
#include <string>

namespace voxlens {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// "<what>: <problem>", the shape of every user-facing error.
inline Error errorAbout(const std::string& what, const std::string& problem) {
  return Error(what + ": " + problem);
}

}  // namespace voxlens
