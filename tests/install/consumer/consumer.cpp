// Builds a ball from a dense array (values falling linearly from the centre, 50 at radius 15), writes and reads it back, renders it and meshes it, through
// the installed headers and libraries. Prints what it found; exits 1 if any of it is wrong.
#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Camera.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/TransferFunction.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) {
  using namespace voxlens;
  const int n = 48;
  DenseSource ball{openvdb::Coord(n), [](int z0, int z1, float* out) {
                     for (int z = z0; z < z1; ++z)
                       for (int y = 0; y < n; ++y)
                         for (int x = 0; x < n; ++x)
                           *out++ = float(std::max(0.0, 100.0 * (1.0 - std::hypot(x - 23.5, y - 23.5, z - 23.5) / 30.0)));
                   }};
  VolumeInfo info;
  info.source = "consumer ball";
  const float threshold = 50.0f;
  const std::filesystem::path file = std::filesystem::path(argc > 1 ? argv[1] : ".") / "ball.vdb";
  writeVolume(makeVolume(ball, info, &threshold), file);
  const Volume volume = readVolume(file);
  Raycaster raycaster(volume);
  raycaster.setTransferFunction(densityPreset(0.0f, 100.0f));
  const Image image = raycaster.render(Camera::fitted(raycaster.worldBounds(), 30, 20), RenderSettings{});
  const Rgba centre = image.at(image.width / 2, image.height / 2), corner = image.at(0, 0);
  const Mesh mesh = extractIsosurface(*volume.grid, 50.0f);
  const double area = meshFacts(mesh).area, sphere = 4.0 * M_PI * 15.0 * 15.0;
  std::printf("centre alpha %.3f, corner alpha %.3f, mesh area %.1f (sphere %.1f)\n", centre.a, corner.a, area, sphere);
  return centre.a > 0.5f && corner.a == 0.0f && std::abs(area - sphere) < 0.02 * sphere ? 0 : 1;
}
