// Helpers shared by the viewer's tests: the bag, events, ground-truth pixels, and the window
// under Xvfb (replays, screenshots, its layout).
#pragma once

#include "TestUtil.h"

#include "ViewerSession.h"
#include "ViewerWidgets.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Editing.h>

#include <openvdb/tools/Morphology.h>

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <map>
#include <sys/wait.h>

namespace voxlens::test {

namespace fs = std::filesystem;

constexpr int kWidth = 640, kHeight = 360;

/// The window's layout around a main view (ImGui measures it in its font: a context of the
/// test's own, which needs no window).
inline const WindowLayout& layoutFor(int width, int height) {
  static std::map<std::pair<int, int>, WindowLayout> layouts;
  if (!ImGui::GetCurrentContext()) {
    ImGui::CreateContext();
    ImGui::GetIO().Fonts->Build();
  }
  auto it = layouts.find({width, height});
  if (it == layouts.end()) it = layouts.emplace(std::make_pair(width, height), windowLayout(width, height)).first;
  return it->second;
}

inline const Volume& bag() {
  static const Volume volume = synthBaggage(256);
  return volume;
}

/// An event as a script writes it (InputEvent::fromJson checks it as a replay does).
inline InputEvent event(const std::string& type, double time, double x = 0, double y = 0, const std::string& value = "", int mods = 0,
                        int button = 0) {
  nlohmann::json j = {{"type", type}, {"time", time}, {"x", x}, {"y", y}, {"mods", mods}, {"button", button}};
  if (!value.empty()) j["value"] = value;
  return InputEvent::fromJson(j, "test event");
}

/// A wheel turned by `steps` (> 0 away from the user) over pixel (x, y).
inline InputEvent wheelEvent(double time, double x, double y, double steps, int mods = 0) {
  return InputEvent{time, input::Wheel{x, y, steps, mods}};
}

/// The pixel of the session's current frame where `label` gives the largest share of the colour.
inline openvdb::Vec2d clearestPixel(const ViewerSession& session, int label) {
  const auto shares = session.raycaster().maskShare(session.camera(), session.settings(), *labelMask(bag(), label));
  const size_t best = size_t(std::max_element(shares.begin(), shares.end()) - shares.begin());
  EXPECT_GT(shares[best], 0.9f) << "label " << label << " is not visible in the opening view";
  return {double(best % kWidth) + 0.5, double(best / kWidth) + 0.5};
}

/// Share of `mask`'s voxels that carry `label` (one voxel of rim allowed).
inline double shareInLabel(const openvdb::MaskGrid& mask, int label) {
  auto object = labelMask(bag(), label);
  openvdb::tools::dilateActiveValues(object->tree(), 1);
  std::uint64_t inside = 0;
  const auto acc = object->getConstAccessor();
  for (auto v = mask.cbeginValueOn(); v; ++v) inside += acc.isValueOn(v.getCoord());
  return double(inside) / double(std::max<std::uint64_t>(1, mask.activeVoxelCount()));
}

/// Runs the viewer under Xvfb on a script; returns its exit status.
inline int replayInWindow(const fs::path& volume, const std::vector<InputEvent>& events, const TempDir& dir, const std::string& name) {
  saveEvents(events, dir / (name + ".json"));
  const std::string cmd = "xvfb-run -a -s '-screen 0 1280x800x24' " + std::string(VOXLENS_BIN) + " view " + volume.string() +
                          " --size 640x360 --replay " + (dir / (name + ".json")).string() + " --screenshot " +
                          (dir / (name + ".png")).string() + " --state " + (dir / (name + ".state.json")).string() +
                          " --exit-after >" + (dir / (name + ".log")).string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// A PNG's pixels as 8-bit RGB rows (VTK's reader), top row first.
struct Png {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
  const unsigned char* at(int x, int y) const { return &rgb[(size_t(y) * size_t(width) + size_t(x)) * 3]; }
};

inline Png readPng(const fs::path& path) {
  vtkNew<vtkPNGReader> reader;
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkImageData* image = reader->GetOutput();
  int dims[3];
  image->GetDimensions(dims);
  Png png;
  png.width = dims[0];
  png.height = dims[1];
  const int components = image->GetNumberOfScalarComponents();
  png.rgb.resize(size_t(dims[0]) * size_t(dims[1]) * 3);
  for (int y = 0; y < dims[1]; ++y)
    for (int x = 0; x < dims[0]; ++x)
      for (int c = 0; c < std::min(3, components); ++c)  // VTK's rows run bottom to top
        png.rgb[(size_t(y) * size_t(dims[0]) + size_t(x)) * 3 + size_t(c)] =
            static_cast<unsigned char*>(image->GetScalarPointer(x, dims[1] - 1 - y, 0))[c];
  return png;
}

/// Mean absolute difference of two screenshots over the pixels `keep` accepts.
template <typename Keep>
double meanDifference(const Png& a, const Png& b, Keep&& keep) {
  double sum = 0.0;
  int n = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      if (keep(x, y)) {
        for (int c = 0; c < 3; ++c) sum += std::abs(int(a.at(x, y)[c]) - int(b.at(x, y)[c]));
        ++n;
      }
  return sum / std::max(1, 3 * n);
}

}  // namespace voxlens::test
