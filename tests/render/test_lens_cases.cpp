// The thesis' five lens use-cases (section 4.6) with the automatic parameters: at the pixel a
// user would double-click, the hidden structure (a ground-truth label) gives the lens' disc at
// least 3x the share of its opacity that it gives the plain image, and at least 0.3, and meets
// at least 3x as many of the disc's pixels.
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Lens.h>
#include <voxlens/render/Raycaster.h>

#include <chrono>
#include <cmath>
#include <cstdio>

namespace voxlens {
namespace {

using openvdb::Vec2d;
using openvdb::Vec3d;

/// A use-case: a volume with its hidden structure labelled, the view, the transfer function the
/// user looks with, and the lens radius.
struct UseCase {
  std::string name;
  Volume volume;
  int label = 1;
  Camera camera;
  RenderSettings settings;
  TransferFunction tf;
  double radius = 60.0;
};

/// In the disc of a lens: the pixels whose rays meet the structure (footprint), and the mean
/// share of the pixels' opacity it gives (0 where a pixel shows nothing).
struct InDisc {
  int footprint = 0;
  double share = 0.0;
};

struct Measured {
  InDisc plain, lens;
  AutoLens chosen;
};

class UseCaseRun {
 public:
  explicit UseCaseRun(const UseCase& c)
      : case_(c), raycaster_(c.volume), geometry_(test::indicatorOf(c.volume, c.label)), hidden_(test::maskOfLabel(c.volume, c.label)) {
    raycaster_.setTransferFunction(c.tf);
    geometry_.setTransferFunction(TransferFunction({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.499f, 0.0f}, {0.5f, 1.0f}}));
  }

  /// The pixel where the structure shows most in the plain image (its share of the pixel,
  /// averaged over 7x7 pixels): where a user who glimpses it double-clicks.
  Vec2d glimpse() const {
    const std::vector<float> share = raycaster_.maskShare(case_.camera, case_.settings, *hidden_);
    const int w = case_.settings.width, h = case_.settings.height;
    double best = -1.0;
    Vec2d at;
    for (int y = 3; y + 3 < h; ++y)
      for (int x = 3; x + 3 < w; ++x) {
        double sum = 0.0;
        for (int dy = -3; dy <= 3; ++dy)
          for (int dx = -3; dx <= 3; ++dx) sum += share[size_t(y + dy) * size_t(w) + size_t(x + dx)];
        if (sum > best) best = sum, at = Vec2d(x + 0.5, y + 0.5);
      }
    return at;
  }

  Measured at(const Vec2d& click) const {
    LensParams base;
    base.radius = case_.radius;
    Measured m;
    m.chosen = autoLens(raycaster_, case_.camera, case_.settings, click, base);
    m.plain = inDisc(m.chosen.lens, std::nullopt);
    m.lens = inDisc(m.chosen.lens, m.chosen.lens);
    std::printf("%s at (%.1f, %.1f): %s\n  footprint in the disc %d -> %d, share of its opacity %.3f -> %.3f\n",
                case_.name.c_str(), click.x(), click.y(), describedLens(m.chosen).c_str(), m.plain.footprint,
                m.lens.footprint, m.plain.share, m.lens.share);
    return m;
  }

  Image render(const std::optional<LensParams>& lens) const {
    RenderSettings s = case_.settings;
    s.lens = lens;
    return raycaster_.render(case_.camera, s);
  }

 private:
  InDisc inDisc(const LensParams& disc, const std::optional<LensParams>& lens) const {
    RenderSettings s = case_.settings;
    s.lens = lens;
    RenderSettings rays = s;
    if (rays.lens) rays.lens->localLighting = rays.lens->localOpacity = false;
    const Image footprint = geometry_.render(case_.camera, rays);
    const std::vector<float> share = raycaster_.maskShare(case_.camera, s, *hidden_);
    InDisc r;
    int pixels = 0;
    for (int y = 0; y < s.height; ++y)
      for (int x = 0; x < s.width; ++x) {
        if ((Vec2d(x + 0.5, y + 0.5) - disc.center).length() > disc.radius) continue;
        const size_t n = size_t(y) * size_t(s.width) + size_t(x);
        ++pixels;
        r.footprint += footprint.pixels[n].a > 0.0f;
        r.share += share[n];
      }
    r.share /= std::max(pixels, 1);
    return r;
  }

