/// @file Progress.h
/// @brief How long jobs report how far they are, and how they are cancelled.
#pragma once

#include <functional>

namespace voxlens {

/// Called by a long job with the fraction done (0..1), from the calling thread, between parts of
/// its work. It may throw voxlens::Error to cancel the job (the CLI does at Ctrl+C), which then
/// leaves nothing behind: no output is written before the job ends.
using Progress = std::function<void(double fraction)>;

}  // namespace voxlens
