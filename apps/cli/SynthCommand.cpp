// voxlens synth: a deterministic synthetic volume with ground-truth labels.
#include "Command.h"

#include <CLI/CLI.hpp>
#include <voxlens/ingest/Synth.h>

#include <iostream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// The options and the job of `voxlens synth`.
class SynthCommand final : public Command {
 public:
  explicit SynthCommand(CLI::App& cli) {
    synthCmd = cli.add_subcommand("synth", "Make a deterministic synthetic volume with ground-truth labels");
    synthCmd->add_option("kind", synthKind, "baggage | chest (scans) | flow | flights | fibres (polyline densities)")
        ->required()->check(CLI::IsMember({"baggage", "chest", "flow", "flights", "fibres"}));
    synthCmd->add_option("--size", synthSize, "voxels along each side (the longest side for polyline densities); 2048: the bag only, for distributed rendering")
        ->check(CLI::IsMember({128, 256, 512, 1024, 2048}))->capture_default_str();
    synthCmd->add_option("-o,--output", synthOut, "output .vdb")->required();
    app = synthCmd;
  }

  int run() override {
    refuseBadOutput(synthOut, {});
    const Volume volume = synthVolume(synthKind, synthSize, progressBar("density", false));
    writeVolume(volume, synthOut);
    std::cout << "wrote " << synthOut.string() << "\n";
    return 0;
  }

 private:
  CLI::App* synthCmd = nullptr;
  std::string synthKind;
  int synthSize = 256;
  fs::path synthOut;
};

}  // namespace

std::unique_ptr<Command> synthCommand(CLI::App& cli) { return std::make_unique<SynthCommand>(cli); }

}  // namespace voxlens::cli