  const UseCase& case_;
  Raycaster raycaster_, geometry_;
  openvdb::MaskGrid::Ptr hidden_;
};

/// A use-case seen from the default front view (azimuth 0, elevation 0) at 640x360.
UseCase frontView(std::string name, Volume volume, TransferFunction tf, int label, double radius) {
  UseCase c;
  c.name = std::move(name);
  c.volume = std::move(volume);
  c.camera = Camera::fitted(Raycaster(c.volume).worldBounds(), 0.0, 0.0, 1.0);
  c.settings.width = 640;
  c.settings.height = 360;
  c.tf = std::move(tf);
  c.label = label;
  c.radius = radius;
  return c;
}

UseCase polylineCase(const char* kind, int size, double radius) {
  Volume volume = synthPolylineVolume(kind, size);
  const TransferFunction tf = densityPreset(0.0f, volume.info.valueMax);
  return frontView(std::string(kind) + " " + std::to_string(size) + "^3", std::move(volume), tf, kHiddenLines, radius);
}

UseCase bagCase() { return frontView("bag 256^3", synthBaggage(256), baggagePreset(2), kBagShuriken, 30.0); }
UseCase chestCase() { return frontView("chest 256^3", synthChest(256), ctPreset("soft-tissue"), kChestTumour, 40.0); }

/// What a use-case must keep: the lens' share of the disc's opacity, its ratio to the plain
/// share, and the ratio of the footprints.
struct Floors {
  double share, shareGain, footprintGain;
};

void expectAtLeast(const Measured& m, const Floors& floors) {
  // The share autoLens reports knows only where the clicked ray meets the target, not the ground
  // truth: measured, it is 0.01 to 0.23 off the ground truth's (0.39 against 0.63 on the real
  // tracts, whose corpus callosum arches up towards the eye away from the clicked ray).
  EXPECT_NEAR(m.chosen.targetShare, m.lens.share, 0.27);
  EXPECT_GE(m.lens.share, floors.share);
  EXPECT_GE(m.lens.share, floors.shareGain * m.plain.share);
  EXPECT_GE(m.lens.footprint, floors.footprintGain * m.plain.footprint);
}

Measured measure(const UseCase& c, const std::optional<Vec2d>& click) {
  const UseCaseRun run(c);
  return run.at(click.value_or(run.glimpse()));
}

/// A 64^3 volume of 1 mm voxels seen from +z (frontCamera): a veil of 0.3 for z in [44, 48]
/// with a clear hole of radius 4 about (40, 32), over a target of 1.0 where `inTarget(x, y, z)`.
Volume veiled(bool (*inTarget)(double, double, double)) {
  DenseSource source{openvdb::Coord(64), [inTarget](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < 64; ++y)
                           for (int x = 0; x < 64; ++x) {
                             const bool veil = z >= 44 && z <= 48 && Vec3d(x - 40.0, y - 32.0, 0.0).length() > 4.0;
                             out[n++] = inTarget(x, y, z) ? 1.0f : veil ? 0.3f : 0.0f;
                           }
                     }};
  const float threshold = 0.1f;
  return makeVolume(source, VolumeInfo{}, &threshold);
}

/// The veil over a solid ball of radius 8 about (31.5, 31.5, 24).
Volume veiledBall() {
  return veiled([](double x, double y, double z) { return Vec3d(x - 31.5, y - 31.5, z - 24.0).length() <= 8.0; });
}

/// The veil over a plate 3 voxels thick, z in [30, 32], of radius 8 about (31.5, 31.5).
Volume veiledPlate() {
  return veiled([](double x, double y, double z) { return z >= 30.0 && z <= 32.0 && std::hypot(x - 31.5, y - 31.5) <= 8.0; });
}

/// A veiled target seen from +z (frontCamera, 320x180) with the lens autoLens chooses at the
/// target's top centre, (31.5, 31.5, 32), lens radius 40 px.
struct VeiledCase {
  explicit VeiledCase(Volume veiled) : volume(std::move(veiled)), raycaster(volume) {
    raycaster.setTransferFunction(TransferFunction({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.1f, 0.0f}, {0.3f, 0.35f}, {1.0f, 0.9f}}));
    settings.width = 320;
    settings.height = 180;
    LensParams base;
    base.radius = 40.0;
    chosen = autoLens(raycaster, camera, settings, camera.project(Vec3d(31.5, 31.5, 32.0), 320, 180), base);
    std::printf("%s\n", describedLens(chosen).c_str());
  }

  Volume volume;
  Raycaster raycaster;
  Camera camera = test::frontCamera();
  RenderSettings settings;
  AutoLens chosen;
};

