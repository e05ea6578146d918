// The lens viewer: the session model driven by events (selection against ground-truth labels,
// eraser, lens controls, snapshots, presets, undo), the event scripts, and the window itself
// under Xvfb replaying a script (state and screenshot).
#include "ViewerTestUtil.h"

#include "FrameRenderer.h"

#include <voxlens/render/Image.h>
#include <voxlens/render/TransferFunction.h>

#include <fstream>
#include <iomanip>
#include <sstream>

namespace voxlens {
namespace {

using namespace test;

TEST(Viewer, DoubleClickSelectsTheObjectAndTheEraserRemovesOne) {
  ViewerSession session(bag(), kWidth, kHeight);
  const auto mugA = clearestPixel(session, kBagMugA), mugB = clearestPixel(session, kBagMugB);
  session.handle(event("tool", 0.1, 0, 0, "select"));
  session.handle(event("double", 0.2, mugA.x(), mugA.y()));
  ASSERT_EQ(session.edits().state().selections.size(), 1u);
  const auto& selected = *session.edits().state().selections[0].mask;
  EXPECT_GT(shareInLabel(selected, kBagMugA), 0.97);
  EXPECT_GT(double(selected.activeVoxelCount()), 0.8 * double(labelMask(bag(), kBagMugA)->activeVoxelCount()));
  EXPECT_NE(session.message().find("object 1:"), std::string::npos) << session.message();
  EXPECT_NE(session.message().find(" ml, mean "), std::string::npos) << session.message();
  // The main view draws the selection grey, and the second view (the selections) in colour.
  ASSERT_TRUE(session.settings().grey);
  EXPECT_EQ(session.settings().grey->activeVoxelCount(), selected.activeVoxelCount());
  {
    const Image frame = session.raycaster().render(session.camera(), session.settings());
    const Rgba& atMug = frame.at(int(mugA.x()), int(mugA.y()));
    EXPECT_NEAR(atMug.r, atMug.g, 0.02f) << "the selected mug is grey";
    EXPECT_NEAR(atMug.g, atMug.b, 0.02f);
  }
  session.handle(event("second", 0.21, 0, 0, "selected"));
  ASSERT_TRUE(session.secondSettings());
  EXPECT_FALSE(session.secondSettings()->grey);
  session.handle(event("second", 0.22, 0, 0, "off"));
  // The camera moves to the best viewpoint of the selection, animated.
  const Camera before = session.camera();
  EXPECT_TRUE(session.animating());
  session.advance(5.0);
  EXPECT_FALSE(session.animating());
  EXPECT_GT((session.camera().eye() - before.eye()).length(), 1.0);

  // L locks the camera on the selection: it turns about the object's centre.
  session.handle(event("key", 5.1, 0, 0, "l"));
  ASSERT_TRUE(session.locked());
  session.advance(7.0);
  const SelectionFacts facts = selectionFacts(*bag().grid, selected);
  EXPECT_LT((session.camera().target - facts.centroidMm).length(), 1e-6);
  session.handle(event("press", 7.1, 100, 100));
  session.handle(event("move", 7.2, 180, 140));
  session.handle(event("release", 7.3, 180, 140));
  EXPECT_LT((session.camera().target - facts.centroidMm).length(), 1e-6);
  const openvdb::Vec2d centre = session.camera().project(facts.centroidMm, kWidth, kHeight);
  EXPECT_NEAR(centre.x(), kWidth / 2.0, 1.0);
  EXPECT_NEAR(centre.y(), kHeight / 2.0, 1.0);

  // Erase mug B from the opening view: its voxels leave the main view; undo brings them back.
  ViewerSession eraser(bag(), kWidth, kHeight);
  eraser.handle(event("tool", 0.1, 0, 0, "eraser"));
  eraser.handle(event("double", 0.2, mugB.x(), mugB.y()));
  const auto& removed = *eraser.edits().state().removed;
  EXPECT_GT(shareInLabel(removed, kBagMugB), 0.97);
  const auto shares = eraser.raycaster().maskShare(eraser.camera(), eraser.settings(), *labelMask(bag(), kBagMugB));
  EXPECT_LT(*std::max_element(shares.begin(), shares.end()), 0.05f);
  // The second view shows what was erased, and only that.
  EXPECT_FALSE(eraser.secondSettings());
  eraser.handle(event("second", 0.25, 0, 0, "erased"));
  ASSERT_TRUE(eraser.secondSettings());
  const RenderSettings second = *eraser.secondSettings();
  EXPECT_EQ(second.width, kWidth / 3);
  const auto inSecond = eraser.raycaster().maskShare(eraser.camera(), second, *labelMask(bag(), kBagMugB));
  EXPECT_GT(*std::max_element(inSecond.begin(), inSecond.end()), 0.9f);
  const auto otherInSecond = eraser.raycaster().maskShare(eraser.camera(), second, *labelMask(bag(), kBagMugA));
  EXPECT_EQ(*std::max_element(otherInSecond.begin(), otherInSecond.end()), 0.0f);
  // A double-click on it in the second view moves it back.
  const size_t inSecondBest = size_t(std::max_element(inSecond.begin(), inSecond.end()) - inSecond.begin());
  eraser.handle(event("double", 0.26, double(inSecondBest % size_t(second.width)) + 0.5,
                      double(inSecondBest / size_t(second.width)) + 0.5, "second"));
  EXPECT_LT(eraser.edits().state().removed->activeVoxelCount(), removed.activeVoxelCount() / 20) << eraser.message();
  EXPECT_NE(eraser.message().find("back to the main view"), std::string::npos) << eraser.message();
  eraser.handle(event("key", 0.27, 0, 0, "z", input::kCtrl));  // undo the move back
  EXPECT_EQ(eraser.edits().state().removed->activeVoxelCount(), removed.activeVoxelCount());
  eraser.handle(event("key", 0.3, 0, 0, "z", input::kCtrl));
  EXPECT_EQ(eraser.edits().state().removed->activeVoxelCount(), 0u);
}

TEST(Viewer, RightDragBrushesClothesAwayAndShiftDragRestoresThem) {
  ViewerSession session(bag(), kWidth, kHeight);
  session.handle(event("preset", 0.0, 0, 0, "0"));  // every density shows, clothes too
  session.advance(2.0);
  // The shell shields what it covers from the brush: erase it first.
  const auto shell = clearestPixel(session, kBagShell);
  session.handle(event("tool", 2.0, 0, 0, "eraser"));
  session.handle(event("double", 2.1, shell.x(), shell.y()));
  const auto erased = session.edits().state().removed;
  const std::uint64_t shellVoxels = erased->activeVoxelCount();
  ASSERT_GT(shellVoxels, 10000u);
  const auto clothes = clearestPixel(session, kBagClothes);
  session.handle(event("tool", 2.2, 0, 0, "range brush"));
  session.handle(event("range", 2.3, 0, 0, "-300 -100"));  // the clothes' values (-210 .. -130)
  auto stroke = [&](double t, int mods) {
    session.handle(event("press", t, clothes.x() - 30, clothes.y(), "", mods, 1));
    for (int k = 1; k <= 6; ++k) session.handle(event("move", t + 0.01 * k, clothes.x() - 30 + 10 * k, clothes.y()));
    session.handle(event("release", t + 0.1, clothes.x() + 30, clothes.y(), "", 0, 1));
  };
  stroke(2.4, 0);
  const auto removed = session.edits().state().removed;
  const std::uint64_t brushed = removed->activeVoxelCount() - shellVoxels;
  EXPECT_GT(brushed, 500u) << session.message();
  EXPECT_NE(session.message().find("brushed away"), std::string::npos) << session.message();
  // What the stroke removed (the session's masks are never modified: the erased one still
  // holds only the eraser's voxels) is clothes.
  auto brushedOnly = removed->deepCopy();
  for (auto v = erased->cbeginValueOn(); v; ++v) brushedOnly->tree().setValueOff(v.getCoord());
  EXPECT_GT(shareInLabel(*brushedOnly, kBagClothes), 0.97);
  // Shift + right drag puts them back; so does a right drag with the restore tool.
  stroke(3.0, input::kShift);
  EXPECT_LT(session.edits().state().removed->activeVoxelCount(), removed->activeVoxelCount() - brushed / 2);
  EXPECT_NE(session.message().find("restored"), std::string::npos) << session.message();
  session.handle(event("key", 3.5, 0, 0, "z", input::kCtrl));  // undo the restore
  ASSERT_EQ(session.edits().state().removed->activeVoxelCount(), removed->activeVoxelCount());
  session.handle(event("tool", 3.6, 0, 0, "restore"));
  stroke(3.7, 0);
  EXPECT_LT(session.edits().state().removed->activeVoxelCount(), removed->activeVoxelCount() - brushed / 2);
  EXPECT_NE(session.message().find("restored"), std::string::npos) << session.message();
}

TEST(Viewer, LensOpensAnimatedAndFollowsWheelKeysAndEscape) {
  ViewerSession session(bag(), kWidth, kHeight);
  session.handle(event("tool", 0.0, 0, 0, "lens"));
  session.handle(event("double", 1.0, kWidth / 2.0, kHeight / 2.0));
  ASSERT_TRUE(session.lens());
  EXPECT_LT(session.lens()->openness, 1.0);  // the opening animation starts from plain DVR
  session.advance(1.4);
  EXPECT_GT(session.lens()->openness, 0.0);
  EXPECT_LT(session.lens()->openness, 1.0);
  session.advance(2.0);
  ASSERT_TRUE(session.lens());
  EXPECT_DOUBLE_EQ(session.lens()->openness, 1.0);
  EXPECT_DOUBLE_EQ(session.lens()->radius, kHeight / 6.0);
  const LensParams opened = *session.lens();
  session.handle(wheelEvent(2.1, 320, 180, 1.0));
  EXPECT_NEAR(session.lens()->radius, opened.radius * 1.1, 1e-9);
  session.handle(wheelEvent(2.1, 320, 180, 1.0, input::kCtrl));
  EXPECT_NEAR(session.lens()->alpha, opened.alpha + 0.05, 1e-9);
  session.handle(wheelEvent(2.1, 320, 180, 1.0, input::kShift));
  EXPECT_NEAR(session.lens()->beta, opened.beta * 1.1, 1e-9);
  session.handle(event("key", 2.2, 0, 0, "up"));
  EXPECT_NEAR(session.lens()->tMin, opened.tMin * 1.02, 1e-6);
  // Right drag turns the lens axis.
  session.handle(event("press", 2.3, 300, 180, "", 0, 1));
  session.handle(event("move", 2.4, 340, 180));
  session.handle(event("release", 2.5, 340, 180));
  EXPECT_GT(std::abs(session.lens()->axisRotation.w()), 0.0);
  EXPECT_LT(std::abs(session.lens()->axisRotation.w()), 1.0 - 1e-6);
  // The slice view's plane goes through the lens' focus point, across the lens axis.
  session.handle(event("key", 2.6, 0, 0, "s"));
  EXPECT_TRUE(session.sliceView());
  const auto [point, normal] = session.slicePlane();
  const Ray axis = session.camera().rayThrough(session.lens()->center.x(), session.lens()->center.y(), kWidth, kHeight);
  EXPECT_LT((point - (axis.origin + axis.direction * session.lens()->tMin)).length(), 1e-6);
  EXPECT_NEAR(normal.dot(axis.direction), 1.0, 1e-9);
  // Stereo renders side by side, without the lens (it is placed in the mono view's pixels).
  session.handle(event("key", 2.7, 0, 0, "3"));
  EXPECT_TRUE(session.stereo());
  EXPECT_FALSE(session.settings().lens);
  session.handle(event("key", 2.8, 0, 0, "3"));
  EXPECT_TRUE(session.settings().lens);
  // Escape closes it with the reverse animation.
  session.handle(event("key", 3.0, 0, 0, "escape"));
  EXPECT_TRUE(session.lens());
  session.advance(4.0);
  EXPECT_FALSE(session.lens());
}

/// The window's frame of a session, from its render thread, as the bytes of its PNG.
std::vector<char> windowFramePng(const ViewerSession& session) {
  FrameRenderer renderer(bag());
  FrameRequest request = mainViewRequest(session, 1.0);
  request.serial = 1;
  renderer.request(std::move(request));
  renderer.wait(1);
  std::uint64_t serial = 0;
  Image frame;
  double ms = 0.0, scale = 0.0;
  EXPECT_TRUE(renderer.take(serial, frame, ms, scale));
  const std::vector<unsigned char> png = encodePng(frame);
  return std::vector<char>(png.begin(), png.end());
}

TEST(Viewer, RenderReproducesTheWindowsStereoAndLensFrames) {
  TempDir dir;
  const auto volume = dir / "bag.vdb", camera = dir / "camera.json", tf = dir / "tf.json", png = dir / "frame.png";
  ASSERT_EQ(runVoxlens("synth baggage --size 256 -o " + volume.string()), 0);  // the volume bag() makes
  ViewerSession session(bag(), kWidth, kHeight);
  session.camera().save(camera);
  std::ofstream(tf) << session.transferFunction().toJson();
  const std::string render = "render " + volume.string() + " --camera " + camera.string() + " --tf " + tf.string() +
                             " --size " + std::to_string(kWidth) + "x" + std::to_string(kHeight) + " -o " + png.string();
  // Stereo: the pair in the window's frame, each eye half its width.
  session.handle(event("key", 0.1, 0, 0, "3"));
  ASSERT_TRUE(session.stereo());
  ASSERT_EQ(runVoxlens(render + " --stereo"), 0);
  EXPECT_TRUE(test::readBytes(png) == windowFramePng(session)) << "voxlens render --stereo draws the window's stereo frame";
  session.handle(event("key", 0.2, 0, 0, "3"));
  // The lens the viewer chose at a double click, given to render as numbers.
  session.handle(event("tool", 0.3, 0, 0, "lens"));
  session.handle(event("double", 0.4, kWidth / 2.0, kHeight / 2.0));
  session.advance(5.0);
  ASSERT_TRUE(session.lens());
  const LensParams& lens = *session.lens();
  EXPECT_NE(session.state()["message"].get<std::string>().find("of the disc; t_min"), std::string::npos);
  std::ostringstream options;
  options << std::setprecision(17) << " --lens " << lens.center.x() << " " << lens.center.y() << " --radius " << lens.radius
          << " --alpha " << lens.alpha << " --beta " << lens.beta << " --tmin " << lens.tMin << " --lens-blend " << lens.blendPower;
  const openvdb::math::Quatd& q = lens.axisRotation;
  options << " --lens-rotation " << q.x() << " " << q.y() << " " << q.z() << " " << q.w();
  if (lens.gap) options << " --lens-gap " << lens.gap->x() << " " << lens.gap->y();
  if (lens.pulse) options << " --lens-pulse " << lens.pulse->mean << " " << lens.pulse->sigma;
  ASSERT_EQ(runVoxlens(render + options.str()), 0);
  EXPECT_TRUE(test::readBytes(png) == windowFramePng(session)) << "voxlens render" << options.str() << " draws the window's lens frame";
}

TEST(Viewer, PresetsSnapshotsAndNavigation) {
  ViewerSession session(bag(), kWidth, kHeight);
  EXPECT_EQ(session.presetNames().size(), 6u);
  session.handle(event("preset", 1.0, 0, 0, "4"));
  session.advance(1.5);
  EXPECT_GT(session.presetPosition(), 2.0);  // in between: a continuous transition
  EXPECT_LT(session.presetPosition(), 4.0);
  session.advance(2.5);
  EXPECT_DOUBLE_EQ(session.presetPosition(), 4.0);
  // The transition left a before and an after: move between them, jump back.
  ASSERT_TRUE(session.instances());
  EXPECT_DOUBLE_EQ(session.instances()->first.preset, 2.0);
  EXPECT_DOUBLE_EQ(session.instances()->second.preset, 4.0);
  session.handle(event("instant", 2.6, 0, 0, "0.5"));
  EXPECT_DOUBLE_EQ(session.presetPosition(), 3.0);
  session.handle(event("instant", 2.7, 0, 0, "1"));
  EXPECT_DOUBLE_EQ(session.presetPosition(), 4.0);
  // Dragging along the strip sets in-between presets at once.
  session.handle(event("blend", 2.8, 0, 0, "2.4"));
  EXPECT_DOUBLE_EQ(session.presetPosition(), 2.4);
  for (float v : {-500.0f, 0.0f, 500.0f, 1500.0f, 2800.0f}) {
    const Rgba shown = session.raycaster().transferFunction().evaluate(v), expected = baggagePreset(2.4).evaluate(v);
    EXPECT_FLOAT_EQ(shown.a, expected.a) << v;
    EXPECT_FLOAT_EQ(shown.r, expected.r) << v;
  }
  session.handle(event("blend", 2.9, 0, 0, "4"));

  session.handle(event("key", 3.0, 0, 0, "space"));
  ASSERT_EQ(session.snapshots().size(), 1u);
  const Camera saved = session.camera();
  // Rotate (left drag), pan (middle drag), zoom (wheel): the camera moves.
  session.handle(event("press", 3.1, 100, 100));
  session.handle(event("move", 3.2, 200, 120));
  session.handle(event("release", 3.3, 200, 120));
  session.handle(event("press", 3.4, 100, 100, "", 0, 2));
  session.handle(event("move", 3.5, 150, 100));
  session.handle(event("release", 3.6, 150, 100));
  const InputEvent zoom = wheelEvent(3.7, 500, 100, 2.0);
  // The point of the target plane under the pointer stays under it.
  const Camera unzoomed = session.camera();
  const Ray ray = unzoomed.rayThrough(500, 100, kWidth, kHeight);
  const openvdb::Vec3d onPlane = ray.origin + ray.direction * ((unzoomed.target + unzoomed.right() * unzoomed.pan.x() +
                                                                unzoomed.up() * unzoomed.pan.y() - ray.origin)
                                                                   .dot(unzoomed.forward()) /
                                                               ray.direction.dot(unzoomed.forward()));
  session.handle(zoom);
  const openvdb::Vec2d stays = session.camera().project(onPlane, kWidth, kHeight);
  EXPECT_NEAR(stays.x(), 500.0, 0.5);
  EXPECT_NEAR(stays.y(), 100.0, 0.5);
  EXPECT_LT(session.camera().distance, saved.distance * 0.85);
  EXPECT_GT((session.camera().eye() - saved.eye()).length(), 10.0);
  // Restoring the snapshot animates back to its camera.
  session.handle(event("restore", 4.0, 0, 0, "0"));
  session.advance(6.0);
  EXPECT_LT((session.camera().eye() - saved.eye()).length(), 1e-6);
  EXPECT_THROW(session.handle(event("restore", 6.1, 0, 0, "3")), Error);
  // Snapshots take names and can be deleted.
  session.handle(event("rename", 6.11, 0, 0, "0 front view"));
  EXPECT_EQ(session.snapshots()[0].name, "front view");
  EXPECT_THROW(session.handle(event("rename", 6.12, 0, 0, "0")), Error);
  EXPECT_THROW(session.handle(event("forget", 6.13, 0, 0, "1")), Error);
  // The second view's camera: linked at first; unlinked, a drag in the second view turns it and
  // leaves the main camera alone; linked again, it follows the main one.
  session.handle(event("second", 6.14, 0, 0, "selected"));
  EXPECT_TRUE(session.secondLinked());
  const Camera mainCamera = session.camera();
  session.handle(event("link", 6.15, 0, 0, "off"));
  EXPECT_LT((session.secondCamera().eye() - mainCamera.eye()).length(), 1e-9);
  session.handle(event("press", 6.16, 40, 40, "second"));
  session.handle(event("move", 6.17, 90, 60, "second"));
  session.handle(event("release", 6.18, 90, 60, "second"));
  EXPECT_GT((session.secondCamera().eye() - mainCamera.eye()).length(), 1.0);
  EXPECT_LT((session.camera().eye() - mainCamera.eye()).length(), 1e-9);
  EXPECT_TRUE(session.state()["second_camera"].is_object());
  session.handle(event("link", 6.19, 0, 0, "on"));
  EXPECT_TRUE(session.secondLinked());
  EXPECT_EQ(session.state()["second_camera"], "linked");
  EXPECT_THROW(session.handle(event("link", 6.195, 0, 0, "maybe")), Error);
  session.handle(event("second", 6.196, 0, 0, "off"));
  // Panels hide and show again; an unknown one is refused.
  for (const std::string& panel : ViewerSession::panelNames()) {
    EXPECT_TRUE(session.panelShown(panel));
    session.handle(event("panel", 6.2, 0, 0, panel + " off"));
    EXPECT_FALSE(session.panelShown(panel));
  }
  EXPECT_EQ(session.state()["hidden_panels"].size(), ViewerSession::panelNames().size());
  session.handle(event("panel", 6.21, 0, 0, "overview on"));
  EXPECT_TRUE(session.panelShown("overview"));
  EXPECT_THROW(session.handle(event("panel", 6.22, 0, 0, "toolbar off")), Error);
  EXPECT_THROW(session.handle(event("panel", 6.23, 0, 0, "overview maybe")), Error);
  session.handle(event("key", 6.14, 0, 0, "space"));
  session.handle(event("forget", 6.15, 0, 0, "0"));
  ASSERT_EQ(session.snapshots().size(), 1u);
  EXPECT_EQ(session.snapshots()[0].name, "snapshot 2");
  // The density under the pointer is always in the status line (preset 4 shows the metal).
  const auto engine = clearestPixel(session, kBagEngine);
  session.handle(event("move", 6.2, engine.x(), engine.y()));
  EXPECT_NE(session.status().find(" HU at voxel "), std::string::npos) << session.status();
  // ... with where it is in mm: the picked sample's position, within half a voxel of its voxel.
  const std::string& status = session.status();
  int i = 0, j = 0, k = 0;
  double x = 0, y = 0, z = 0;
  ASSERT_EQ(std::sscanf(status.c_str() + status.find("at voxel "), "at voxel %d %d %d, %lf %lf %lf mm", &i, &j, &k, &x, &y, &z), 6)
      << status;
  const openvdb::Vec3d voxelMm = bag().grid->indexToWorld(openvdb::Coord(i, j, k));
  for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(openvdb::Vec3d(x, y, z)[a] - voxelMm[a]), 0.5 * bag().info.spacing[a] + 0.05) << status;
}

TEST(Viewer, TheHelpListsEveryToolKeyAndMouseActionTheSessionHandles) {
  ViewerSession session(bag(), kWidth, kHeight);
  // F1 and ? show and hide the help.
  EXPECT_FALSE(session.helpShown());
  session.handle(event("key", 0.1, 0, 0, "f1"));
  EXPECT_TRUE(session.helpShown());
  session.handle(event("key", 0.2, 0, 0, "?"));
  EXPECT_FALSE(session.helpShown());
  // Every tool the help (and the toolbar) names is one tool events choose.
  std::set<std::string> tools;
  for (const auto& [name, does] : ViewerSession::toolHelp()) {
    EXPECT_FALSE(does.empty()) << name;
    session.handle(event("tool", 0.3, 0, 0, name));
    EXPECT_EQ(toolName(session.tool()), name);
    tools.insert(toolName(session.tool()));
  }
  EXPECT_EQ(tools.size(), size_t(Tool::Ruler) + 1) << "every tool, the ruler last";
  // Every key listed does something: it changes the state, the lens, the status line or the
  // help, or asks for an export; and no key is listed twice. The lens keys get an open lens, "home" a turned view.
  std::set<std::pair<std::string, int>> keys;
  double now = 1.0;
  const auto fingerprint = [&] {
    return session.state().dump() + session.message() + std::to_string(session.helpShown()) +
           std::to_string(session.takeExportRequest()) + (session.lens() ? std::to_string(session.lens()->tMin) : "no lens");
  };
  for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings()) {
    EXPECT_TRUE(keys.insert({b.key, b.mods}).second) << b.key;
    EXPECT_FALSE(b.does.empty()) << b.key;
    if ((b.key == "up" || b.key == "down" || b.key == "escape") && !session.lens()) {
      session.handle(event("tool", now, 0, 0, "lens"));
      session.handle(event("double", now, kWidth / 2.0, kHeight / 2.0));
    }
    if (b.key == "home") {
      session.handle(event("tool", now, 0, 0, "navigate"));
      session.handle(event("press", now, 100, 100));
      session.handle(event("move", now, 160, 120));
      session.handle(event("release", now, 160, 120));
    }
    session.advance(now += 2.0);
    const std::string before = fingerprint();
    session.handle(event("key", now, 0, 0, b.key, b.mods));
    session.advance(now += 2.0);
    EXPECT_NE(fingerprint(), before) << b.key;
  }
  EXPECT_FALSE(ViewerSession::mouseHelp().empty());
}

