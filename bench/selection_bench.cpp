// bench/selection: the interactive edits of the baggage tool on the synthetic bag, after the view
// has been rendered once (as a user sees it before clicking): pick + grow of the largest objects
// beside a serial breadth-first fill of the same voxels (the peer), a 20-dab range-brush stroke
// at 1280x720, and the best viewpoint over 26 directions. Times in ms, min / median over runs,
// in this process: the edits reuse the raycaster's warm state as the viewer does (and TBB's
// workers do not survive a fork).
// Usage: voxlens_bench_selection [bag size=512] [runs=5]

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Editing.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <queue>

using namespace voxlens;
using openvdb::Coord;
using openvdb::Vec2d;

namespace {

/// The pixel where the object gives the largest share of the opacity over its 3x3 neighbourhood
/// (a pixel well inside the object's image, not on its silhouette).
Vec2d clearestPixel(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                    const openvdb::MaskGrid& object) {
  const std::vector<float> share = raycaster.maskShare(camera, settings, object);
  Vec2d best;
  float bestShare = -1.0f;
  for (int y = 1; y + 1 < settings.height; ++y)
    for (int x = 1; x + 1 < settings.width; ++x) {
      float low = 1.0f;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) low = std::min(low, share[size_t(y + dy) * settings.width + size_t(x + dx)]);
      if (low > bestShare) {
        bestShare = low;
        best = Vec2d(x + 0.5, y + 0.5);
      }
    }
  return best;
}

/// The peer: a serial breadth-first fill with the same rules as growSelection without erosion
/// and rim (active, visible, within the tolerance of the seed, steps under the gradient limit).
std::uint64_t breadthFirst(const openvdb::FloatGrid& grid, const Coord& seed, const GrowOptions& options) {
  auto values = grid.getConstAccessor();
  const float seedValue = values.getValue(seed);
  auto allowed = [&](const Coord& c, float& v) {
    return values.probeValue(c, v) && options.visible.contains(v) && std::abs(v - seedValue) <= options.valueTolerance;
  };
  auto visited = openvdb::MaskGrid::create();
  auto seen = visited->getAccessor();
  float v;
  if (!allowed(seed, v)) return 0;
  std::queue<std::pair<Coord, float>> queue;
  queue.push({seed, v});
  seen.setValueOn(seed);
  std::uint64_t count = 0;
  const Coord steps[6] = {Coord(1, 0, 0), Coord(-1, 0, 0), Coord(0, 1, 0), Coord(0, -1, 0), Coord(0, 0, 1), Coord(0, 0, -1)};
  while (!queue.empty()) {
    const auto [c, value] = queue.front();
    queue.pop();
    ++count;
    for (const Coord& step : steps) {
      const Coord n = c + step;
      float w;
      if (seen.isValueOn(n) || !allowed(n, w) || std::abs(w - value) > options.maxGradient) continue;
      seen.setValueOn(n);
      queue.push({n, w});
    }
  }
  return count;
}

