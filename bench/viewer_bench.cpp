// The viewer's responsiveness on the thesis' target: the 512^3 bag in a 1280x720 view. Replays
// a rotation drag through the session model and renders each frame through the window's own
// render thread (FrameRenderer: the same request, wait and take, in the same order): at the
// progressive scale while the view moves (interactiveScale from the last frame's cost per
// pixel), then one full frame after the last input. Beside it, the same drag at full resolution.
//
// Usage: voxlens_bench_viewer [bag size] [moves]. Timed in-process (TBB does not work in forked children).
#include "FrameRenderer.h"
#include "ViewerSession.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Simd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

using namespace voxlens;

namespace {

/// A session's frames through a render thread of its own, as the window renders them.
struct Window {
  ViewerSession session;
  FrameRenderer renderer;
  std::uint64_t requested = 0, shown = 0;
  Image image;  // the frame shown, its memory traded with the render thread as the window does
  explicit Window(const Volume& volume) : session(volume, 1280, 720), renderer(volume) {}
};

/// Requests the session's frame at a scale and waits for it: the milliseconds from the request
/// to the frame in hand.
double renderMs(Window& window, double scale, int* pixels = nullptr) {
  const auto start = std::chrono::steady_clock::now();
  FrameRequest r = mainViewRequest(window.session, scale);
  r.serial = ++window.requested;
  window.renderer.request(std::move(r));
  window.renderer.wait(window.requested);
  double ms = 0.0, shownScale = 1.0;
  window.renderer.take(window.shown, window.image, ms, shownScale);
  if (pixels) *pixels = window.image.width * window.image.height;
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
Series drag(Window& window, int moves, ScaleOf&& scaleOf, double& meanScale) {
  ViewerSession& session = window.session;
  session.handle(InputEvent{0.0, input::Press{{640.0, 360.0}}});
  Series series;
  double msPerPixel = 0.0, scales = 0.0;
  for (int m = 1; m <= moves; ++m) {
    session.handle(InputEvent{m * 0.1, input::Move{{640.0 + 6 * m, 360.0}}});
    const double scale = scaleOf(msPerPixel);
    int pixels = 0;
    series.ms.push_back(renderMs(window, scale, &pixels));
    msPerPixel = series.ms.back() / std::max(1, pixels);
    scales += scale;
  }
  session.handle(InputEvent{moves * 0.1, input::Release{{640.0 + 6 * moves, 360.0}}});
  meanScale = scales / moves;
  return series;
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const int moves = argc > 2 ? std::atoi(argv[2]) : 30;
  std::printf("synthetic bag %d^3, 1280x720 view, default preset, a rotation drag of %d moves\n", size, moves);
  const Volume bag = synthBaggage(size);
  std::printf("raycast kernel: %s (%d rays per vector)\n", simdTarget().c_str(), simdLanes());
  Window progressive(bag);
  const double opening = renderMs(progressive, 1.0);  // the opening frame: masks and block values are made
  double progressiveScale = 0.0, fullScale = 0.0;
  const Series interactive = drag(progressive, moves, [](double msPerPixel) { return interactiveScale(msPerPixel, 1280, 720); },
                                  progressiveScale);
  const double settle = renderMs(progressive, 1.0);  // the full frame after the last input

  Window full(bag);
  (void)renderMs(full, 1.0);
  const Series everyFrameFull = drag(full, moves, [](double) { return 1.0; }, fullScale);

  std::printf("\n| frames | ms per frame (min / median) | frames per second (median) | mean resolution scale |\n|---|---|---|---|\n");
  std::printf("| voxlens view: progressive while dragging | %.0f / %.0f | %.1f | %.2f |\n", interactive.min(), interactive.median(),
              1000.0 / interactive.median(), progressiveScale);
  std::printf("| peer: the same drag at full resolution | %.0f / %.0f | %.1f | 1.00 |\n", everyFrameFull.min(), everyFrameFull.median(),
              1000.0 / everyFrameFull.median());
  std::printf("\nopening frame: %.0f ms; full frame after the last input: %.0f ms (target: 250 ms); interactive target: 15 frames/s\n",
              opening, settle);
  std::printf("transfer functions given to the render thread: %llu (one: the frames stay warm)\n",
              (unsigned long long)progressive.renderer.transferFunctionChanges());
  std::printf("ratio: full-resolution drag frames take %.1fx the progressive ones (medians)\n",
              everyFrameFull.median() / interactive.median());
  return 0;
}
