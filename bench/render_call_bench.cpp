// The C++ side of the Python render benchmark (bench/python_render_bench.py): one library render
// of a .vdb, warm (the raycaster and its transfer function kept, as the Python module keeps
// them), timed in this process. Prints "min median" in ms.
#include "BenchUtil.h"

#include <voxlens/render/Camera.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/TransferFunction.h>

#include <cstdlib>

using namespace voxlens;

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: voxlens_bench_render_call FILE.vdb WIDTH HEIGHT RUNS\n");
    return 2;
  }
  const Volume volume = readVolume(argv[1]);
  RenderSettings settings;
  settings.width = std::atoi(argv[2]);
  settings.height = std::atoi(argv[3]);
  const int runs = std::atoi(argv[4]);
  Raycaster raycaster(volume);
  raycaster.setTransferFunction(namedTransferFunction("baggage", 2.0, volume.info));
  const Camera camera = Camera::opening(raycaster.worldBounds(), volume.info.frame);
  const bench::Measurement m = bench::measureWarm("render", runs, [&] { raycaster.render(camera, settings); });
  std::printf("%.3f %.3f\n", m.min() * 1e3, m.median() * 1e3);
  return 0;
}
