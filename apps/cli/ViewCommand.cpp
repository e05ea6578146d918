// voxlens view: the interactive lens viewer.
#include "Command.h"
#include "ViewerWindow.h"

#include <CLI/CLI.hpp>

#include <sstream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// The options and the job of `voxlens view`.
class ViewCommand final : public Command {
 public:
  explicit ViewCommand(CLI::App& cli) {
    viewCmd = cli.add_subcommand("view", "The interactive lens viewer (a window; under xvfb-run without a display)");
    viewCmd->add_option("file", viewer.file, ".vdb volume, a scan ingest reads, or a saved FILE.voxlens.json session")->required();
    viewCmd->add_option("--size", viewSize, "main view WIDTHxHEIGHT")->capture_default_str();
    viewCmd->add_option("--replay", viewer.replay, "replay the input events of a JSON script");
    viewCmd->add_option("--record", viewer.record, "save this session's input events as a JSON script");
    viewCmd->add_option("--screenshot", viewer.screenshot, "PNG of the window at the first full frame (after any replay)");
    viewCmd->add_option("--state", viewer.stateOut, "JSON of the session state at exit");
    viewCmd->add_flag("--exit-after", viewer.exitAfter, "leave at the first full frame (after any replay and screenshot)");
    viewCmd->add_flag("--fresh", freshSession, "neither reopen nor save the session beside the data");
    viewCmd->add_option("--view", viewer.view, "anterior|posterior|left|right|superior|inferior: the opening view of a patient "
                                               "(scans in a patient frame open anterior, head up; a reopened session keeps its own)");
    app = viewCmd;
  }

  int run() override {
    std::tie(viewer.width, viewer.height) = parseImageSize(viewSize);
    viewer.sessions = !freshSession;
    if (freshSession && isSessionFile(viewer.file))
      throw Error(viewer.file.string() + ": a saved session cannot be opened --fresh; open its scan to start afresh");
    std::vector<fs::path> viewInputs{viewer.file};
    if (!viewer.replay.empty()) viewInputs.push_back(viewer.replay);
    for (const fs::path& out : {viewer.screenshot, viewer.stateOut, viewer.record})
      if (!out.empty()) refuseBadOutput(out, viewInputs);
    return runViewer(viewer);
  }

 private:
  CLI::App* viewCmd = nullptr;
  ViewerOptions viewer;
  std::string viewSize = "1280x720";
  bool freshSession = false;
};

}  // namespace

std::unique_ptr<Command> viewCommand(CLI::App& cli) { return std::make_unique<ViewCommand>(cli); }

}  // namespace voxlens::cli
