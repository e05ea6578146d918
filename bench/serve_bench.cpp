// voxlens serve on the thesis' target, the 512^3 bag in a 1280x720 view, over loopback: 1 and 4
// clients drag at once (a move every 20 ms, as a mouse sends them) for a few seconds each. Per
// client: frames a second while dragging, the time from an input to the next frame that arrives,
// beside the server's own render time of that frame (the desktop viewer's frame time: the same
// FrameRenderer), and the bytes per frame (JPEG while moving, PNG at rest).
//
// Usage: voxlens_bench_serve [bag size] [seconds per run]. The server and its clients share this
// machine's cores; the 4-client rows say what each of 4 people sharing one server would see.
#include "ServeClient.h"
#include "Server.h"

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
  std::printf("| clients | client | frames/s | input to next frame, median (min) ms | render ms, median | latency / render | KB per frame |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const int clients : {1, 4}) {
    std::vector<serve::ServeClient::Drag> drags(static_cast<std::size_t>(clients), serve::ServeClient::Drag{});
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c)
      threads.emplace_back([&, c] {
        serve::ServeClient client(server.port(), server.token());
        client.hello(kWidth, kHeight);
        client.untilFullFrame();
        drags[std::size_t(c)] = client.drag(seconds, std::chrono::milliseconds(0), kWidth, kHeight);
      });
    for (std::thread& t : threads) t.join();
    for (int c = 0; c < clients; ++c) {
      const auto& d = drags[std::size_t(c)];
      std::vector<double> latencyMs;
      for (const double s : d.latencies) latencyMs.push_back(s * 1000.0);
      const double render = median(d.renderMs);
      std::printf("| %d | %d | %.1f | %.0f (%.0f) | %.0f | %.2f | %.0f |\n", clients, c, d.frames / seconds, median(latencyMs),
                  minimum(latencyMs), render, render > 0 ? median(latencyMs) / render : 0.0, d.frames ? d.bytes / d.frames / 1024.0 : 0.0);
    }
  }
  server.stop();
  serving.join();
  std::filesystem::remove_all(dir);
  return 0;
}
