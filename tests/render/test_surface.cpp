// Embree-traced surfaces: the silhouette of an extracted sphere, picking, and the hybrid view in
// which volume rays stop at the surface.
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/render/Mesh.h>
#include <voxlens/render/Surface.h>

#include <cmath>

namespace voxlens {
namespace {

using test::frontCamera;
using test::shellAndSphere;

using openvdb::Coord;
using openvdb::Vec3d;

TEST(Surface, SilhouetteAndPickMatchTheSphere) {
  const Volume volume = shellAndSphere();
  const Mesh mesh = extractIsosurface(*volume.grid, 0.65f);
  const SurfaceRenderer surface(mesh);
  RenderSettings settings;
  settings.width = settings.height = 201;
  const Camera camera = frontCamera();
  const Image image = surface.render(camera, settings, Rgba{1.0f, 1.0f, 1.0f, 1.0f});
  int covered = 0;
  for (const Rgba& p : image.pixels) covered += p.a > 0.0f;
  const double expected = std::tan(std::asin(20.0 / camera.distance)) / std::tan(10.0 * M_PI / 180.0) * 100.5;
  EXPECT_NEAR(std::sqrt(covered / M_PI), expected, 1.0);
  const auto hit = surface.pick(camera, 201, 201, 100.5, 100.5);
  ASSERT_TRUE(hit);
  EXPECT_NEAR((*hit - Vec3d(31.5)).length(), 20.0, 0.1);
  EXPECT_GT(hit->z(), 31.5);  // the front of the sphere, towards the eye
  EXPECT_NEAR(image.depth[100 * 201 + 100], camera.distance - 20.0, 0.2);
  EXPECT_FALSE(surface.pick(camera, 201, 201, 2.0, 2.0));
}

TEST(Surface, VolumeRaysStopAtTheSurface) {
  const Volume volume = shellAndSphere();
  const Mesh mesh = extractIsosurface(*volume.grid, 0.65f);
  const SurfaceRenderer surface(mesh);
  Raycaster raycaster(volume);
  // Only the shell is visible in the volume; the sphere inside it only as the surface.
  raycaster.setTransferFunction(TransferFunction({{0, 0.2f, 0.4f, 1.0f}, {1, 0.2f, 0.4f, 1.0f}},
                                                 {{0.2f, 0.0f}, {0.3f, 0.02f}, {0.4f, 0.0f}}));
  RenderSettings settings;
  settings.width = settings.height = 101;
  settings.shading.enabled = false;
  const Camera camera = frontCamera();
  const Image layer = surface.render(camera, settings, Rgba{1.0f, 0.9f, 0.8f, 1.0f});
  settings.behind = &layer;
  const Image hybrid = raycaster.render(camera, settings);
  settings.behind = nullptr;
  const Image volumeOnly = raycaster.render(camera, settings);
  const size_t centre = 50 * 101 + 50, corner = 5 * 101 + 5;
  // At the centre: the shell in front of the sphere, then the opaque surface.
  ASSERT_TRUE(std::isfinite(layer.depth[centre]));
  EXPECT_NEAR(hybrid.pixels[centre].a, 1.0f, 1e-6);
  EXPECT_LT(volumeOnly.pixels[centre].a, 0.9f);
  // The shell in front of the surface keeps its share: out = volume-front + (1 - a) * surface.
  const Rgba& front = hybrid.pixels[centre];
  EXPECT_GT(front.b, layer.pixels[centre].b * 0.5f);
  EXPECT_LT(front.r, layer.pixels[centre].r);
  // Where no surface is hit, the hybrid is the volume alone.
  EXPECT_FALSE(std::isfinite(layer.depth[corner]));
  EXPECT_EQ(hybrid.pixels[corner].a, volumeOnly.pixels[corner].a);
  // Layers of another size are refused.
  Image small(10, 10);
  settings.behind = &small;
  EXPECT_NE(test::errorOf([&] { raycaster.render(camera, settings); }).find("frame's size"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