double median(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

void printRow(const char* what, const char* object, const std::vector<double>& ms, const std::string& extra) {
  auto sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  std::printf("| %s | %s | %.1f / %.1f | %s |\n", what, object, sorted.front(), sorted[sorted.size() / 2], extra.c_str());
}

/// Milliseconds of each of `runs` calls of body.
template <typename Body>
std::vector<double> timed(int runs, Body&& body) {
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    body();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  return ms;
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int runs = argc > 2 ? std::atoi(argv[2]) : 5;
  std::printf("synthetic bag %d^3 ...\n", size);
  const Volume bag = synthBaggage(size);
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(0.0));  // every density: the objects as the tool picks them
  RenderSettings settings;
  settings.width = 1280;
  settings.height = 720;
  const Camera front = Camera::fitted(raycaster.worldBounds());
  const GrowOptions options = GrowOptions::forValueRange(bag.info.valueMin, bag.info.valueMax);

  std::printf("\n| operation | object | ms (min / median) | notes |\n|---|---|---|---|\n");
  struct Case {
    const char* name;
    int label;
    double preset;
  };
  for (const Case& c : {Case{"shell", kBagShell, 1.0}, Case{"engine block", kBagEngine, 3.0}}) {
    raycaster.setTransferFunction(baggagePreset(c.preset));
    (void)raycaster.render(front, settings);  // the view the user clicks in
    const Vec2d pixel = clearestPixel(raycaster, front, settings, *labelMask(bag, c.label));
    std::optional<PickHit> hit;
    const auto selection = selectAt(raycaster, front, settings, pixel.x(), pixel.y(), options, &hit);
    const auto grow = timed(runs, [&] { (void)selectAt(raycaster, front, settings, pixel.x(), pixel.y(), options); });
    GrowOptions whole = options;
    whole.erosionSteps = 0;
    const auto growWhole = timed(runs, [&] { (void)selectAt(raycaster, front, settings, pixel.x(), pixel.y(), whole); });
    GrowOptions plain = options;
    plain.visible = raycaster.transferFunction().visibleValues();
    plain.erosionSteps = 0;
    plain.rimSteps = 0;
    const Coord seed = hit->shown.front();
    const std::uint64_t fillVoxels = growSelection(*bag.grid, {seed}, plain)->activeVoxelCount();
    const auto fill = timed(runs, [&] { (void)growSelection(*bag.grid, {seed}, plain); });
    std::uint64_t peerVoxels = 0;
    const auto peer = timed(runs, [&] { peerVoxels = breadthFirst(*bag.grid, seed, plain); });
    printRow("pick + grow (erosion 1, rim)", c.name, grow,
             std::to_string(selection->activeVoxelCount()) + " voxels");
    printRow("pick + grow without erosion (erosion 0, rim)", c.name, growWhole, "");
    printRow("block flood fill alone", c.name, fill, std::to_string(fillVoxels) + " voxels");
    char ratio[96];
    std::snprintf(ratio, sizeof ratio, "%llu voxels; %.1fx the flood fill's median",
                  (unsigned long long)peerVoxels, median(peer) / median(fill));
    printRow("peer: serial breadth-first fill", c.name, peer, ratio);
  }

  // A range-brush stroke of 20 dabs over the middle of the front view, clothes in range, shell erased.
  raycaster.setTransferFunction(baggagePreset(1.0));
  const auto shell = labelMask(bag, kBagShell);
  RenderSettings main = settings;
  main.view = VoxelView{shell.get(), false};
  (void)raycaster.render(front, main);
  BrushStroke stroke;
  stroke.lo = -400.0f;
  stroke.hi = 100.0f;
  stroke.radius = 30.0;
  for (int d = 0; d < 20; ++d) stroke.dabs.emplace_back(440.0 + 20.0 * d, 360.0);
  std::vector<double> dabs;
  std::size_t removed = 0;
  for (int r = 0; r < runs; ++r) removed = brushStroke(raycaster, front, main, *shell, stroke, &dabs)->activeVoxelCount();
  printRow("range brush dab, radius 30 px at 1280x720", "clothes", dabs,
           std::to_string(stroke.dabs.size()) + " dabs x " + std::to_string(runs) + " strokes; " + std::to_string(removed) +
               " voxels per stroke");

  raycaster.setTransferFunction(baggagePreset(3.0));
  for (const Case& c : {Case{"shuriken", kBagShuriken, 3.0}, Case{"engine block", kBagEngine, 3.0}}) {
    const auto object = labelMask(bag, c.label);
    std::uint64_t best = 0, current = 0;
    const auto view = timed(runs, [&] { (void)rankViewpoints(raycaster, *object, front, settings); });
    const auto ranked = rankViewpoints(raycaster, *object, front, settings);
    best = ranked.front().visiblePixels;
    for (const auto& v : ranked)
      if ((v.direction + front.forward()).length() < 1e-9) current = v.visiblePixels;
    printRow("best viewpoint, 26 directions at 64x64", c.name, view,
             std::to_string(best) + " px shown first, " + std::to_string(current) + " from the front");
  }
  return 0;
}
