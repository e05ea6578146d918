// The viewer's responsiveness on the thesis' target: the 512^3 bag in a 1280x720 view. Replays
// a rotation drag through the session model and renders each frame as the window does: at the
// progressive scale while the view moves (interactiveScale from the last frame's cost per
// pixel), then one full frame after the last input. Beside it, the same drag at full resolution.
//
// Usage: voxlens_bench_viewer [bag size] [moves]. Timed in-process (TBB does not work in forked children).
#include "ViewerSession.h"
#include "ViewerWindow.h"

#include <voxlens/ingest/Synth.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

using namespace voxlens;

namespace {

double renderMs(const ViewerSession& session, double scale, int* pixels = nullptr) {
  static Image image;  // reused, as the viewer's render thread does
  const auto start = std::chrono::steady_clock::now();
  session.raycaster().render(session.camera(), session.settings(scale), image);
  if (pixels) *pixels = image.width * image.height;
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

struct Series {
  std::vector<double> ms;
  double min() const { return *std::min_element(ms.begin(), ms.end()); }
  double median() const {
    auto s = ms;
    std::sort(s.begin(), s.end());
    return s[s.size() / 2];
  }
};

/// Drags from the middle of the view to the right, one event per frame; renders each frame at
/// scaleOf(msPerPixel) and returns the frame times.
template <typename ScaleOf>
Series drag(ViewerSession& session, int moves, ScaleOf&& scaleOf, double& meanScale) {
  InputEvent e;
  e.type = "press";
  e.x = 640, e.y = 360;
  session.handle(e);
  Series series;
  double msPerPixel = 0.0, scales = 0.0;
  for (int m = 1; m <= moves; ++m) {
    e.type = "move";
    e.x = 640 + 6 * m;
    e.time = m * 0.1;
    session.handle(e);
    const double scale = scaleOf(msPerPixel);
    int pixels = 0;
    series.ms.push_back(renderMs(session, scale, &pixels));
    msPerPixel = series.ms.back() / std::max(1, pixels);
    scales += scale;
  }
  e.type = "release";
  session.handle(e);
  meanScale = scales / moves;
  return series;
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int moves = argc > 2 ? std::atoi(argv[2]) : 30;
  std::printf("synthetic bag %d^3, 1280x720 view, default preset, a rotation drag of %d moves\n", size, moves);
  ViewerSession progressive(synthBaggage(size), 1280, 720);
  (void)renderMs(progressive, 1.0);  // the opening frame
  double progressiveScale = 0.0, fullScale = 0.0;
  const Series interactive = drag(progressive, moves, [](double msPerPixel) { return interactiveScale(msPerPixel, 1280, 720); },
                                  progressiveScale);
  const double settle = renderMs(progressive, 1.0);  // the full frame after the last input

  ViewerSession full(synthBaggage(size), 1280, 720);
  const Series everyFrameFull = drag(full, moves, [](double) { return 1.0; }, fullScale);

  std::printf("\n| frames | ms per frame (min / median) | frames per second (median) | mean resolution scale |\n|---|---|---|---|\n");
  std::printf("| voxlens view: progressive while dragging | %.0f / %.0f | %.1f | %.2f |\n", interactive.min(), interactive.median(),
              1000.0 / interactive.median(), progressiveScale);
  std::printf("| peer: the same drag at full resolution | %.0f / %.0f | %.1f | 1.00 |\n", everyFrameFull.min(), everyFrameFull.median(),
              1000.0 / everyFrameFull.median());
  std::printf("\nfull frame after the last input: %.0f ms (target: 300 ms); interactive target: 10 frames/s\n", settle);
  std::printf("ratio: full-resolution drag frames take %.1fx the progressive ones (medians)\n",
              everyFrameFull.median() / interactive.median());
  return 0;
}
