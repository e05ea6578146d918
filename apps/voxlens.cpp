// voxlens: one command-line tool, one subcommand per job (apps/cli/*Command.cpp). Each is a thin
// wrapper over the libraries; every error reaches the user as one line and a non-zero exit.
#include "cli/Command.h"

#include <CLI/CLI.hpp>

#include <csignal>
#include <iostream>

int main(int argc, char** argv) {
  using namespace voxlens::cli;
  std::signal(SIGINT, onInterrupt);
  CLI::App cli{"voxlens: explore volumetric scans without being blinded by occlusion"};
  cli.require_subcommand(1);
  cli.set_version_flag("--version", std::string("voxlens ") + VOXLENS_VERSION);
  std::unique_ptr<Command> commands[] = {ingestCommand(cli), infoCommand(cli), synthCommand(cli), viewCommand(cli),
                                         renderCommand(cli), sliceCommand(cli), meshCommand(cli), selectCommand(cli), serveCommand(cli)};
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return cli.exit(e);
  }
  try {
    for (const auto& command : commands)
      if (*command->app) return command->run();
  } catch (const std::exception& e) {
    std::cerr << "voxlens: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
