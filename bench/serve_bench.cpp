// voxlens serve on the thesis' target, the 512^3 bag in a 1280x720 view, over loopback: 1 and 4
// clients at once. Each sends ten single inputs from a view at rest: the time to the first frame
// after each. Then each drags (a move every 20 ms, as a mouse sends them) for a few seconds:
// frames a second, their mean resolution scale and bytes (JPEG while moving). Its peer is the
// desktop viewer's time from the same input to its first frame, measured here on the window's
// own path (ViewerSession and FrameRenderer, the same calls in the same order), without a socket.
//
// Usage: voxlens_bench_serve [bag size] [seconds per run]. The server and its clients share this
// machine's cores; the 4-client rows say what each of 4 people sharing one server would see.
#include "FrameRenderer.h"
#include "ServeClient.h"
#include "Server.h"
#include "ViewerSession.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Simd.h>
#include <voxlens/sparse/Volume.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <thread>
#include <unistd.h>
#include <vector>

using namespace voxlens;

namespace {

constexpr int kWidth = 1280, kHeight = 720;

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double minimum(const std::vector<double>& v) { return v.empty() ? 0.0 : *std::min_element(v.begin(), v.end()); }

/// A wheel step in (even probes) or out (odd) at the middle of the view.
nlohmann::json wheelStep(int probe) { return {{"type", "wheel"}, {"x", kWidth / 2}, {"y", kHeight / 2}, {"wheel", probe % 2 ? -1 : 1}}; }

/// The desktop viewer's input-to-frame times for the probes: the event handled, the frame
/// requested at the progressive scale (the view moves), waited for and taken, as the window does;
/// then the full frame at rest before the next probe.
std::vector<double> desktopLatencyMs(const Volume& volume, int probes) {
  ViewerSession session(volume, kWidth, kHeight);
  FrameRenderer renderer(volume);
  std::uint64_t requested = 0, shown = 0;
  Image image;
  double msPerPixel = 0.0;
  const auto frame = [&](double scale) {
    FrameRequest r = mainViewRequest(session, scale);
    r.serial = ++requested;
    renderer.request(std::move(r));
    renderer.wait(requested);
    double ms = 0.0, shownScale = 1.0;
    renderer.take(shown, image, ms, shownScale);
    msPerPixel = ms / std::max(1.0, double(image.width) * double(image.height));
  };
  frame(1.0);
  std::vector<double> latencies;
  for (int probe = 0; probe < probes; ++probe) {
    const auto start = std::chrono::steady_clock::now();
    session.handle(InputEvent::fromJson(wheelStep(probe), "probe"));
    frame(interactiveScale(msPerPixel, kWidth, kHeight));
    latencies.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    frame(1.0);
  }
  return latencies;
}

}  // namespace

int main(int argc, char** argv) {
  const int size = argc > 1 ? std::atoi(argv[1]) : 512;
  const double seconds = argc > 2 ? std::atof(argv[2]) : 10.0;
  const auto dir = std::filesystem::temp_directory_path() / ("voxlens-bench-serve-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto bag = dir / "bag.vdb";
  writeVolume(synthBaggage(size), bag);
  serve::ServeOptions options;
  options.files = {bag};
  options.port = 0;
  serve::Server server(options);
  std::thread serving([&] { server.run(); });
  {
    // The volume is read on the first hello: done once, before anything is timed.
    serve::ServeClient warm(server.port(), server.token());
    warm.hello(kWidth, kHeight);
    warm.untilFullFrame();
  }
  std::printf("voxlens serve: bag %d^3, %dx%d, loopback, raycast target %s, %.0f s of dragging per run\n", size, kWidth, kHeight,
              simdTarget().c_str(), seconds);
  const std::vector<double> desktop = desktopLatencyMs(readVolume(bag), 10);
  std::printf("desktop viewer's path, input to its first frame: median %.0f ms (min %.0f)\n\n", median(desktop), minimum(desktop));
  std::printf("| clients | client | frames/s while dragging | mean resolution scale | KB per frame | input to its first frame, median (min) ms | / desktop median |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  std::fflush(stdout);
  for (const int clients : {1, 4}) {
    struct Run {
      serve::ServeClient::Drag drag;
      std::vector<double> latencyMs;
    };
    std::vector<Run> runs(static_cast<std::size_t>(clients), Run{});
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c)
      threads.emplace_back([&, c] {
        Run& run = runs[std::size_t(c)];
        serve::ServeClient client(server.port(), server.token(), std::chrono::seconds(300));
        client.hello(kWidth, kHeight);
        // One input at a time from a view at rest (a wheel step in, then out): the time to the
        // first frame after it, as a user sees the view answer. Then the drag.
        for (int probe = 0; probe < 10; ++probe) run.latencyMs.push_back(client.latencyOf(wheelStep(probe)).first * 1000.0);
        run.drag = client.drag(seconds, std::chrono::milliseconds(0), kWidth, kHeight);
      });
    for (std::thread& t : threads) t.join();
    for (int c = 0; c < clients; ++c) {
      const Run& run = runs[std::size_t(c)];
      const auto& d = run.drag;
      double scale = 0.0;
      for (const double v : d.scales) scale += v / double(std::max<std::size_t>(1, d.scales.size()));
      const double latency = median(run.latencyMs);
      std::printf("| %d | %d | %.1f | %.2f | %.0f | %.0f (%.0f) | %.2f |\n", clients, c, d.frames / seconds, scale,
                  d.frames ? d.bytes / d.frames / 1024.0 : 0.0, latency, minimum(run.latencyMs), latency / median(desktop));
      std::fflush(stdout);
    }
  }
  server.stop();
  serving.join();
  std::filesystem::remove_all(dir);
  return 0;
}
