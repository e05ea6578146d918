// bench/lens: the cost of the obstruction-free lens, with all its local effects on, against the
// plain frame of the same view, measured in the same run, and the time autoLens takes to choose
// its parameters: the 512^3 bag (shuriken between the mugs), the synthetic chest (tumour behind
// the ribs), the polyline densities at the bag's size (flow, flights, fibres: the lens at the
// centre of their hidden structure) and a real CT from ../shared/data, at 1280x720 and 640x360.
// Saves the before/after images of each case.
// Usage: voxlens_bench_lens [bag size=512] [runs=5] [outdir=bench-out]
#include "BenchUtil.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Raycaster.h>

#include <chrono>
#include <cmath>
#include <filesystem>

using namespace voxlens;
namespace fs = std::filesystem;

namespace {

struct Case {
  std::string name;
  Volume volume;
  TransferFunction tf;
  double azimuth, elevation;
  std::optional<openvdb::Vec3d> target;  ///< world point the user glimpses; none: the visible pixel nearest the centre
};

/// The visible pixel nearest the image centre (for scans without a planted target).
openvdb::Vec2d nearestVisiblePixel(const Image& plain) {
  openvdb::Vec2d best(plain.width / 2.0, plain.height / 2.0);
  double bestDistance = 1e30;
  for (int y = 0; y < plain.height; ++y)
    for (int x = 0; x < plain.width; ++x) {
      const double d = std::hypot(x + 0.5 - plain.width / 2.0, y + 0.5 - plain.height / 2.0);
      if (plain.at(x, y).a > 0.5f && d < bestDistance) {
        bestDistance = d;
        best = openvdb::Vec2d(x + 0.5, y + 0.5);
      }
    }
  return best;
}

/// The frame's render times, and its samples (RenderStats).
std::vector<double> frameTimes(const Raycaster& raycaster, const Camera& camera, const RenderSettings& s, int runs,
                               std::uint64_t& samples) {
  Image frame;  // reused, as a viewer does
  RenderStats stats;
  raycaster.render(camera, s, frame, nullptr, &stats);  // warm-up: visible blocks are filled on first use
  samples = stats.samples;
  std::vector<double> times;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    raycaster.render(camera, s, frame);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return times;
}

}  // namespace

int main(int argc, char** argv) {
  const int bagSize = argc > 1 ? std::atoi(argv[1]) : 512;
  const int runs = argc > 2 ? std::atoi(argv[2]) : 5;
  const fs::path out = argc > 3 ? fs::path(argv[3]) : fs::path("bench-out");
  fs::create_directories(out);

  std::vector<Case> cases;
  {
    Volume bag = synthBaggage(bagSize);
    const double halfVoxel = bag.info.spacing.x() / 2.0;  // world = index * spacing; objects sit at (i + 0.5) * spacing
    cases.push_back({"bag" + std::to_string(bagSize), std::move(bag), baggagePreset(2), 0, 0,
                     openvdb::Vec3d(325.0, 205.0, 372.0) - openvdb::Vec3d(halfVoxel)});
  }
  {
    Volume chest = synthChest(256);
    const double halfVoxel = chest.info.spacing.x() / 2.0;
    cases.push_back({"chest256", std::move(chest), ctPreset("soft-tissue"), 0, 0,
                     openvdb::Vec3d(135.0, 232.5, 296.0) - openvdb::Vec3d(halfVoxel)});
  }
  for (const char* kind : {"flow", "flights", "fibres"}) {
    Volume density = synthPolylineVolume(kind, bagSize);
    const openvdb::Vec3d hidden =
        density.grid->transform().indexToWorld(labelMask(density, kHiddenLines)->evalActiveVoxelBoundingBox()).getCenter();
    const TransferFunction tf = densityPreset(0.0f, density.info.valueMax);
    cases.push_back({std::string(kind) + std::to_string(bagSize), std::move(density), tf, 0, 0, hidden});
  }
  const fs::path ct = fs::path(VOXLENS_SHARED_DATA) / "dicom/ct_philips_phantom_s2010";
  if (fs::exists(ct)) cases.push_back({"ct_philips", ingest(readDicom({ct}, {})), ctPreset("bone"), 0, 70, std::nullopt});

  // Samples lens/plain: how much more the lens' rays sample, which bounds the frames' ratio.
  std::printf("%-12s %-9s %11s %11s %11s %11s %11s %11s %11s %11s\n", "volume", "size", "plain min", "plain med", "lens min",
              "lens med", "lens/plain", "samples l/p", "auto min", "auto med");
  for (const Case& c : cases) {
    Raycaster raycaster(c.volume);
    raycaster.setTransferFunction(c.tf);
    const Camera camera = Camera::fitted(raycaster.worldBounds(), c.azimuth, c.elevation, 1.0);
    for (const auto& [w, h] : {std::pair{1280, 720}, std::pair{640, 360}}) {
      RenderSettings s;
      s.width = w;
      s.height = h;
      const Image plain = raycaster.render(camera, s);
      const openvdb::Vec2d glimpse = c.target ? camera.project(*c.target, w, h) : nearestVisiblePixel(plain);
      LensParams base;
      base.radius = h / 6.0;  // the same share of the view at both sizes
      RenderSettings lensed = s;
      std::vector<double> autoTimes;
      for (int r = 0; r < runs; ++r) {
        const auto start = std::chrono::steady_clock::now();
        lensed.lens = autoLens(raycaster, camera, s, glimpse, base).lens;
        autoTimes.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      }
      std::uint64_t plainSamples = 0, lensSamples = 0;
      const auto plainTimes = frameTimes(raycaster, camera, s, runs, plainSamples);
      const auto lensTimes = frameTimes(raycaster, camera, lensed, runs, lensSamples);
      bench::Measurement p{"plain", plainTimes, 0.0}, l{"lens", lensTimes, 0.0}, a{"auto", autoTimes, 0.0};
      const std::string size = std::to_string(w) + "x" + std::to_string(h);
      std::printf("%-12s %-9s %9.1f ms %8.1f ms %8.1f ms %8.1f ms %11.2f %11.2f %8.1f ms %8.1f ms   (lens at %.0f,%.0f r %.0f: %s)\n",
                  c.name.c_str(), size.c_str(), p.min() * 1e3, p.median() * 1e3, l.min() * 1e3, l.median() * 1e3,
                  l.median() / p.median(), double(lensSamples) / double(std::max<std::uint64_t>(plainSamples, 1)),
                  a.min() * 1e3, a.median() * 1e3, glimpse.x(), glimpse.y(), base.radius,
                  describedLens(*lensed.lens).c_str());
      std::fflush(stdout);
      if (w == 1280) {
        writePng(plain, out / (c.name + "-plain.png"));
        writePng(raycaster.render(camera, lensed), out / (c.name + "-lens.png"));
      }
    }
  }
  std::printf("targets: a lens frame (all local effects on) at most 1.25x the plain frame; autoLens at most 100 ms at 1280x720\n");
  return 0;
}