TEST(Viewer, SessionsReopenWhereTheUserLeftOffAndNeverTouchTheScan) {
  TempDir dir;
  const fs::path scan = dir / "bag.vdb";
  writeVolume(bag(), scan);
  const auto scanBytes = test::readBytes(scan);
  ViewerSession first(bag(), kWidth, kHeight);
  const auto mugA = clearestPixel(first, kBagMugA), mugB = clearestPixel(first, kBagMugB);
  first.handle(event("tool", 0.0, 0, 0, "eraser"));
  first.handle(event("double", 0.1, mugB.x(), mugB.y()));
  first.handle(event("tool", 0.2, 0, 0, "select"));
  first.handle(event("double", 0.3, mugA.x(), mugA.y()));
  first.handle(event("key", 0.4, 0, 0, "space"));
  first.handle(event("preset", 0.5, 0, 0, "3"));
  first.handle(event("second", 0.6, 0, 0, "selected"));
  first.handle(event("panel", 0.7, 0, 0, "overview off"));
  first.handle(event("link", 0.8, 0, 0, "off"));
  first.handle(event("press", 0.9, 20, 20, "second"));
  first.handle(event("move", 0.95, 60, 20, "second"));
  first.handle(event("release", 0.96, 60, 20, "second"));
  first.advance(5.0);
  first.saveSession(scan);
  EXPECT_EQ(test::readBytes(scan), scanBytes);

  ViewerSession again(bag(), kWidth, kHeight);
  ASSERT_TRUE(again.restoreSession(scan)) << again.message();
  const nlohmann::json a = first.state(), b = again.state();
  for (const char* key : {"tool", "preset", "selections", "erased_voxels", "snapshots", "second_view", "brush_range", "hidden_panels"})
    EXPECT_EQ(a[key], b[key]) << key;
  EXPECT_FALSE(again.panelShown("overview"));
  ASSERT_FALSE(again.secondLinked());
  EXPECT_LT((again.secondCamera().eye() - first.secondCamera().eye()).length(), 1e-9);
  EXPECT_TRUE(again.panelShown("snapshots"));
  // Cameras come back to the last bits of their (normalised) orientation.
  EXPECT_LT((again.camera().eye() - first.camera().eye()).length(), 1e-9);
  EXPECT_LT((again.snapshots()[0].camera.eye() - first.snapshots()[0].camera.eye()).length(), 1e-9);

  // A session saved for another version of the scan is reported and not applied.
  ViewerSession stale(bag(), kWidth, kHeight);
  fs::last_write_time(scan, fs::last_write_time(scan) + std::chrono::hours(1));
  EXPECT_FALSE(stale.restoreSession(scan));
  EXPECT_NE(stale.message().find("saved for another version of bag.vdb"), std::string::npos) << stale.message();
  EXPECT_TRUE(stale.edits().state().selections.empty());
  // A damaged session file likewise.
  test::writeText(ViewerSession::sessionPath(scan), "{ not json");
  EXPECT_FALSE(stale.restoreSession(scan));
  EXPECT_NE(stale.message().find("cannot be read"), std::string::npos) << stale.message();
  // A truncated masks file beside it is refused the same way, without taking the viewer down.
  first.saveSession(scan);
  const fs::path masks = dir / "bag.vdb.voxlens-masks.vdb";
  ASSERT_TRUE(fs::exists(masks));
  fs::resize_file(masks, fs::file_size(masks) / 2);
  EXPECT_FALSE(stale.restoreSession(scan));
  EXPECT_NE(stale.message().find("cannot be read"), std::string::npos) << stale.message();
  EXPECT_NE(stale.message().find("voxlens-masks.vdb"), std::string::npos) << stale.message();
  EXPECT_TRUE(stale.edits().state().selections.empty());

  // Opening a session file whose scan is gone fails with one line.
  first.saveSession(scan);
  fs::rename(scan, dir / "moved.vdb");
  std::string err;
  EXPECT_EQ(test::runVoxlens("view " + ViewerSession::sessionPath(scan).string(), nullptr, &err), 1);
  EXPECT_NE(err.find("its scan " + fs::absolute(scan).string() + " is missing"), std::string::npos) << err;
  // A view too small for the toolbar and panels is refused before any window opens.
  fs::rename(dir / "moved.vdb", scan);
  err.clear();
  EXPECT_EQ(test::runVoxlens("view " + scan.string() + " --fresh --size 320x200", nullptr, &err), 1);
  EXPECT_NE(err.find("view size 320x200 is out of range (640x360 to 8192x8192)"), std::string::npos) << err;
}

