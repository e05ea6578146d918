/// @file Warnings.h
/// @brief How jobs tell the user what did not stop them.
#pragma once

#include <functional>
#include <string>

namespace voxlens {

/// Called with one line, naming the file it concerns, for what a job did or met that the user
/// should know but that did not stop it: a correction it made (a gantry tilt resampled away), or
/// what a library said of a file (GDCM's JPEG decoder on an odd stream). The CLI prints each
/// line as "voxlens: warning: LINE"; -q silences them. An empty function drops them.
using Warnings = std::function<void(const std::string& line)>;

/// Warnings printed to stderr as "voxlens: warning: LINE" (over any progress bar drawn there),
/// or dropped when quiet.
Warnings stderrWarnings(bool quiet);

}  // namespace voxlens
