// voxlens slice: a 2D slice with window and level, to a PNG.
#include "Command.h"

#include <CLI/CLI.hpp>
#include <voxlens/render/Image.h>
#include <voxlens/render/Slice.h>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// The options and the job of `voxlens slice`.
class SliceCommand final : public Command {
 public:
  explicit SliceCommand(CLI::App& cli) {
    sliceCmd = cli.add_subcommand("slice", "A 2D slice of a .vdb with window/level, to a PNG");
    sliceCmd->add_option("input", sliceIn, ".vdb volume")->required();
    sliceCmd->add_option("-o,--output", sliceOut, "output .png")->required();
    sliceCmd->add_option("--axis", axisName, "axial|coronal|sagittal")->capture_default_str();
    sliceCmd->add_option("--index", sliceIndex, "slice number along the axis (default: the middle)");
    sliceCmd->add_option("--point", point, "oblique plane: a world point (mm)")->expected(3);
    sliceCmd->add_option("--normal", normal, "oblique plane: its normal")->expected(3);
    sliceCmd->add_option("--size", planeSize, "oblique plane: the image's side in pixels")->capture_default_str()->check(CLI::Range(16, 4096));
    windowOption = sliceCmd->add_option("--window", windowLevel.window, "window width (default: 400 for CT in HU, else the 1st..99th percentile)");
    levelOption = sliceCmd->add_option("--level", windowLevel.level, "window centre (default: 40 for CT in HU, else the percentiles' middle)");
    app = sliceCmd;
  }

  int run() override {
    refuseBadOutput(sliceOut, {sliceIn});
    SliceRequest request;
    if (!point.empty() || !normal.empty()) {
      if (point.size() != 3 || normal.size() != 3) throw Error("an oblique slice needs both --point and --normal");
      request.plane = SliceRequest::Plane{openvdb::Vec3d(point[0], point[1], point[2]), openvdb::Vec3d(normal[0], normal[1], normal[2]), planeSize};
    }
    request.axis = parseSliceAxis(axisName);
    if (sliceIndex >= 0) request.index = sliceIndex;
    if (windowOption->count()) request.window = windowLevel.window;
    if (levelOption->count()) request.level = windowLevel.level;
    writePng(sliceOf(readVolume(sliceIn), request), sliceOut);
    return 0;
  }

 private:
  CLI::App* sliceCmd = nullptr;
  fs::path sliceIn, sliceOut;
  std::string axisName = "axial";
  int sliceIndex = -1;
  std::vector<double> point, normal;
  int planeSize = 512;
  WindowLevel windowLevel;
  CLI::Option* windowOption = nullptr;
  CLI::Option* levelOption = nullptr;
};

}  // namespace

std::unique_ptr<Command> sliceCommand(CLI::App& cli) { return std::make_unique<SliceCommand>(cli); }

}  // namespace voxlens::cli
