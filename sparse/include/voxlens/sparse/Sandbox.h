/// @file Sandbox.h
/// @brief Trial parses of untrusted files in a child process.
///
/// The OpenVDB and GDCM builds we use abort (assertions) or corrupt the heap on some damaged
/// files: seen in tests/ingest/test_robustness.cpp with truncated DICOM and bit-flipped .vdb
/// files. Parsing a file first in a forked child turns such a crash into a clean Error in the
/// parent; only a file the child parsed successfully is then parsed in-process.
/// The fuzz build (VOXLENS_FUZZ) skips the child, so that its targets run this code in-process.
#pragma once

#include <voxlens/sparse/Error.h>

#include <functional>
#include <string>

namespace voxlens {

/// @brief Runs parse() in a forked child. Returns if it succeeded there; throws the child's
/// voxlens::Error message, or Error("<what>: ... the parser crashed") if the child died. A child
/// that has not finished after a minute (and a second per 20 MB of the file `what` names) is
/// killed and the trial made once more: forked from a process whose other threads held locks
/// at that moment, it can wait on one forever.
void trialParseInChild(const std::string& what, const std::function<void()>& parse);

}  // namespace voxlens
