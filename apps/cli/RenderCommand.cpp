// voxlens render: a direct volume rendering to a PNG, with the lens, a surface, stereo, brushes, the best view or a turntable.
#include "Command.h"
#include "ViewOptions.h"

#include <CLI/CLI.hpp>

#include <voxlens/distributed/Distributed.h>
#include <voxlens/render/Lens.h>
#include <voxlens/render/RenderJob.h>

#include <cmath>
#include <iomanip>
#include <iostream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// The options and the job of `voxlens render`.
class RenderCommand final : public Command {
 public:
  RenderCommand(CLI::App& cli, const Ranks* ranks) : ranks_(ranks) {
    renderCmd = cli.add_subcommand("render", "Direct volume rendering of a .vdb to a PNG");
    renderCmd->add_option("input", renderIn, ".vdb volume")->required();
    renderCmd->add_option("-o,--output", renderOut, "output .png (with --turntable: a folder for the frames)")->required();
    renderView.addTo(renderCmd);
    renderCmd->add_option("--brush", brushFiles, "brush stroke .json files, applied in order (range, magic or restore)");
    renderCmd->add_option("--best-view", bestViewOf, "a selection .vdb: render from the viewpoint that shows it best");
    renderCmd->add_flag("--stereo", stereo, "side-by-side stereo pair within --size: each eye half the width");
    renderCmd->add_option("--eye-separation", eyeSeparation, "stereo eye separation in mm (default 1/30 of the view distance)");
    renderCmd->add_option("--turntable", turntable, "N frames of a full turn about the volume's centre and its vertical (the world axis nearest the view's up), "
                                                    "to -o FOLDER as frame-000.png ...; --auto chooses each frame's lens depth")
        ->check(CLI::Range(1, 3600));
    renderCmd->add_option("--lens", lensCenter, "lens centre FX FY in pixels")->expected(2)->group(lensGroup);
    renderCmd->add_option("--radius", lens.radius, "lens radius in pixels")->capture_default_str()->group(lensGroup);
    renderCmd->add_option("--alpha", lens.alpha, "gathering in [0, 1]: 0 all rays follow the lens axis, 1 straight")->capture_default_str()->group(lensGroup);
    betaOpt = renderCmd->add_option("--beta", lens.beta, "scattering past t_min: rim rays spread beta per unit depth")->capture_default_str()->group(lensGroup);
    tminOpt = renderCmd->add_option("--tmin", lens.tMin, "depth (mm from the eye along the lens axis) where rays fan out")->group(lensGroup);
    renderCmd->add_flag("--auto", lensAuto, "choose t_min and beta from the data at the lens centre")->excludes(betaOpt, tminOpt)->group(lensGroup);
    auto* axisOpt = renderCmd->add_option("--lens-axis", lensAxis, "turn the fan about the focus point: AZIMUTH ELEVATION degrees")->expected(2)->group(lensGroup);
    renderCmd->add_option("--lens-rotation", lensRotation, "the fan's turn as a rotation X Y Z W (the viewer's axis_rotation)")
        ->expected(4)->excludes(axisOpt)->excludes("--auto")->group(lensGroup);
    renderCmd->add_option("--lens-gap", lensGap, "the pixel GX GY whose ray the gathered rays follow (default: the lens centre)")
        ->expected(2)->excludes("--auto")->group(lensGroup);
    renderCmd->add_option("--lens-pulse", lensPulse, "local opacity's pulse MEAN SIGMA (default: fitted to the focus sphere)")
        ->expected(2)->excludes("--auto")->group(lensGroup);
    renderCmd->add_option("--lens-blend", lens.blendPower, "the border blend's power K (rays go straight by (r/R)^K; --auto chooses 8)")
        ->capture_default_str()->excludes("--auto")->group(lensGroup);
    renderCmd->add_option("--lens-light", lensLight, "turn the local light: AZIMUTH ELEVATION degrees")->expected(2)->group(lensGroup);
    renderCmd->add_option("--local-light", localLight, "on|off: specular and light vector vary in the focus sphere")->check(CLI::IsMember({"on", "off"}))->capture_default_str()->group(lensGroup);
    renderCmd->add_option("--local-opacity", localOpacity, "on|off: a Gaussian opacity pulse at the focus density")->check(CLI::IsMember({"on", "off"}))->capture_default_str()->group(lensGroup);
    renderCmd->add_option("--anim-frame", animFrame, "render the lens T seconds into its opening animation")->group(lensGroup);
    surfaceOpt = renderCmd->add_option("--surface", surfaceIso, "also draw the isosurface at this value (Embree), volume rays stop at it");
    renderCmd->add_flag("--surface-only", surfaceOnly, "draw the isosurface alone")->needs(surfaceOpt);
    renderCmd->add_option("--anim-duration", animDuration, "seconds the opening animation lasts")->capture_default_str()->group(lensGroup);
    app = renderCmd;
  }

