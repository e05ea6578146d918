// voxlens: one command-line tool, one subcommand per job (apps/cli/*Command.cpp). Each is a thin
// wrapper over the libraries; every error reaches the user as one line and a non-zero exit.
#include "cli/Command.h"

#include <CLI/CLI.hpp>

#include <voxlens/distributed/Distributed.h>

#include <csignal>
#include <iostream>

int main(int argc, char** argv) {
  using namespace voxlens::cli;
  // Under mpirun with more than one process, voxlens render runs distributed; rank 0 alone
  // speaks for the ranks.
  const auto ranks = voxlens::Ranks::joinIfLaunched(argc, argv);
  const bool speaks = !ranks || ranks->rank() == 0;
  std::signal(SIGINT, onInterrupt);
  CLI::App cli{"voxlens: explore volumetric scans without being blinded by occlusion"};
  cli.require_subcommand(1);
  cli.set_version_flag("--version", std::string("voxlens ") + VOXLENS_VERSION);
  std::unique_ptr<Command> commands[] = {ingestCommand(cli, ranks.get()), infoCommand(cli), synthCommand(cli), viewCommand(cli),
                                         renderCommand(cli, ranks.get()), sliceCommand(cli), meshCommand(cli), selectCommand(cli), serveCommand(cli)};
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return speaks ? cli.exit(e) : 1;
  }
  try {
    for (const auto& command : commands)
      if (*command->app) {
        const std::string name = command->app->get_name();
        if (ranks && name != "render" && name != "ingest")
          throw voxlens::Error("voxlens " + name + " runs in one process: under mpirun, only render and ingest --kde are distributed");
        return command->run();
      }
  } catch (const std::exception& e) {
    if (speaks) std::cerr << "voxlens: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
