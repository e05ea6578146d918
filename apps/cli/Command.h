// The voxlens CLI: one subcommand per job, each a class in its own file that adds its options to
// CLI11 and, once they are parsed, runs its job as library calls. What they share is below.
#pragma once

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Progress.h>
#include <voxlens/sparse/Volume.h>

#include <csignal>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace voxlens {
class Ranks;
}

namespace voxlens::cli {

/// A subcommand: made with the CLI's App (it adds itself and its options), run when parsing chose it.
class Command {
 public:
  virtual ~Command() = default;
  /// Runs the job; returns the process' exit status. Errors are thrown as voxlens::Error.
  virtual int run() = 0;
  CLI::App* app = nullptr;  ///< the subcommand; true when the command line chose it
};

/// `ranks`: the MPI ranks this process works among (mpirun), or none.
std::unique_ptr<Command> ingestCommand(CLI::App& cli, const Ranks* ranks);
std::unique_ptr<Command> infoCommand(CLI::App& cli);
std::unique_ptr<Command> synthCommand(CLI::App& cli);
std::unique_ptr<Command> viewCommand(CLI::App& cli);
std::unique_ptr<Command> renderCommand(CLI::App& cli, const Ranks* ranks);
std::unique_ptr<Command> sliceCommand(CLI::App& cli);
std::unique_ptr<Command> meshCommand(CLI::App& cli);
std::unique_ptr<Command> selectCommand(CLI::App& cli);
std::unique_ptr<Command> serveCommand(CLI::App& cli);

/// Refuses, before any work, an output path that is one of the inputs (voxlens never writes
/// over a scan) or whose folder does not exist (said at the start, not after the job).
void refuseBadOutput(const std::filesystem::path& output, const std::vector<std::filesystem::path>& inputs);

/// --size WIDTHxHEIGHT as (width, height). @throw Error for any other text.
std::pair<int, int> parseImageSize(const std::string& size);

/// Set by Ctrl+C (SIGINT): long jobs stop at their next progress report, before any output is
/// written. A second Ctrl+C ends the process at once.
extern volatile std::sig_atomic_t interrupted;
void onInterrupt(int);
/// The progress of a long job: it ends the job when Ctrl+C was pressed, and draws a bar on
/// stderr when that is a terminal (and not quiet).
Progress progressBar(const std::string& label, bool quiet);

std::string withThousands(std::uint64_t n);
std::string mebibytes(double bytes);
/// What voxlens knows about a .vdb (voxlens info, and after ingest).
void printInfo(const std::filesystem::path& path, std::ostream& out);
/// The raycast kernel's SIMD targets (voxlens info --system).
void printSystem(std::ostream& out);

}  // namespace voxlens::cli