TEST(Viewer, APatientScanOpensAnteriorOrInTheViewAsked) {
  Volume patient = bag();  // the same voxels, said to be in DICOM's patient frame
  patient.info.frame = "LPS";
  const ViewerSession anterior(patient, kWidth, kHeight);
  EXPECT_TRUE(anterior.camera().forward().eq(openvdb::Vec3d(0, 1, 0), 1e-9)) << "towards the back: the eye is in front";
  EXPECT_TRUE(anterior.camera().up().eq(openvdb::Vec3d(0, 0, 1), 1e-9)) << "head up";
  const ViewerSession left(patient, kWidth, kHeight, "left");
  EXPECT_TRUE(left.camera().forward().eq(openvdb::Vec3d(-1, 0, 0), 1e-9)) << "from the patient's left (+x in LPS)";
  // A bag states no patient frame: it opens as before, and a patient view is refused.
  const ViewerSession plain(bag(), kWidth, kHeight);
  EXPECT_TRUE(plain.camera().eye().eq(Camera::fitted(Raycaster(bag()).worldBounds(), 30, 20).eye(), 1e-9));
  EXPECT_NE(test::errorOf([&] { ViewerSession(bag(), kWidth, kHeight, "anterior"); }).find("states no patient frame"),
            std::string::npos);
}

