// The options of a view, shared by the commands that render or query one (render, select).
#pragma once

#include <voxlens/render/Camera.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/TransferFunction.h>
#include <voxlens/sparse/Selection.h>
#include <voxlens/sparse/Volume.h>

#include "Command.h"

#include <CLI/CLI.hpp>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace voxlens::cli {

namespace fs = std::filesystem;

/// What a view shows, shared by the commands that render or query one (render, select): image
/// size, transfer function, camera, sampling, and which voxels it hides or shows alone.
struct ViewOptions {
  std::string size = "1280x720", tf = "auto", shading = "on", view;
  double preset = 0.0, azimuth = 0.0, elevation = 0.0, zoom = 1.0, step = 0.5;
  // Given, or the transfer function's and the opening view's own.
  CLI::Option *presetOption = nullptr, *azimuthOption = nullptr, *elevationOption = nullptr;
  fs::path camera;
  bool jitter = false;
  std::vector<fs::path> hide, only;

  void addTo(CLI::App* cmd) {
    cmd->add_option("--size", size, "WIDTHxHEIGHT")->capture_default_str();
    cmd->add_option("--tf", tf, "auto (the viewer's presets for the volume's modality) | baggage | ct:bone | ct:soft-tissue | "
                                "ct:lung | density | FILE.json")->capture_default_str();
    presetOption = cmd->add_option("--preset", preset, "position among the presets: auto's (as the viewer's strip, default where it "
                                                       "opens) or baggage's 0..5 (default 2); baggage fractions blend");
    cmd->add_option("--camera", camera, "camera JSON (instead of view/azimuth/elevation/zoom)");
    cmd->add_option("--view", view, "anterior|posterior|left|right|superior|inferior: a patient view "
                                    "(scans in a patient frame open anterior, head up)");
    azimuthOption = cmd->add_option("--azimuth", azimuth, "degrees about the vertical (default 30; 0 from a patient view)");
    elevationOption = cmd->add_option("--elevation", elevation, "degrees above the horizon (default 20; 0 from a patient view)");
    cmd->add_option("--zoom", zoom, "> 1 moves closer")->capture_default_str();
    cmd->add_option("--step", step, "sample step in voxels (of the shortest voxel edge, in every direction)")->capture_default_str();
    cmd->add_option("--shading", shading, "on|off")->check(CLI::IsMember({"on", "off"}))->capture_default_str();
    cmd->add_flag("--jitter", jitter, "jitter each ray's first sample");
    cmd->add_option("--hide", hide, "selection .vdb files whose voxels the view leaves out (erased)");
    cmd->add_option("--only", only, "selection .vdb files: the view shows only their voxels (isolate)");
  }

  RenderSettings settings() const {
    RenderSettings s;
    std::tie(s.width, s.height) = parseImageSize(size);
    s.step = step;
    s.shading.enabled = shading == "on";
    s.jitter = jitter;
    validateRenderSettings(s);
    return s;
  }

  TransferFunction transferFunction(const Volume& volume) const {
    return namedTransferFunction(tf, presetOption->count() ? std::optional<double>(preset) : std::nullopt, volume.info);
  }

  /// The camera asked for, or one fitted to `worldBounds` (Raycaster::worldBounds).
  Camera makeCamera(const openvdb::BBoxd& worldBounds, const VolumeInfo& info) const {
    if (!camera.empty()) return Camera::load(camera);
    const auto given = [](const CLI::Option* option, double value) {
      return option->count() ? std::optional<double>(value) : std::nullopt;
    };
    return Camera::opening(worldBounds, info.frame, view, given(azimuthOption, azimuth),
                           given(elevationOption, elevation), zoom);
  }

  /// The voxels --hide leaves out and --only keeps alone.
  ViewedVoxels voxels() const { return readViewedVoxels(hide, only); }
  std::vector<fs::path> inputs() const {
    std::vector<fs::path> all = hide;
    all.insert(all.end(), only.begin(), only.end());
    return all;
  }
};

}  // namespace voxlens::cli