/// The lens' axis goes through the veil's hole and meets nothing on its way, and the centre
/// pixel's ray, which plainly meets the veil (opacity about 0.8) in front of t_min, meets
/// nothing there through the lens (without its local effects, which act beyond t_min).
void expectTheAxisThroughTheHole(const VeiledCase& c) {
  ASSERT_TRUE(c.chosen.lens.gap);
  const Ray through = RayGenerator(c.camera, 320, 180)(c.chosen.lens.gap->x(), c.chosen.lens.gap->y());
  const Vec3d atVeil = through.origin + through.direction * ((46.0 - through.origin.z()) / through.direction.z());
  EXPECT_LT(Vec3d(atVeil.x() - 40.0, atVeil.y() - 32.0, 0.0).length(), 4.0) << "the gap's ray misses the hole";
  EXPECT_LT(c.chosen.gapOpacity, 0.05);
  RenderSettings lensed = c.settings;
  lensed.lens = c.chosen.lens;
  lensed.lens->localOpacity = lensed.lens->localLighting = false;
  const auto weightInFront = [&](const RenderSettings& s) {
    double weight = 0.0;
    for (const RaySample& sample : c.raycaster.probe(c.camera, s, c.chosen.lens.center.x(), c.chosen.lens.center.y()))
      if (sample.depth < c.chosen.lens.tMin) weight += sample.weight;
    return weight;
  };
  EXPECT_GT(weightInFront(c.settings), 0.7);
  EXPECT_LT(weightInFront(lensed), 0.05);
}

// The click sees the ball through the veil. autoLens finds the ball's front (z = 32, depth
// 200 - 8 - 0.5 from the eye at z = 231.5) as the target, and the hole beside the click as the
// gap: the gathered rays follow the hole's ray and turn to the ball, so that the disc sees it
// clear.
TEST(LensUseCases, TheAxisSlipsThroughTheGapBesideTheClick) {
  const VeiledCase c(veiledBall());
  EXPECT_NEAR(c.chosen.targetFrom, (c.camera.eye() - Vec3d(31.5, 31.5, 32.0)).length(), 1.5);
  expectTheAxisThroughTheHole(c);
  // The gap moves no pixel outside the disc (R3).
  RenderSettings lensed = c.settings;
  lensed.lens = c.chosen.lens;
  const Image plain = c.raycaster.render(c.camera, c.settings), bent = c.raycaster.render(c.camera, lensed);
  for (int y = 0; y < 180; ++y)
    for (int x = 0; x < 320; ++x) {
      if ((Vec2d(x + 0.5, y + 0.5) - c.chosen.lens.center).length() <= c.chosen.lens.radius) continue;
      const Rgba &p = plain.at(x, y), &q = bent.at(x, y);
      ASSERT_TRUE(p.r == q.r && p.g == q.g && p.b == q.b && p.a == q.a) << "pixel " << x << ", " << y;
    }
}

// The same veil over a plate 3 voxels thick: from the hole's ray at the plate's depth the fan
// would turn about 70 degrees to face the plate's middle, 8.5 voxels across, and show it
// edge-on. autoLens gathers the rays down the hole to where the turn is 45 degrees, above the
// plate and still under the veil, and the disc sees the plate clear (through the click, as
// before, it gave 0.095 of the disc).
TEST(LensUseCases, BesideAThinTargetTheGapsRaysFanOutHigherUp) {
  const VeiledCase c(veiledPlate());
  EXPECT_NEAR(c.chosen.targetFrom, c.camera.eye().z() - 32.5, 1.5);  // the plate's top voxels end at z = 32.5
  expectTheAxisThroughTheHole(c);
  // Gathered to higher up than just in front of the plate, but under the veil (z = 44 .. 48).
  EXPECT_LT(c.chosen.lens.tMin, c.chosen.targetFrom - 4.0);
  EXPECT_GT(c.chosen.lens.tMin, c.camera.eye().z() - 43.5);
  EXPECT_GT(c.chosen.targetShare, 0.3);
}

/// The thesis' DTI case on a real whole-brain tractogram (../shared/data/streamlines/stroke.trk.gz,
/// 36,763 streamlines, RAS mm) with a ground truth stated by anatomy: the corpus callosum is the
/// commissural fibres, those crossing the mid-sagittal plane x = 0 above the anterior
/// commissure (z > 0) between its genu and splenium (-45 < y < 40). They are tagged, and the
/// density's labels grid holds them (synthDensity), at the thesis' kernel of 15 voxels at 512.
UseCase realCorpusCallosum() {
  PolylineSet read = readPolylines(std::filesystem::path(VOXLENS_SHARED_DATA) / "streamlines/stroke.trk.gz");
  PolylineSet tagged;
  tagged.lengthUnit = read.lengthUnit;
  tagged.source = read.source;
  tagged.attributes = read.attributes;
  int commissural = 0;
  for (std::size_t i = 0; i < read.count(); ++i) {
    const openvdb::Vec3f* p = read.begin(i);
    const std::vector<openvdb::Vec3f> line(p, p + read.size(i));
    bool crosses = false;
    for (std::size_t k = 1; k < line.size() && !crosses; ++k) {
      if ((line[k - 1].x() < 0.0f) == (line[k].x() < 0.0f)) continue;
      const float u = line[k - 1].x() / (line[k - 1].x() - line[k].x());
      const openvdb::Vec3f at = line[k - 1] + (line[k] - line[k - 1]) * u;
      crosses = at.z() > 0.0f && at.y() > -45.0f && at.y() < 40.0f;
    }
    commissural += crosses;
    tagged.add(line, crosses ? kHiddenLines : kContextLines);
  }
  std::printf("stroke.trk.gz: %d of %zu streamlines cross the midline above the anterior commissure\n", commissural,
              read.count());
  KdeOptions options;
  options.resolution = 256;
  options.radius = 7.5;
  Volume volume = synthDensity(tagged, options, "corpus callosum");
  const TransferFunction tf = densityPreset(0.0f, volume.info.valueMax);
  return frontView("stroke.trk.gz 256^3", std::move(volume), tf, kHiddenLines, 75.0);  // from above (+z, superior)
}

