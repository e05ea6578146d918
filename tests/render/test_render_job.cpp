// The render job (RenderJob.h): stereo pairs against parallel pinhole geometry, brush strokes in
// order against the scene's ground truth, the surface layer, and the combinations it refuses.
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/render/RenderJob.h>

#include <cmath>

namespace voxlens {
namespace {

using test::frontCamera;
using test::shellAndSphere;

using openvdb::Coord;
using openvdb::Vec3d;

/// Only the sphere is visible: opaque white above 0.6.
TransferFunction sphereOnly() {
  return TransferFunction::fromJson(R"({"colors": [[0, 1, 1, 1]], "opacities": [[0.59, 0], [0.6, 1], [1, 1]]})", "sphere");
}

/// The opacity-weighted mean column of an image's left or right part.
double meanColumn(const Image& image, int x0, int x1) {
  double weight = 0.0, sum = 0.0;
  for (int y = 0; y < image.height; ++y)
    for (int x = x0; x < x1; ++x) {
      weight += image.at(x, y).a;
      sum += image.at(x, y).a * (x + 0.5 - x0);
    }
  return sum / weight;
}

RenderJob jobAt(const Camera& camera, int width, int height) {
  RenderJob job;
  job.camera = camera;
  job.settings.width = width;
  job.settings.height = height;
  return job;
}

TEST(RenderJob, AStereoPairIsTwoParallelEyesHalfTheFrameWide) {
  const Volume volume = shellAndSphere();
  Raycaster raycaster(volume);
  raycaster.setTransferFunction(sphereOnly());
  const Camera camera = frontCamera();
  for (const int width : {160, 161}) {
    RenderJob job = jobAt(camera, width, 100);
    job.stereo = StereoPair{};
    const Image pair = RenderView(volume, raycaster, std::move(job)).frame();
    ASSERT_EQ(pair.width, width);
    ASSERT_EQ(pair.height, 100);
    // Each half is the view from an eye moved sideways by half of 1/30 of the distance, looking
    // the same way.
    const int leftWidth = width / 2;
    const double half = camera.distance / 60.0;
    for (const int side : {-1, 1}) {
      Camera eye = camera;
      eye.target += camera.right() * (side * half);
      RenderSettings settings;
      settings.width = side < 0 ? leftWidth : width - leftWidth;
      settings.height = 100;
      const Image alone = raycaster.render(eye, settings);
      const int x0 = side < 0 ? 0 : leftWidth;
      float worst = 0.0f;
      for (int y = 0; y < 100; ++y)
        for (int x = 0; x < alone.width; ++x) {
          const Rgba &a = alone.at(x, y), &b = pair.at(x0 + x, y);
          worst = std::max({worst, std::abs(a.r - b.r), std::abs(a.g - b.g), std::abs(a.b - b.b), std::abs(a.a - b.a)});
        }
      EXPECT_EQ(worst, 0.0f) << "eye " << side << " of a " << width << " px pair";
    }
    // Parallel pinholes: the sphere at the target's depth shifts by f * (separation / 2) / depth
    // pixels in each eye, away from the eye's side (f = (h / 2) / tan(fov / 2)).
    const double focal = 50.0 / std::tan(10.0 * M_PI / 180.0), disparity = focal * half / camera.distance;
    EXPECT_NEAR(meanColumn(pair, 0, leftWidth) - leftWidth / 2.0, disparity, 0.15);
    EXPECT_NEAR(meanColumn(pair, leftWidth, width) - (width - leftWidth) / 2.0, -disparity, 0.15);
  }
  RenderJob narrow = jobAt(camera, 1, 100);
  narrow.stereo = StereoPair{};
  EXPECT_NE(test::errorOf([&] { RenderView(volume, raycaster, std::move(narrow)).frame(); }).find("at least 2 pixels wide"),
            std::string::npos);
}

TEST(RenderJob, BrushStrokesApplyInOrderToTheHiddenVoxels) {
  const Volume volume = shellAndSphere();
  Raycaster raycaster(volume);
  raycaster.setTransferFunction(TransferFunction::fromJson(
      R"({"colors": [[0, 0.5, 0.5, 0.5], [1, 1, 1, 1]], "opacities": [[0, 0], [0.3, 0.05], [0.59, 0.05], [0.6, 1], [1, 1]]})", "shell and sphere"));
  BrushStroke cut;
  cut.lo = 0.2f;  // the shell, not the sphere
  cut.hi = 0.4f;
  cut.radius = 8.0;
  cut.dabs = {{80.0, 50.0}};
  BrushStroke putBack = cut;
  putBack.mode = BrushMode::Restore;

  RenderJob job = jobAt(frontCamera(), 160, 100);
  job.brushes = {cut};
  const RenderView cutView(volume, raycaster, std::move(job));
  const openvdb::MaskGrid& hidden = *cutView.voxels().hidden;
  ASSERT_EQ(cutView.brushResults().size(), 1u);
  EXPECT_GT(cutView.brushResults()[0].voxels, 1000u);
  EXPECT_EQ(hidden.activeVoxelCount(), cutView.brushResults()[0].voxels);
  // The sphere shields what lies behind it: every removed voxel is shell in front of it, towards
  // the eye (+z), and within the dab's cylinder around the axis.
  const auto values = volume.grid->getConstAccessor();
  for (auto v = hidden.cbeginValueOn(); v; ++v) {
    const Coord c = v.getCoord();
    EXPECT_FLOAT_EQ(values.getValue(c), 0.3f);
    EXPECT_GT(c.z(), 31.5 + 19.0) << c;
    EXPECT_LT(std::hypot(c.x() - 31.5, c.y() - 31.5), 8.0) << c;
  }
  // The cut opens a window onto the sphere: the centre pixel is brighter than without it.
  const Image plain = RenderView(volume, raycaster, jobAt(frontCamera(), 160, 100)).frame();
  EXPECT_GT(cutView.frame().at(80, 50).r, plain.at(80, 50).r + 0.05f);

  // Restoring with the same dabs puts back exactly what the cut took.
  RenderJob both = jobAt(frontCamera(), 160, 100);
  both.brushes = {cut, putBack};
  const RenderView restored(volume, raycaster, std::move(both));
  ASSERT_EQ(restored.brushResults().size(), 2u);
  EXPECT_EQ(restored.brushResults()[1].mode, BrushMode::Restore);
  EXPECT_EQ(restored.brushResults()[1].voxels, restored.brushResults()[0].voxels);
  EXPECT_EQ(restored.voxels().hidden->activeVoxelCount(), 0u);

  RenderJob kept = jobAt(frontCamera(), 160, 100);
  kept.voxels.kept = openvdb::MaskGrid::create();
  kept.brushes = {cut};
  EXPECT_NE(test::errorOf([&] { RenderView(volume, raycaster, std::move(kept)); }).find("cannot be combined with --only"),
            std::string::npos);
}

TEST(RenderJob, TheSurfaceLayerAndTheCombinationsItRefuses) {
  const Volume volume = shellAndSphere();
  Raycaster raycaster(volume);
  raycaster.setTransferFunction(sphereOnly());
  const Camera camera = frontCamera();
  RenderJob alone = jobAt(camera, 101, 101);
  alone.surfaceIso = 0.65f;
  alone.surfaceAlone = true;
  const Image surface = RenderView(volume, raycaster, std::move(alone)).frame();
  // Opaque in the sphere's silhouette (radius atan(20 / 200) / tan(10 degrees) * 50.5 px), in
  // the transfer function's colour at the iso-value, and clear outside it.
  int covered = 0;
  for (const Rgba& p : surface.pixels) {
    EXPECT_TRUE(p.a == 0.0f || p.a == 1.0f);
    covered += p.a > 0.0f;
  }
  const double radius = std::tan(std::asin(20.0 / camera.distance)) / std::tan(10.0 * M_PI / 180.0) * 50.5;
  EXPECT_NEAR(std::sqrt(covered / M_PI), radius, 1.0);
  EXPECT_GT(surface.at(50, 50).r, 0.5f);

  RenderJob empty = jobAt(camera, 101, 101);
  empty.surfaceIso = 5.0f;
  EXPECT_NE(test::errorOf([&] { RenderView(volume, raycaster, std::move(empty)); }).find("empty mesh: no surface at iso-value 5"),
            std::string::npos);
  for (const bool stereo : {true, false}) {
    RenderJob lensed = jobAt(camera, 101, 101);
    lensed.lens = LensRequest{};
    lensed.lens->params.center = openvdb::Vec2d(50, 50);
    lensed.lens->params.tMin = 150.0;
    if (stereo) lensed.stereo = StereoPair{};
    else lensed.surfaceIso = 0.65f;
    EXPECT_NE(test::errorOf([&] { RenderView(volume, raycaster, std::move(lensed)); }).find("the lens cannot be combined with"),
              std::string::npos);
  }
  // A turntable's first frame is the view itself; the box of shell looks otherwise from 45 degrees.
  raycaster.setTransferFunction(TransferFunction::fromJson(R"({"colors": [[0, 1, 1, 1]], "opacities": [[0, 0], [0.3, 0.05], [1, 1]]})", "shell"));
  RenderView turning(volume, raycaster, jobAt(camera, 64, 48));
  EXPECT_EQ(test::maxDifference(turning.turntableFrame(0, 8), turning.frame()), 0.0f);
  EXPECT_GT(test::maxDifference(turning.turntableFrame(1, 8), turning.frame()), 0.1f);
  EXPECT_THROW(turning.turntableFrame(4, 4), Error);
}

}  // namespace
}  // namespace voxlens
