// voxlens select: the object a pixel shows, grown, written as a selection, and its facts.
#include "Command.h"
#include "ViewOptions.h"

#include <CLI/CLI.hpp>

#include <voxlens/ingest/Nifti.h>
#include <voxlens/render/Editing.h>

#include <nlohmann/json.hpp>

#include <iomanip>
#include <iostream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// A selection's facts as text or JSON, with the pick that started it.
void printSelection(const openvdb::Coord& voxel, float value, double depth, const SelectionFacts& f,
                    const std::string& units, bool json, std::ostream& out) {
  const openvdb::CoordBBox& b = f.boundsVoxels;
  if (json) {
    auto vec = [](const openvdb::Vec3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
    auto coord = [](const openvdb::Coord& c) { return nlohmann::json::array({c.x(), c.y(), c.z()}); };
    const nlohmann::json j = {
        {"pick", {{"voxel", coord(voxel)}, {"value", value}, {"depth_mm", depth}}},
        {"voxels", f.voxels},
        {"volume_mm3", f.volumeMm3},
        {"volume_ml", f.volumeMl()},
        {"units", units},
        {"min", f.min}, {"mean", f.mean}, {"max", f.max}, {"std", f.standardDeviation},
        {"bounds_voxels", {coord(b.min()), coord(b.max())}},
        {"bounds_mm", {vec(f.boundsMm.min()), vec(f.boundsMm.max())}},
        {"centroid_mm", vec(f.centroidMm)}};
    out << j.dump(2) << "\n";
    return;
  }
  out << std::setprecision(6);
  out << "pick       voxel " << voxel.x() << " " << voxel.y() << " " << voxel.z() << ", value " << value << " " << units
      << ", depth " << depth << " mm\n";
  out << "voxels     " << withThousands(f.voxels) << "\n";
  out << "volume     " << f.volumeMm3 << " mm^3 (" << f.volumeMl() << " ml)\n";
  out << "values     min " << f.min << ", mean " << f.mean << ", max " << f.max << ", std " << f.standardDeviation << " "
      << units << "\n";
  out << "bounds     voxels " << b.min() << " .. " << b.max() << ", mm " << f.boundsMm.min() << " .. " << f.boundsMm.max() << "\n";
  out << "centroid   " << f.centroidMm << " mm\n";
}

/// The options and the job of `voxlens select`.
class SelectCommand final : public Command {
 public:
  explicit SelectCommand(CLI::App& cli) {
    selectCmd = cli.add_subcommand("select", "Pick the object a pixel shows, grow it, and write it as a selection");
    selectCmd->add_option("input", selectIn, ".vdb volume")->required();
    selectCmd->add_option("--pixel", pixel, "X Y in pixels of the view (--size)")->expected(2)->required();
    selectCmd->add_option("-o,--output", selectOut,
                          "output .vdb (the values under the selection, and its mask), or .nii/.nii.gz (a label map on the scan's grid)")
        ->required();
    selectView.addTo(selectCmd);
    selectCmd->add_option("--max-gradient", maxGradient, "largest value step between neighbours (default 2.5% of the value range)");
    selectCmd->add_option("--tolerance", tolerance, "largest distance from the picked value (default 2.5% of the value range)");
    selectCmd->add_option("--separate", separate, "erosion steps that split touching objects of one density (0: off)")->capture_default_str();
    selectCmd->add_flag("--json", selectJson, "print the facts as JSON");
    app = selectCmd;
  }

  int run() override {
    RenderSettings settings = selectView.settings();
    std::vector<fs::path> selectInputs = selectView.inputs();
    selectInputs.push_back(selectIn);
    refuseBadOutput(selectOut, selectInputs);
    if (separate < 0) throw Error("--separate must be 0 or more");
    Volume volume = readVolume(selectIn);
    Raycaster raycaster(volume);
    raycaster.setTransferFunction(selectView.transferFunction(volume));
    const Camera camera = selectView.makeCamera(raycaster.worldBounds(), volume.info);
    const ViewedVoxels voxels = selectView.voxels();
    settings.view = voxels.view();
    GrowOptions options = GrowOptions::forValueRange(volume.info.valueMin, volume.info.valueMax);
    if (maxGradient) options.maxGradient = *maxGradient;
    if (tolerance) options.valueTolerance = *tolerance;
    options.erosionSteps = separate;
    const PickedObject picked = selectObject(raycaster, camera, settings, pixel[0], pixel[1], options);
    volume.info.source = selectIn.string();
    writeSelection(volume, picked.mask, selectOut);
    printSelection(picked.hit.voxel, picked.hit.value, picked.hit.depth, picked.facts, volume.info.units, selectJson, std::cout);
    return 0;
  }

 private:
  CLI::App* selectCmd = nullptr;
  fs::path selectIn, selectOut;
  ViewOptions selectView;
  std::vector<double> pixel;
  bool selectJson = false;
  std::optional<float> maxGradient, tolerance;
  int separate = 1;
};

}  // namespace

std::unique_ptr<Command> selectCommand(CLI::App& cli) { return std::make_unique<SelectCommand>(cli); }

}  // namespace voxlens::cli