  int run() override {
    if (turntable > 0 && renderOut.extension() == ".png")
      throw Error("--turntable writes " + std::to_string(turntable) + " frames into a folder: give -o FOLDER, not " + renderOut.string());
    if (lensCenter.empty() && (lensAuto || animFrame >= 0.0 || tminOpt->count() > 0)) throw Error("lens options need --lens FX FY");
    if (!lensCenter.empty() && !lensAuto && tminOpt->count() == 0) throw Error("--lens needs --tmin (or --auto to choose it from the data)");
    std::vector<fs::path> renderInputs = renderView.inputs();
    renderInputs.push_back(renderIn);
    if (!bestViewOf.empty()) renderInputs.push_back(bestViewOf);
    refuseBadOutput(renderOut, renderInputs);
    if (ranks_) return runOnRanks(*ranks_);
    const Volume volume = readVolume(renderIn);
    Raycaster raycaster(volume);
    raycaster.setTransferFunction(renderView.transferFunction(volume));
    RenderJob asked = job();
    asked.camera = renderView.makeCamera(raycaster.worldBounds(), volume.info);
    RenderView view(volume, raycaster, std::move(asked), progressBar("best view", false));

    for (std::size_t k = 0; k < brushFiles.size(); ++k) {
      const BrushResult& brushed = view.brushResults()[k];
      std::cout << brushFiles[k].string() << ": " << (brushed.mode == BrushMode::Restore ? "restored " : "removed ")
                << withThousands(brushed.voxels) << " voxels\n";
    }
    if (const auto& best = view.bestView()) {
      const openvdb::Vec3d& d = best->best.direction;
      std::cout << std::setprecision(3) << "best view: from direction (" << d.x() << ", " << d.y() << ", " << d.z()
                << "), " << best->best.visiblePixels << " of " << best->resolution * best->resolution
                << " pixels show the selection first (" << best->pixelsFromGivenView << " from the current direction)\n";
    }
    if (const auto& opened = view.openedLens()) {
      std::cout << "lens: " << describedLens(*opened) << "\n";
    }
    if (turntable == 0) {
      writePng(view.frame(), renderOut);
      return 0;
    }
    const Progress bar = progressBar("turntable", false);  // also ends the turn at Ctrl+C
    writeFrameSequence(renderOut, turntable, [&](int k) { return view.turntableFrame(k, turntable); },
                       [&](int written, int count) { bar(double(written) / double(count)); });
    std::cout << renderOut.string() << ": " << turntable << " frames of a full turn\n";
    return 0;
  }

 private:
  /// The job the options ask for, but its camera (fitted to the volume's bounds).
  RenderJob job() {
    RenderJob job;
    job.settings = renderView.settings();
    job.voxels = renderView.voxels();
    for (const auto& file : brushFiles) job.brushes.push_back(BrushStroke::load(file));
    if (!bestViewOf.empty()) job.bestViewOf = readMask(bestViewOf);
    if (!lensCenter.empty()) {
      lens.center = openvdb::Vec2d(lensCenter[0], lensCenter[1]);
      lens.localLighting = localLight == "on";
      lens.localOpacity = localOpacity == "on";
      if (!lensGap.empty()) lens.gap = openvdb::Vec2d(lensGap[0], lensGap[1]);
      if (!lensPulse.empty()) lens.pulse = ValuePulse{float(lensPulse[0]), float(lensPulse[1])};
      std::optional<openvdb::math::Quatd> rotation;
      if (!lensRotation.empty())
        rotation = savedRotation(openvdb::math::Quatd(lensRotation[0], lensRotation[1], lensRotation[2], lensRotation[3]),
                                 "--lens-rotation");
      job.lens = LensRequest{lens, lensAuto, turn(lensAxis), turn(lensLight), animFrame >= 0.0 ? std::optional<double>(animFrame) : std::nullopt,
                             animDuration, rotation};
    }
    if (stereo) job.stereo = StereoPair{eyeSeparation};
    if (surfaceOpt->count() > 0) job.surfaceIso = surfaceIso;
    job.surfaceAlone = surfaceOnly;
    return job;
  }

  /// The frame rendered on MPI's ranks, each over its brick, and written by rank 0.
  int runOnRanks(const Ranks& ranks) {
    RenderJob asked;
    ranks.together([&] {
      asked = job();
      refuseUndistributed(asked, turntable > 0);
    });
    const RankBrick brick = readRankBrick(ranks, renderIn);
    TransferFunction tf;
    ranks.together([&] {
      asked.camera = renderView.makeCamera(brick.worldBounds, brick.volume.info);
      tf = renderView.transferFunction(brick.volume);
    });
    const std::optional<Image> frame = renderOnRanks(ranks, brick, tf, std::move(asked));
    if (frame) writePng(*frame, renderOut);
    return 0;
  }

  /// AZIMUTH ELEVATION degrees as given, or none.
  static openvdb::Vec2d turn(const std::vector<double>& degrees) {
    return degrees.empty() ? openvdb::Vec2d(0.0) : openvdb::Vec2d(degrees[0], degrees[1]);
  }

  const Ranks* ranks_;
  CLI::App* renderCmd = nullptr;
  fs::path renderIn, renderOut, bestViewOf;
  ViewOptions renderView;
  double eyeSeparation = 0.0;
  bool stereo = false;
  std::vector<fs::path> brushFiles;
  int turntable = 0;
  std::vector<double> lensCenter, lensAxis, lensLight, lensRotation, lensGap, lensPulse;
  LensParams lens;
  bool lensAuto = false;
  std::string localLight = "on", localOpacity = "on";
  double animFrame = -1.0, animDuration = 0.8;
  const std::string lensGroup = "Obstruction-free lens";
  CLI::Option* betaOpt = nullptr;
  CLI::Option* tminOpt = nullptr;
  float surfaceIso = 0.0f;
  bool surfaceOnly = false;
  CLI::Option* surfaceOpt = nullptr;
};

}  // namespace

std::unique_ptr<Command> renderCommand(CLI::App& cli, const Ranks* ranks) { return std::make_unique<RenderCommand>(cli, ranks); }

}  // namespace voxlens::cli