TEST(Viewer, EventScriptsRoundTripAndBadScriptsAreRefused) {
  TempDir dir;
  std::vector<InputEvent> events{event("tool", 0.0, 0, 0, "lens"), event("double", 0.5, 10, 20), event("key", 1.0, 0, 0, "space")};
  saveEvents(events, dir / "events.json");
  const auto back = loadEvents(dir / "events.json");
  ASSERT_EQ(back.size(), 3u);
  ASSERT_TRUE(std::holds_alternative<input::DoubleClick>(back[1].action));
  EXPECT_DOUBLE_EQ(std::get<input::DoubleClick>(back[1].action).x, 10.0);
  ASSERT_TRUE(std::holds_alternative<input::Key>(back[2].action));
  EXPECT_EQ(std::get<input::Key>(back[2].action).name, "space");
  test::writeText(dir / "bad.json", R"([{"type": "teleport"}])");
  EXPECT_NE(test::errorOf([&] { loadEvents(dir / "bad.json"); }).find("unknown event type 'teleport'"), std::string::npos);
  test::writeText(dir / "back.json", R"([{"type": "key", "time": 2, "value": "a"}, {"type": "key", "time": 1, "value": "a"}])");
  EXPECT_NE(test::errorOf([&] { loadEvents(dir / "back.json"); }).find("event times go backwards"), std::string::npos);
  test::writeText(dir / "broken.json", "[{");
  EXPECT_NE(test::errorOf([&] { loadEvents(dir / "broken.json"); }).find("not valid JSON"), std::string::npos);
}

