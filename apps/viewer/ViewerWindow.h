/// @file ViewerWindow.h
/// @brief `voxlens view`: the lens viewer's window (GLFW + Dear ImGui over OpenGL), showing
/// frames of the CPU raycaster rendered on a background thread.
#pragma once

#include <filesystem>

namespace voxlens {

struct ViewerOptions {
  std::filesystem::path file;        ///< .vdb, or a scan ingest reads
  int width = 1280, height = 720;    ///< main view, pixels
  std::filesystem::path replay;      ///< events to replay instead of waiting for input
  std::filesystem::path record;      ///< where to save the events of this session
  std::filesystem::path screenshot;  ///< PNG of the window at the first full frame after the replay (if any)
  std::filesystem::path stateOut;    ///< JSON of the session state at exit
  bool exitAfter = false;            ///< leave at the first full frame after the replay (if any) and the screenshot
  bool sessions = true;              ///< reopen and autosave the session beside the data (not in replays)
  std::string view;                  ///< the opening patient view (Camera::opening); "" for the default
};

/// Whether a path names a saved session (FILE.voxlens.json) rather than a scan.
bool isSessionFile(const std::filesystem::path& path);

/// Opens the window and runs until it is closed (or, with exitAfter, until the first full frame
/// after the replay, if any, is shown).
/// @throw Error for files it cannot read and when no display is available.
int runViewer(const ViewerOptions& options);

}  // namespace voxlens
