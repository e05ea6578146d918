// voxlens info: the facts of a .vdb, or of this machine (--system).
#include "Command.h"

#include <CLI/CLI.hpp>
#include <iostream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// The options and the job of `voxlens info`.
class InfoCommand final : public Command {
 public:
  explicit InfoCommand(CLI::App& cli) {
    infoCmd = cli.add_subcommand("info", "Print the facts of a .vdb volume, or of this machine (--system)");
    infoFile = infoCmd->add_option("file", infoPath, ".vdb file");
    infoCmd->add_flag("--system", systemInfo, "the raycast kernel's SIMD targets on this machine, and the one in use")
        ->excludes(infoFile);
    app = infoCmd;
  }

  int run() override {
    if (systemInfo) {
      printSystem(std::cout);
    } else {
      if (infoPath.empty()) throw Error("info: give a .vdb file, or --system");
      printInfo(infoPath, std::cout);
    }
    return 0;
  }

 private:
  CLI::App* infoCmd = nullptr;
  fs::path infoPath;
  bool systemInfo = false;
  CLI::Option* infoFile = nullptr;
};

}  // namespace

std::unique_ptr<Command> infoCommand(CLI::App& cli) { return std::make_unique<InfoCommand>(cli); }

}  // namespace voxlens::cli