// Measured, lens radius 75 px: corpus callosum 0.057 -> 0.641 (11x), footprint 3588 -> 13449
// (3.7x), through a gap whose rays fan out at 544 mm, 4.3 mm in front of the target. All
// three targets met.
TEST(LensUseCases, RealTractsTheCorpusCallosumUnderTheCortex) {
  expectAtLeast(measure(realCorpusCallosum(), std::nullopt), {0.6, 9.0, 3.5});
}

// The targets for every use-case: share >= 0.3, share >= 3x plain, footprint >= 3x
// plain. The floors below are what the automatic lens gives today (measured, 640x360), a little
// under; where a target is not met the comment says so.

// Measured, lens radius 30 px: shuriken's share of the disc 0.024 -> 0.587 (24x), footprint
// 425 -> 2000 (4.7x). All three met.
TEST(LensUseCases, BagTheShurikenBetweenTheMugs) {
  const UseCase c = bagCase();
  expectAtLeast(measure(c, c.camera.project(Vec3d(325.0, 205.0, 372.0) - Vec3d(1.25), 640, 360)), {0.57, 20.0, 4.4});
}

// Measured, lens radius 40 px: tumour 0.027 -> 0.315 (12x), footprint 814 -> 3166 (3.9x),
// through the rib gap with opacity 0.3 of the chest wall still in front. All three met.
TEST(LensUseCases, ChestTheTumourBehindTheRibs) {
  const UseCase c = chestCase();
  expectAtLeast(measure(c, c.camera.project(Vec3d(135.0, 232.5, 296.0) - Vec3d(200.0 / 256.0), 640, 360)), {0.3, 10.0, 3.6});
}

// Measured, lens radius 45 px: vortex 0.104 -> 0.609 (5.9x) at 256^3, 0.096 -> 0.646 (6.7x)
// at 512^3; footprint 4.0x and 4.1x. All three met.
TEST(LensUseCases, FlowTheVortexAmongTheStreamBundles) {
  for (int size : {256, 512}) {
    const UseCase c = polylineCase("flow", size, 45.0);
    expectAtLeast(measure(c, std::nullopt), {0.58, 5.5, 3.8});
  }
}

// Measured, lens radius 30 px: holding pattern 0.051 -> 0.521 (10x) at 256^3, 0.044 -> 0.498
// (11x) at 512^3; footprint 5.1x and 5.8x. All three met.
TEST(LensUseCases, FlightsTheHoldingPatternUnderTheAirways) {
  for (int size : {256, 512}) {
    const UseCase c = polylineCase("flights", size, 30.0);
    expectAtLeast(measure(c, std::nullopt), {0.47, 9.0, 4.9});
  }
}

// Measured, lens radius 30 px: bridge 0.068 -> 0.644 (9.5x) at 256^3, 0.038 -> 0.649 (17x) at
// 512^3; footprint 2.0x and 2.1x. Not met there: the footprint's 3x. The bridge, 70 x 60 mm, is
// wider than that disc, and plain rays between its fascicles already meet it in 40% of the
// disc's pixels, so no lens of that size can triple it.
// A lens that holds the bridge's whole projection (135 px: its plain footprint is the same at
// 150 px) meets all three: 0.031 -> 0.468 (15x) at 256^3, 0.014 -> 0.457 (33x) at 512^3;
// footprint 10566 -> 36696 (3.5x) and 10442 -> 36552 (3.5x).
TEST(LensUseCases, FibresTheBridgeUnderTheFascicles) {
  for (int size : {256, 512}) {
    expectAtLeast(measure(polylineCase("fibres", size, 30.0), std::nullopt), {0.62, 9.0, 1.9});
    expectAtLeast(measure(polylineCase("fibres", size, 135.0), std::nullopt), {0.44, 13.0, 3.3});
  }
}

}  // namespace
}  // namespace voxlens
