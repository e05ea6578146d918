// The viewer's measurements and daily-use details: rulers against the known distance between
// two cubes, the probe against the analytic mean of a sphere cut by a flat surface, the readout's
// patient frame, separation as a toggle on two cubes joined by a bar, and a toolbar that fits
// every window size (screenshots under Xvfb).
#include "ViewerTestUtil.h"

#include <cmath>
#include <fstream>

namespace voxlens {
namespace {

using namespace test;
using openvdb::Coord;
using openvdb::Vec3d;

/// A dense volume of `dims` voxels of `spacing` mm whose value at voxel (x, y, z) is `value`.
Volume analyticVolume(const Coord& dims, const Vec3d& spacing, const std::string& units, const std::function<float(int, int, int)>& value) {
  DenseSource source{dims, [=](int z0, int z1, float* out) {
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < dims.y(); ++y)
                           for (int x = 0; x < dims.x(); ++x) *out++ = value(x, y, z);
                     }};
  VolumeInfo info;
  info.spacing = spacing;
  info.units = units;
  info.modality = units == "HU" ? "CT" : "density";
  info.frame = units == "HU" ? "LPS" : "";
  info.source = "analytic";
  return makeVolume(source, info);
}

/// A left click (press and release where they are) at a pixel.
void click(ViewerSession& session, double time, const openvdb::Vec2d& at, int mods = 0) {
  session.handle(event("press", time, at.x(), at.y(), "", mods));
  session.handle(event("release", time + 0.01, at.x(), at.y(), "", mods));
}

TEST(Viewer, ARulerMeasuresTheDistanceBetweenTwoCubesInMm) {
  // Two cubes of 16 voxels of 0.8 x 0.8 x 1.5 mm, their centres 48 voxels apart along x:
  // 38.4 mm between the centres of their faces towards the viewer (+z).
  const Vec3d spacing(0.8, 0.8, 1.5);
  const auto inCube = [](int x, int y, int z, int x0) { return x >= x0 && x < x0 + 16 && y >= 24 && y < 40 && z >= 16 && z < 32; };
  const Volume cubes = analyticVolume(Coord(96, 64, 48), spacing, "density", [&](int x, int y, int z) {
    return inCube(x, y, z, 12) || inCube(x, y, z, 60) ? 1000.0f : 0.0f;
  });
  ViewerSession session(cubes, kWidth, kHeight);
  // The centres of the faces towards the camera: the last voxels' outer faces at index z 31.5.
  const Vec3d faceA = Vec3d(19.5, 31.5, 31.5) * spacing, faceB = Vec3d(67.5, 31.5, 31.5) * spacing;
  ASSERT_GT(session.camera().eye().z(), faceA.z()) << "the opening view looks at the cubes' +z faces";
  const auto pixelA = session.camera().project(faceA, kWidth, kHeight), pixelB = session.camera().project(faceB, kWidth, kHeight);
  session.handle(event("tool", 0.0, 0, 0, "ruler"));
  click(session, 0.1, pixelA);
  EXPECT_TRUE(session.rulerStart());
  EXPECT_TRUE(session.rulers().empty());
  // The second press of a double-click on the first point places nothing.
  click(session, 0.2, pixelA);
  session.handle(event("double", 0.21, pixelA.x(), pixelA.y()));
  EXPECT_TRUE(session.rulers().empty());
  // A drag turns the view and places no point.
  const Camera before = session.camera();
  session.handle(event("press", 0.3, 300, 100));
  session.handle(event("move", 0.31, 290, 100));
  session.handle(event("move", 0.32, 300, 100));
  session.handle(event("release", 0.33, 300, 100));
  EXPECT_TRUE(session.rulers().empty());
  session.handle(event("move", 0.34, 310, 100));  // hovering moves nothing
  EXPECT_EQ(session.camera().orientation.eq(before.orientation), true);
  click(session, 0.4, pixelB);
  ASSERT_EQ(session.rulers().size(), 1u) << session.message();
  EXPECT_NEAR(session.rulers()[0].lengthMm(), (faceB - faceA).length(), 0.5) << session.message();
  EXPECT_NE(session.message().find(" mm"), std::string::npos) << session.message();
  EXPECT_NEAR(session.state()["rulers"][0]["mm"].get<double>(), 38.4, 0.5);

  // Rulers are kept in snapshots and in the session beside the data.
  session.handle(event("key", 0.5, 0, 0, "space"));
  session.handle(event("key", 0.6, 0, 0, "delete"));
  EXPECT_TRUE(session.rulers().empty());
  session.handle(event("restore", 0.7, 0, 0, "0"));
  ASSERT_EQ(session.rulers().size(), 1u);
  TempDir dir;
  writeVolume(cubes, dir / "cubes.vdb");
  session.saveSession(dir / "cubes.vdb");
  ViewerSession again(cubes, kWidth, kHeight);
  ASSERT_TRUE(again.restoreSession(dir / "cubes.vdb")) << again.message();
  ASSERT_EQ(again.rulers().size(), 1u);
  EXPECT_NEAR(again.rulers()[0].lengthMm(), session.rulers()[0].lengthMm(), 1e-9);
  ASSERT_EQ(again.snapshots().size(), 1u);
  EXPECT_EQ(again.snapshots()[0].rulers.size(), 1u);
  // Delete cancels a ruler being placed before it removes one.
  again.handle(event("tool", 1.0, 0, 0, "ruler"));
  click(again, 1.1, pixelA);
  again.handle(event("key", 1.2, 0, 0, "delete"));
  EXPECT_FALSE(again.rulerStart());
  EXPECT_EQ(again.rulers().size(), 1u);
}

TEST(Viewer, ShiftClickProbesTheMeanOfASphereCutByTheSurface) {
  // CT in HU: tissue of 40 HU below index z 40, air of -1000 HU above, voxels of 0.5 mm. A
  // sphere about a point at height h above the flat surface holds tissue in the fraction
  // 1/2 - 3h/(4r) + h^3/(4r^3) of its volume.
  constexpr float kTissue = 40.0f, kAir = -1000.0f;
  constexpr double kSpacing = 0.5, kSurfaceMm = 40 * kSpacing - 0.5 * kSpacing;  // between voxel centres 39 and 40
  const Volume slab = analyticVolume(Coord(64, 64, 64), Vec3d(kSpacing), "HU", [](int, int, int z) { return z < 40 ? kTissue : kAir; });
  ViewerSession session(slab, kWidth, kHeight, "superior");  // looking down on the surface
  session.handle(event("probe-radius", 0.0, 0, 0, "8"));
  EXPECT_THROW(session.handle(event("probe-radius", 0.01, 0, 0, "-1")), Error);
  EXPECT_EQ(session.probeRadius(), 8.0);
  // The centre of the surface, where the view's ray meets it.
  const Vec3d middle(15.75, 15.75, kSurfaceMm);
  const auto pixel = session.camera().project(middle, kWidth, kHeight);
  click(session, 0.1, pixel, input::kShift);
  ASSERT_TRUE(session.probe()) << session.message();
  const Probe& probe = *session.probe();
  EXPECT_LT((probe.centre - middle).length(), 1.5) << "the probe is centred on the visible point";
  const double r = 8.0, h = probe.centre.z() - kSurfaceMm;
  const double tissue = 0.5 - 3.0 * h / (4.0 * r) + h * h * h / (4.0 * r * r * r);
  EXPECT_NEAR(probe.facts.mean, kAir + (kTissue - kAir) * tissue, 0.015 * (kTissue - kAir)) << session.message();
  EXPECT_EQ(probe.facts.min, kAir);
  EXPECT_EQ(probe.facts.max, kTissue);
  // The sphere's voxels: about 4/3 pi r^3 of them, exactly those whose centres are within r.
  EXPECT_NEAR(double(probe.facts.voxels), 4.0 / 3.0 * M_PI * r * r * r / std::pow(kSpacing, 3), 0.02 * double(probe.facts.voxels));
  std::uint64_t inside = 0;
  double sum = 0.0;
  for (int z = 0; z < 64; ++z)
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        if ((Vec3d(x, y, z) * kSpacing - probe.centre).length() <= r) ++inside, sum += z < 40 ? kTissue : kAir;
  EXPECT_EQ(probe.facts.voxels, inside);
  EXPECT_NEAR(probe.facts.mean, sum / double(inside), 1e-6);
  EXPECT_NE(session.message().find("mean "), std::string::npos);
  EXPECT_NE(session.message().find(" HU, sd "), std::string::npos) << session.message();
  EXPECT_NEAR(session.state()["probe"]["mean"].get<double>(), probe.facts.mean, 1e-9);
  // A click without shift probes nothing new; the readout gives the patient frame.
  session.handle(event("move", 0.2, pixel.x(), pixel.y()));
  EXPECT_NE(session.status().find(" mm LPS, depth "), std::string::npos) << session.status();
  EXPECT_EQ(ViewerSession(bag(), kWidth, kHeight).info().frame, "") << "the synthetic bag states no patient frame";
}

TEST(Viewer, SeparationIsAToggleThatGrowsTheLastSelectionAgain) {
  // Two cubes of one density joined by a bar two voxels thick: one object kept together, two
  // when separated (erosion cuts the bar).
  const auto inA = [](int x, int y, int z) { return x >= 12 && x < 28 && y >= 24 && y < 40 && z >= 16 && z < 32; };
  const auto inB = [](int x, int y, int z) { return x >= 34 && x < 50 && y >= 24 && y < 40 && z >= 16 && z < 32; };
  const auto inBar = [](int x, int y, int z) { return x >= 28 && x < 34 && y >= 31 && y < 33 && z >= 23 && z < 25; };
  const Volume joined = analyticVolume(Coord(64, 64, 48), Vec3d(1.0), "density", [&](int x, int y, int z) {
    return inA(x, y, z) || inB(x, y, z) || inBar(x, y, z) ? 1000.0f : 0.0f;
  });
  const auto count = [](const openvdb::MaskGrid& mask, auto&& in) {
    std::uint64_t n = 0;
    for (auto v = mask.cbeginValueOn(); v; ++v) n += in(v.getCoord().x(), v.getCoord().y(), v.getCoord().z());
    return n;
  };
  constexpr std::uint64_t kCube = 16 * 16 * 16;
  ViewerSession session(joined, kWidth, kHeight);
  EXPECT_TRUE(session.separating());
  const auto onA = session.camera().project(Vec3d(19.5, 31.5, 31.5), kWidth, kHeight);
  session.handle(event("tool", 0.0, 0, 0, "select"));
  session.handle(event("separate", 0.1, 0, 0, "off"));
  session.handle(event("double", 0.2, onA.x(), onA.y()));
  ASSERT_EQ(session.edits().state().selections.size(), 1u) << session.message();
  const auto together = session.edits().state().selections[0].mask;
  EXPECT_GE(count(*together, inB), kCube * 95 / 100) << "kept together, the pick takes both cubes";
  // One click: the same pick grows again, separated, in place of the first.
  session.handle(event("separate", 0.3, 0, 0, "on"));
  ASSERT_EQ(session.edits().state().selections.size(), 1u);
  const auto& apart = *session.edits().state().selections[0].mask;
  EXPECT_GE(count(apart, inA), kCube * 95 / 100);
  EXPECT_EQ(count(apart, inB), 0u) << "separated, cube B is left out";
  EXPECT_TRUE(session.state()["separate"].get<bool>());
  // Undo leaves no selection behind: the first one was replaced, not stacked.
  session.handle(event("key", 0.4, 0, 0, "z", input::kCtrl));
  EXPECT_TRUE(session.edits().state().selections.empty());
  // The eraser's last erasure grows again too.
  session.handle(event("key", 0.5, 0, 0, "y", input::kCtrl));
  session.handle(event("tool", 0.6, 0, 0, "eraser"));
  const auto onB = session.camera().project(Vec3d(41.5, 31.5, 31.5), kWidth, kHeight);
  session.handle(event("double", 0.7, onB.x(), onB.y()));
  const auto& erasedApart = *session.edits().state().removed;
  EXPECT_GE(count(erasedApart, inB), kCube * 95 / 100) << session.message();
  EXPECT_EQ(count(erasedApart, inA), 0u);
  session.handle(event("separate", 0.8, 0, 0, "off"));
  EXPECT_GE(count(*session.edits().state().removed, inA), kCube * 95 / 100);
  EXPECT_EQ(session.edits().state().selections.size(), 1u);
  // Once something else changed the edits (here an undo), the toggle changes only what the next pick does.
  session.handle(event("key", 0.85, 0, 0, "z", input::kCtrl));
  session.handle(event("separate", 0.86, 0, 0, "on"));
  EXPECT_EQ(session.edits().state().removed->activeVoxelCount(), 0u);
  EXPECT_EQ(session.edits().state().selections.size(), 1u);
  EXPECT_THROW(session.handle(event("separate", 0.9, 0, 0, "maybe")), Error);
}

TEST(Viewer, TheToolbarAndStatusLinesFitEveryWindowSize) {
  TempDir dir;
  writeVolume(bag(), dir / "bag.vdb");
  for (const auto& [width, height] : std::vector<std::pair<int, int>>{{640, 360}, {1920, 1080}}) {
    const std::string size = std::to_string(width) + "x" + std::to_string(height);
    const fs::path shotPath = dir / (size + ".png");
    const std::string cmd = "timeout 120 xvfb-run -a -s '-screen 0 2000x1300x24' " + std::string(VOXLENS_BIN) + " view " +
                            (dir / "bag.vdb").string() + " --size " + size + " --fresh --screenshot " + shotPath.string() +
                            " --exit-after >" + (dir / "view.log").string() + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << test::readBytes(dir / "view.log").data();
    const Png shot = readPng(shotPath);
    const WindowLayout& layout = layoutFor(width, height);
    ASSERT_EQ(shot.width, width);
    ASSERT_EQ(shot.height, layout.windowHeight()) << size;
    // Narrow windows wrap the toolbar into more rows; wide ones keep one.
    EXPECT_EQ(layout.toolbarRowStarts.size(), width < 1000 ? 2u : 1u) << size;
    // Nothing is cut off at the right edge: the toolbar's last columns are its plain background
    // in every row, and every row holds buttons (ImGui's blue).
    // (The outermost pixels are the window's border.)
    const unsigned char* background = shot.at(width - 3, 3);
    for (int y = 1; y + 1 < layout.toolbarHeight; ++y)
      for (int x = width - 7; x + 1 < width; ++x)
        for (int c = 0; c < 3; ++c) ASSERT_EQ(shot.at(x, y)[c], background[c]) << size << " toolbar cut off at " << x << "," << y;
    const int rows = int(layout.toolbarRowStarts.size());
    for (int row = 0; row < rows; ++row) {
      const int y = (2 * row + 1) * layout.toolbarHeight / (2 * rows);
      int blue = 0;
      for (int x = 0; x < width; ++x) blue += shot.at(x, y)[2] > shot.at(x, y)[0] + 40;
      EXPECT_GT(blue, 40) << size << ": toolbar row " << row;
    }
    // The status lines below the main view: the frame's time at the right of the second line.
    int text = 0;
    for (int y = layout.toolbarHeight + height + layout.statusHeight / 2; y < shot.height; ++y)
      for (int x = width - 120; x < width; ++x) text += shot.at(x, y)[0] > 150;
    EXPECT_GT(text, 20) << size << ": the frame time in the status line";
  }
}

}  // namespace
}  // namespace voxlens