TEST(Viewer, EveryEventTypeRoundTripsAndIllFormedValuesAreRefusedAsTheScriptIsRead) {
  // One of each type as a script holds it; reading and writing it again gives the same JSON.
  const nlohmann::json script = nlohmann::json::parse(R"([
    {"type": "press", "time": 0.5, "x": 10.5, "y": 20, "button": 1, "mods": 3},
    {"type": "move", "time": 0.6, "x": 11, "y": 21, "value": "second"},
    {"type": "release", "time": 0.7, "x": 12, "y": 22, "button": 2},
    {"type": "double", "time": 0.8, "x": 13, "y": 23, "value": "second"},
    {"type": "wheel", "time": 0.9, "x": 14, "y": 24, "wheel": -1.5, "mods": 2},
    {"type": "key", "time": 1, "value": "z", "mods": 2},
    {"type": "tool", "time": 1, "value": "magic brush"},
    {"type": "preset", "time": 1, "value": "3.25"},
    {"type": "blend", "time": 1, "value": "0.10000000000000001"},
    {"type": "instant", "time": 1, "value": "0.5"},
    {"type": "range", "time": 1, "value": "-300 -100"},
    {"type": "separate", "time": 1, "value": "off"},
    {"type": "probe-radius", "time": 1, "value": "7.5"},
    {"type": "second", "time": 1, "value": "erased"},
    {"type": "link", "time": 1, "value": "off"},
    {"type": "panel", "time": 1, "value": "snapshots off"},
    {"type": "restore", "time": 1, "value": "2"},
    {"type": "rename", "time": 1, "value": "0 the red case"},
    {"type": "forget", "time": 1, "value": "1"},
    {"type": "open", "time": 1, "value": "next.vdb"}])");
  for (const nlohmann::json& j : script) EXPECT_EQ(InputEvent::fromJson(j, "script.json").toJson(), j) << j.dump();
  const InputEvent press = InputEvent::fromJson(script[0], "script.json");
  const auto& pointer = std::get<input::Press>(press.action);
  EXPECT_EQ(pointer.button, 1);
  EXPECT_EQ(pointer.mods, input::kShift | input::kCtrl);
  EXPECT_FALSE(pointer.inSecondView);
  EXPECT_TRUE(std::get<input::Move>(InputEvent::fromJson(script[1], "script.json").action).inSecondView);
  EXPECT_EQ(std::get<input::ChooseTool>(InputEvent::fromJson(script[6], "script.json").action).tool, Tool::MagicBrush);
  const auto range = std::get<input::BrushRange>(InputEvent::fromJson(script[10], "script.json").action);
  EXPECT_EQ(range.lo, -300.0f);
  EXPECT_EQ(range.hi, -100.0f);
  const auto rename = std::get<input::RenameSnapshot>(InputEvent::fromJson(script[17], "script.json").action);
  EXPECT_EQ(rename.index, 0);
  EXPECT_EQ(rename.name, "the red case");

  // Values out of their range are refused in one line naming the script, before any reaches a session.
  const std::vector<std::pair<std::string, std::string>> refused = {
      {R"({"type": "preset", "value": "abc"})", "script.json: preset 'abc': expected a preset position"},
      {R"({"type": "instant", "value": "1.5"})", "expected a position 0 to 1"},
      {R"({"type": "press", "button": 7})", "button must be an integer 0 to 2"},
      {R"({"type": "press", "x": "left"})", "x is not a number"},
      {R"({"type": "press", "value": "third"})", "or \"second\" for the second view"},
      {R"({"type": "tool", "value": "hammer"})", "expected a tool: navigate, select, eraser"},
      {R"({"type": "range", "value": "5 1"})", "expected LO HI with LO <= HI"},
      {R"({"type": "range", "value": "1 2 3"})", "expected LO HI"},
      {R"({"type": "separate", "value": "maybe"})", "expected on or off"},
      {R"({"type": "probe-radius", "value": "500"})", "expected 0.1 to 100 mm"},
      {R"({"type": "second", "value": "both"})", "expected off, erased or selected"},
      {R"({"type": "panel", "value": "toolbar off"})", "NAME one of transfer-function"},
      {R"({"type": "restore", "value": "-1"})", "expected a snapshot's index"},
      {R"({"type": "rename", "value": "0"})", "expected INDEX NAME"},
      {R"({"type": "key"})", "expected a key name"},
      {R"({"type": "open"})", "expected a file"},
      {R"({"type": "wheel", "mods": 9})", "mods must be an integer 0 to 7"}};
  for (const auto& [json, message] : refused) {
    const std::string error = test::errorOf([&] { InputEvent::fromJson(nlohmann::json::parse(json), "script.json"); });
    EXPECT_NE(error.find(message), std::string::npos) << json << " gave: " << error;
    EXPECT_EQ(error.rfind("script.json: ", 0), 0u) << error;
  }
  // A well-formed action the session cannot carry out is refused by the session, which stays as it was.
  ViewerSession session(bag(), kWidth, kHeight);
  EXPECT_NE(test::errorOf([&] { session.handle(InputEvent{0.1, input::RestoreSnapshot{4}}); }).find("restore: no snapshot 4"),
            std::string::npos);
  EXPECT_NE(test::errorOf([&] { session.handle(InputEvent{0.2, input::RenameSnapshot{0, ""}}); }).find("cannot be empty"),
            std::string::npos);
  EXPECT_TRUE(session.snapshots().empty());
}

TEST(Viewer, WithoutAReplayTheFirstFullFrameIsShotAndExitAfterLeavesAndF1ShowsTheHelp) {
  TempDir dir;
  writeVolume(bag(), dir / "bag.vdb");
  // A hang fails the test (timeout's status 124) instead of stopping the suite.
  const auto view = [&](const std::string& options) {
    const std::string cmd = "timeout 120 xvfb-run -a -s '-screen 0 1280x800x24' " + std::string(VOXLENS_BIN) + " view " +
                            (dir / "bag.vdb").string() + " --size 640x360 --fresh " + options + " >" +
                            (dir / "view.log").string() + " 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  ASSERT_EQ(view("--screenshot " + (dir / "first.png").string() + " --exit-after"), 0) << test::readBytes(dir / "view.log").data();
  const Png shot = readPng(dir / "first.png");
  ASSERT_EQ(shot.width, kWidth);
  int lit = 0;  // the bag fills much of the main view, below the toolbar
  for (int y = layoutFor(kWidth, kHeight).toolbarHeight; y < layoutFor(kWidth, kHeight).toolbarHeight + kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) lit += shot.at(x, y)[0] + shot.at(x, y)[1] + shot.at(x, y)[2] > 60;
  EXPECT_GT(lit, kWidth * kHeight / 10);
  ASSERT_EQ(view("--exit-after"), 0) << test::readBytes(dir / "view.log").data();
  // F1 lays the help over the view: its title bar (ImGui's blue) spans the view below the toolbar.
  ASSERT_EQ(replayInWindow(dir / "bag.vdb", {event("key", 0.1, 0, 0, "f1")}, dir, "help"), 0);
  const Png help = readPng(dir / "help.png");
  int titleBlue = 0;
  for (int x = 20; x < kWidth - 20; ++x) {
    const unsigned char* p = help.at(x, layoutFor(kWidth, kHeight).toolbarHeight + 12);
    titleBlue += p[2] > p[0] + 40;
  }
  EXPECT_GT(titleBlue, (kWidth - 40) * 3 / 4) << "the help's title bar across the view";
  // Ctrl+S saves the main view beside the data, under a new name each time, and says where.
  for (const std::string n : {"1", "2"}) {
    ASSERT_EQ(replayInWindow(dir / "bag.vdb", {event("key", 0.1, 0, 0, "s", input::kCtrl)}, dir, "export" + n), 0);
    const fs::path saved = dir / ("bag.vdb.view-" + n + ".png");
    ASSERT_TRUE(fs::exists(saved)) << saved;
    const Png view = readPng(saved);
    EXPECT_EQ(view.width, kWidth);
    EXPECT_EQ(view.height, kHeight);
    std::ifstream stateFile(dir / ("export" + n + ".state.json"));
    const nlohmann::json state = nlohmann::json::parse(stateFile);
    EXPECT_NE(state["message"].get<std::string>().find("saved the view as " + saved.string()), std::string::npos) << state;
    EXPECT_FALSE(state["slice_view"].get<bool>()) << "ctrl+s is not s";
  }
  // What it could not write at the end is refused before a window opens.
  std::string err;
  EXPECT_EQ(test::runVoxlens("view " + (dir / "bag.vdb").string() + " --screenshot " + (dir / "no/such/folder/x.png").string() +
                                 " --exit-after",
                             nullptr, &err),
            1);
  EXPECT_NE(err.find("x.png: its folder"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  // A saved session opened --fresh contradicts itself.
  EXPECT_EQ(test::runVoxlens("view " + (dir / "bag.vdb.voxlens.json").string() + " --fresh --exit-after", nullptr, &err), 1);
  EXPECT_NE(err.find("cannot be opened --fresh"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

TEST(Viewer, TheWindowReplaysASessionUnderXvfb) {
  TempDir dir;
  writeVolume(bag(), dir / "bag.vdb");
  ViewerSession model(bag(), kWidth, kHeight);
  const auto mugA = clearestPixel(model, kBagMugA), mugB = clearestPixel(model, kBagMugB);
  // Erase mug B, snapshot, select mug A (the camera flies to its best view), back to the
  // snapshot, then (second script only) the lens on the centre of the view.
  std::vector<InputEvent> plain{event("tool", 0.0, 0, 0, "eraser"), event("double", 0.2, mugB.x(), mugB.y()),
                                event("key", 0.25, 0, 0, "space"),  event("tool", 0.3, 0, 0, "select"),
                                event("double", 0.4, mugA.x(), mugA.y()), event("restore", 2.0, 0, 0, "0")};
  // Then, with every density shown, the shell erased and the clothes brushed off where they
  // show most (found by replaying the script so far in a window-free session).
  plain.push_back(event("preset", 4.0, 0, 0, "0"));
  plain.push_back(event("tool", 5.5, 0, 0, "eraser"));
  for (const InputEvent& e : plain) model.handle(e);
  model.advance(5.5);
  const auto shell = clearestPixel(model, kBagShell);
  plain.push_back(event("double", 5.6, shell.x(), shell.y()));
  model.handle(plain.back());
  const auto clothes = clearestPixel(model, kBagClothes);
  plain.push_back(event("tool", 5.7, 0, 0, "range brush"));
  plain.push_back(event("range", 5.8, 0, 0, "-300 -100"));
  plain.push_back(event("press", 5.9, clothes.x() - 20, clothes.y(), "", 0, 1));
  plain.push_back(event("move", 6.0, clothes.x() + 20, clothes.y()));
  plain.push_back(event("release", 6.1, clothes.x() + 20, clothes.y(), "", 0, 1));
  plain.push_back(event("preset", 6.2, 0, 0, "2"));
  for (size_t n = plain.size() - 6; n < plain.size(); ++n) model.handle(plain[n]);
  const std::uint64_t erasedBefore = model.edits().state().removed->activeVoxelCount();
  std::vector<InputEvent> withLens = plain;
  model.advance(8.0);
  const auto lensAt = clearestPixel(model, kBagMugC);
  withLens.push_back(event("tool", 8.0, 0, 0, "lens"));
  withLens.push_back(event("double", 8.1, lensAt.x(), lensAt.y()));
  ASSERT_EQ(replayInWindow(dir / "bag.vdb", withLens, dir, "lens"), 0) << test::readBytes(dir / "lens.log").data();
  ASSERT_EQ(replayInWindow(dir / "bag.vdb", plain, dir, "plain"), 0) << test::readBytes(dir / "plain.log").data();

  std::ifstream stateFile(dir / "lens.state.json");
  const nlohmann::json state = nlohmann::json::parse(stateFile);
  EXPECT_EQ(state["tool"], "lens");
  EXPECT_EQ(state["snapshots"], 1);
  ASSERT_EQ(state["selections"].size(), 1u);
  EXPECT_EQ(state["selections"][0]["id"], 1);
  EXPECT_EQ(state["erased_voxels"].get<std::uint64_t>(), erasedBefore);  // mug B, the shell, the brushed clothes
  EXPECT_NE(state["message"].get<std::string>().find("lens opened"), std::string::npos);
  ASSERT_TRUE(state.contains("lens"));
  EXPECT_DOUBLE_EQ(state["lens"]["openness"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(state["lens"]["radius"].get<double>(), kHeight / 6.0);

  // Screenshots (VOXLENS_TEST_SCREENSHOTS=folder keeps them, to look at): the window is the
  // toolbar, the main view and the status line.
  if (const char* keep = std::getenv("VOXLENS_TEST_SCREENSHOTS"))
    for (const char* name : {"lens.png", "plain.png"})
      fs::copy_file(dir / name, fs::path(keep) / name, fs::copy_options::overwrite_existing);
  const Png lens = readPng(dir / "lens.png"), without = readPng(dir / "plain.png");
  ASSERT_EQ(lens.width, kWidth);
  ASSERT_EQ(lens.height, layoutFor(kWidth, kHeight).toolbarHeight + kHeight + layoutFor(kWidth, kHeight).statusHeight);
  const double cx = lensAt.x(), cy = layoutFor(kWidth, kHeight).toolbarHeight + lensAt.y(), radius = kHeight / 6.0;
  auto inDisc = [&](int x, int y) { return std::hypot(x + 0.5 - cx, y + 0.5 - cy) < radius * 0.8; };
  const double disc = meanDifference(lens, without, inDisc);
  const double corner = meanDifference(lens, without, [&](int x, int y) {
    return x > 120 && x < 300 && y > layoutFor(kWidth, kHeight).toolbarHeight + 260 && y < layoutFor(kWidth, kHeight).toolbarHeight + kHeight - 10;
  });
  std::printf("screenshots differ by %.1f levels inside the lens disc, %.2f in a corner of the view\n", disc, corner);
  EXPECT_GT(disc, 10.0);
  EXPECT_LT(corner, 1.0);
  // The overview sits in the bottom-right corner of the main view, framed, showing the bag.
  const int ow = kWidth / 8, oh = kHeight / 8, ox = kWidth - ow - 6, oy = layoutFor(kWidth, kHeight).toolbarHeight + kHeight - oh - 6;
  int lit = 0;
  for (int y = oy + 2; y < oy + oh - 2; ++y)
    for (int x = ox + 2; x < ox + ow - 2; ++x) lit += lens.at(x, y)[0] + lens.at(x, y)[1] + lens.at(x, y)[2] > 60;
  EXPECT_GT(lit, ow * oh / 10);
  EXPECT_GT(int(lens.at(ox, oy + oh / 2)[0]), 150);  // the frame's left edge

  // Opening another file (as when one is dropped on the window): one it cannot read is said in
  // the status line; one it can replaces the volume.
  ASSERT_EQ(replayInWindow(dir / "bag.vdb", {event("open", 0.0, 0, 0, (dir / "nothing.nrrd").string())}, dir, "missing"), 0);
  std::ifstream missingState(dir / "missing.state.json");
  const nlohmann::json afterMissing = nlohmann::json::parse(missingState);
  EXPECT_NE(afterMissing["message"].get<std::string>().find("nothing.nrrd: no such file"), std::string::npos) << afterMissing;
  ASSERT_EQ(replayInWindow(dir / "bag.vdb", {event("open", 0.0, 0, 0, test::sharedData("volumes/ironProt.vtk").string())}, dir,
                           "other"), 0);
  std::ifstream otherState(dir / "other.state.json");
  const nlohmann::json afterOther = nlohmann::json::parse(otherState);
  EXPECT_EQ(afterOther["preset"], 0.0);  // the density presets of a volume in raw units
  EXPECT_LT(afterOther["camera"]["distance"].get<double>(), 1000.0);  // framing the 68^3 protein, not the bag
  EXPECT_TRUE(fs::exists(dir / "other.png"));

  // A script that restores a snapshot never taken fails cleanly.
  ASSERT_EQ(replayInWindow(dir / "bag.vdb", {event("restore", 0.0, 0, 0, "2")}, dir, "bad"), 1);
  const auto log = test::readBytes(dir / "bad.log");
  EXPECT_NE(std::string(log.begin(), log.end()).find("restore: no snapshot 2"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
