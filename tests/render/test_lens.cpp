// The obstruction-free lens: context kept outside the disc (R3), the hidden target revealed (R4)
// on the labelled bag and chest phantom, no seam at the rim, the opening animation, exact
// skipping, and bad parameters.
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Lens.h>
#include <voxlens/render/Raycaster.h>

#include <cmath>

namespace voxlens {
namespace {

using test::maxDifference;

using openvdb::Vec2d;
using openvdb::Vec3d;

const Volume& bag256() {
  static const Volume bag = synthBaggage(256);
  return bag;
}

using test::indicatorOf;
using test::maskOfLabel;

/// R4's measure: of the pixels whose rays meet the object at all, the share where the object
/// contributes at least half of the pixel's opacity.
struct Visibility {
  int footprint = 0, visible = 0;
  double share() const { return footprint ? double(visible) / footprint : 0.0; }
};

Visibility visibilityOf(const Raycaster& raycaster, const Volume& volume, int label, const Camera& camera,
                        const RenderSettings& settings) {
  const std::vector<float> shares = raycaster.maskShare(camera, settings, *maskOfLabel(volume, label));
  Raycaster geometry(indicatorOf(volume, label));
  geometry.setTransferFunction(TransferFunction({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.499f, 0.0f}, {0.5f, 1.0f}}));
  RenderSettings plainRays = settings;
  if (plainRays.lens) plainRays.lens->localLighting = plainRays.lens->localOpacity = false;
  const Image footprint = geometry.render(camera, plainRays);
  Visibility v;
  for (size_t n = 0; n < shares.size(); ++n) {
    if (footprint.pixels[n].a <= 0.0f) continue;
    ++v.footprint;
    v.visible += shares[n] >= 0.5f;
  }
  return v;
}

/// The bag seen from the front, where the shuriken shows only through the gap between mugs A
/// and B (data/baggage.md), and the pixel of that gap.
struct ShurikenView {
  Camera camera;
  RenderSettings settings;
  Vec2d glimpse;
};

ShurikenView shurikenView(const Raycaster& raycaster) {
  ShurikenView view;
  view.camera = Camera::fitted(raycaster.worldBounds(), 0.0, 0.0, 1.0);
  view.settings.width = 640;
  view.settings.height = 360;
  // The gap between the mugs at the height of the shuriken's centre, at the mugs' front.
  view.glimpse = view.camera.project(Vec3d(325.0, 205.0, 372.0) - Vec3d(1.25), 640, 360);
  return view;
}

/// R4: the best share any of `presets` shows, and the share under the auto lens at `glimpse`
/// with `lensTf` (the view the user glimpses the target in).
struct Revealed {
  double bestPreset = 0.0;
  Visibility lens;
};

Revealed revealed(const Volume& volume, int label, const Camera& camera, RenderSettings settings,
                  const std::vector<std::pair<std::string, TransferFunction>>& presets, const TransferFunction& lensTf,
                  const Vec2d& glimpse, double lensRadius) {
  Raycaster raycaster(volume);
  Revealed r;
  for (const auto& [name, tf] : presets) {
    raycaster.setTransferFunction(tf);
    const Visibility v = visibilityOf(raycaster, volume, label, camera, settings);
    std::printf("%-12s %s visible in %4d of %4d pixels (%.3f)\n", name.c_str(), volume.labelNames.at(label).c_str(),
                v.visible, v.footprint, v.share());
    r.bestPreset = std::max(r.bestPreset, v.share());
  }
  raycaster.setTransferFunction(lensTf);
  LensParams base;
  base.radius = lensRadius;
  settings.lens = autoLens(raycaster, camera, settings, glimpse, base).lens;
  r.lens = visibilityOf(raycaster, volume, label, camera, settings);
  std::printf("auto lens at (%.1f, %.1f): t_min %.1f mm, beta %.2f: %s visible in %d of %d pixels (%.3f)\n",
              glimpse.x(), glimpse.y(), settings.lens->tMin, settings.lens->beta, volume.labelNames.at(label).c_str(),
              r.lens.visible, r.lens.footprint, r.lens.share());
  return r;
}

// Measured (256^3 bag, 640x360): presets 0..5 show 0, 0, 15.3, 0, 0, 0% of the shuriken's
// footprint; the auto lens (60 px) at the gap between the mugs under preset 2 shows 71.2% of its
// own, 1751 of 2459 pixels (79.8% of 669 with the thesis' border blend, before the pulse was kept
// to values the preset shows).
TEST(Lens, NoBagPresetRevealsTheShurikenButTheAutoLensDoes) {
  const Volume& bag = bag256();
  const ShurikenView view = shurikenView(Raycaster(bag));
  std::vector<std::pair<std::string, TransferFunction>> presets;
  for (int p = 0; p <= 5; ++p) presets.emplace_back("preset " + std::to_string(p), baggagePreset(p));
  const Revealed r =
      revealed(bag, kBagShuriken, view.camera, view.settings, presets, baggagePreset(2), view.glimpse, 60.0);
  EXPECT_GT(r.lens.footprint, 100);
  EXPECT_LT(r.bestPreset, 0.2);
  EXPECT_GT(r.lens.share(), 0.7);
}

// Measured (256^3 chest, 640x360): the bone, soft-tissue and lung presets show 0, 12.3 and 0% of
// the tumour's footprint; the auto lens (60 px) at a rib gap under soft tissue shows 52.8%.
TEST(Lens, NoCtPresetRevealsTheChestTumourButTheAutoLensDoes) {
  const Volume chest = synthChest(256);
  const Camera camera = Camera::fitted(Raycaster(chest).worldBounds(), 0.0, 0.0, 1.0);
  RenderSettings settings;
  settings.width = 640;
  settings.height = 360;
  std::vector<std::pair<std::string, TransferFunction>> presets;
  for (const char* name : {"bone", "soft-tissue", "lung"}) presets.emplace_back(name, ctPreset(name));
  // The gap between the ribs in front of the tumour's upper half, at the chest wall.
  const Vec2d glimpse = camera.project(Vec3d(135.0, 232.5, 296.0) - Vec3d(200.0 / 256.0), 640, 360);
  const Revealed r = revealed(chest, kChestTumour, camera, settings, presets, ctPreset("soft-tissue"), glimpse, 60.0);
  EXPECT_GT(r.lens.footprint, 100);
  EXPECT_LT(r.bestPreset, 0.15);
  EXPECT_GT(r.lens.share(), 0.5);
}

bool outsideDisc(const LensParams& lens, int x, int y) {
  return (Vec2d(x + 0.5, y + 0.5) - lens.center).length() > lens.radius;
}

// The polyline use-cases (flow, flights, fibres) and the figures of all five with the
// automatic lens are in test_lens_cases.cpp.

/// A lens on the bag's gap at t_min and beta from the auto choice, for the tests below.
struct BagLens {
  Raycaster raycaster{bag256()};
  ShurikenView view;
  LensParams lens;
  BagLens() {
    raycaster.setTransferFunction(baggagePreset(2));
    view = shurikenView(raycaster);
    view.settings.width = 320;
    view.settings.height = 180;
    view.glimpse = view.glimpse * 0.5;
    LensParams base;
    base.radius = 30.0;
    lens = autoLens(raycaster, view.camera, view.settings, view.glimpse, base).lens;
  }
  Image render(const std::optional<LensParams>& with) {
    RenderSettings settings = view.settings;
    settings.lens = with;
    return raycaster.render(view.camera, settings);
  }
};

TEST(Lens, PixelsOutsideTheLensKeepTheirContext) {
  BagLens bag;
  const Image plain = bag.render(std::nullopt);
  LensParams bare = bag.lens;
  bare.localLighting = bare.localOpacity = false;
  const Image bent = bag.render(bare);
  int inside = 0, changedInside = 0;
  for (int y = 0; y < plain.height; ++y)
    for (int x = 0; x < plain.width; ++x) {
      const Rgba &p = plain.at(x, y), &q = bent.at(x, y);
      const bool same = p.r == q.r && p.g == q.g && p.b == q.b && p.a == q.a;
      if (outsideDisc(bare, x, y)) {
        ASSERT_TRUE(same) << "pixel " << x << ", " << y << " outside the lens changed";
      } else {
        ++inside;
        changedInside += !same;
      }
    }
  EXPECT_GT(changedInside, inside / 2);

  // With the local effects on, a pixel outside the lens changes only if its ray crosses the
  // focus sphere B(c, R_w), c = e + t_min a, R_w = t_min * (lens radius on the unit image plane) / |f|.
  const Image local = bag.render(bag.lens);
  const RayGenerator rays(bag.view.camera, plain.width, plain.height);
  const Vec2d axisPixel = bag.lens.gap.value_or(bag.lens.center);
  const Vec3d f = rays.planePoint(axisPixel.x(), axisPixel.y());
  const Vec3d c = bag.view.camera.eye() + f.unitSafe() * bag.lens.tMin;
  const double focusRadius = bag.lens.tMin * bag.lens.radius * rays.planeUnitsPerPixel() / f.length();
  int crossing = 0;
  for (int y = 0; y < plain.height; ++y)
    for (int x = 0; x < plain.width; ++x) {
      if (!outsideDisc(bag.lens, x, y)) continue;
      const Ray ray = rays(x + 0.5, y + 0.5);
      const Vec3d toCenter = c - ray.origin;
      const double miss = (toCenter - ray.direction * toCenter.dot(ray.direction)).length();
      if (miss < focusRadius * 1.001) {
        ++crossing;
        continue;
      }
      const Rgba &p = plain.at(x, y), &q = local.at(x, y);
      ASSERT_TRUE(p.r == q.r && p.g == q.g && p.b == q.b && p.a == q.a) << "pixel " << x << ", " << y;
    }
  EXPECT_GT(crossing, 0);  // the sphere's silhouette is a little wider than the disc
}

/// Mean absolute colour difference between horizontal neighbours (x, y), (x + 1, y) that pass `keep`.
template <typename Keep>
double meanNeighbourDifference(const Image& image, Keep&& keep) {
  double sum = 0.0;
  int pairs = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x + 1 < image.width; ++x) {
      if (!keep(x, y)) continue;
      const Rgba &p = image.at(x, y), &q = image.at(x + 1, y);
      sum += (std::abs(p.r - q.r) + std::abs(p.g - q.g) + std::abs(p.b - q.b)) / 3.0;
      ++pairs;
    }
  EXPECT_GT(pairs, 10);
  return sum / std::max(pairs, 1);
}

TEST(Lens, NoSeamAtTheRim) {
  BagLens bag;
  const Image image = bag.render(bag.lens);
  const double acrossRim = meanNeighbourDifference(image, [&](int x, int y) {
    return outsideDisc(bag.lens, x, y) != outsideDisc(bag.lens, x + 1, y);
  });
  const double inside = meanNeighbourDifference(image, [&](int x, int y) {
    return !outsideDisc(bag.lens, x, y) && !outsideDisc(bag.lens, x + 1, y);
  });
  std::printf("mean neighbour difference across the rim %.4f, inside the lens %.4f\n", acrossRim, inside);
  EXPECT_LE(acrossRim, inside);
}

TEST(Lens, TheOpeningAnimationRunsFromPlainToTheLens) {
  BagLens bag;
  const Image plain = bag.render(std::nullopt);
  const Image lens = bag.render(bag.lens);
  EXPECT_EQ(maxDifference(bag.render(lensAnimationFrame(bag.lens, 0.0)), plain), 0.0f);
  EXPECT_EQ(maxDifference(bag.render(lensAnimationFrame(bag.lens, 0.8)), lens), 0.0f);
  EXPECT_EQ(maxDifference(bag.render(lensAnimationFrame(bag.lens, 0.8, 0.8, true)), plain), 0.0f);
  const Image middle = bag.render(lensAnimationFrame(bag.lens, 0.4));
  EXPECT_GT(maxDifference(middle, plain), 0.1f);
  EXPECT_GT(maxDifference(middle, lens), 0.1f);
  // Slow in, slow out: symmetric, flat at both ends.
  EXPECT_DOUBLE_EQ(slowInSlowOut(0.5), 0.5);
  EXPECT_LT(slowInSlowOut(0.05), 0.05 * 0.2);
  EXPECT_GT(slowInSlowOut(0.95), 1.0 - 0.05 * 0.2);
  const LensParams half = lensAnimationFrame(bag.lens, 0.4);
  EXPECT_DOUBLE_EQ(half.alpha, 1.0 + (bag.lens.alpha - 1.0) * 0.5);
  EXPECT_DOUBLE_EQ(half.beta, bag.lens.beta * 0.5);
}

TEST(Lens, ADiscOutsideTheVolumesOutlineStillBendsItsRaysIntoIt) {
  // Pixels outside the volume box's outline get no ray, but not those the lens bends: a disc in
  // the empty corner of the image whose axis goes through a gap at the image's centre shows,
  // at its centre pixel, what the centre sees (its ray is the gap's, in two pieces; unshaded,
  // as the light follows each pixel's own view).
  Raycaster raycaster(bag256());
  raycaster.setTransferFunction(baggagePreset(2));
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 0.0, 0.0, 0.5);
  RenderSettings settings;
  settings.width = 320;
  settings.height = 180;
  settings.shading.enabled = false;
  const Image plain = raycaster.render(camera, settings);
  const Vec2d corner(10.5, 10.5), middle(160.5, 90.5);
  for (const Vec3d& p : {raycaster.worldBounds().min(), raycaster.worldBounds().max()})
    EXPECT_GT(camera.project(p, 320, 180).x(), 40.0) << "the box must leave the disc outside its outline";
  ASSERT_EQ(plain.at(10, 10).a, 0.0f);
  ASSERT_GT(plain.at(160, 90).a, 0.05f);
  LensParams lens;
  lens.center = corner;
  lens.gap = middle;
  lens.radius = 20.0;
  lens.alpha = lens.beta = 0.0;
  lens.tMin = 1.0;
  lens.localLighting = lens.localOpacity = false;
  settings.lens = lens;
  const Image bent = raycaster.render(camera, settings);
  const Rgba &seen = bent.at(10, 10), &there = plain.at(160, 90);
  EXPECT_NEAR(seen.a, there.a, 1.0f / 255.0f);
  EXPECT_NEAR(seen.r, there.r, 1.0f / 255.0f);
  EXPECT_NEAR(seen.g, there.g, 1.0f / 255.0f);
}

TEST(Lens, StraightLensRaysEqualPlainRays) {
  // alpha = 1, beta = 0 and no turn: every ray is its straight ray, marched in two pieces
  // across t_min.
  BagLens bag;
  LensParams straight = bag.lens;
  straight.alpha = 1.0;
  straight.beta = 0.0;
  straight.axisRotation = openvdb::math::Quatd::identity();
  straight.localLighting = straight.localOpacity = false;
  EXPECT_LE(maxDifference(bag.render(straight), bag.render(std::nullopt)), 1.0f / 255.0f);
}

/// The bag's auto lens with an opacity pulse twice as wide, which reaches below the preset's
/// threshold (into air): the focus sphere is then marched with a skip map of its own.
LensParams liftingHiddenValues(const BagLens& bag) {
  LensParams lens = bag.lens;
  lens.pulse->sigma *= 2.0f;
  EXPECT_FALSE(bag.raycaster.transferFunction().visibleValues().contains(lens.pulse->mean - 3.0f * lens.pulse->sigma));
  return lens;
}

TEST(Lens, SkippingStaysExactWithTheLens) {
  // The sphere's own skip map must drop only samples of zero opacity too.
  BagLens bag;
  RenderSettings settings = bag.view.settings;
  settings.lens = liftingHiddenValues(bag);
  settings.lens->axisRotation = openvdb::math::Quatd(Vec3d(0, 1, 0), 0.3);
  settings.lens->lightRotation = openvdb::math::Quatd(Vec3d(1, 0, 0), 0.5);
  const Image skipped = bag.raycaster.render(bag.view.camera, settings);
  settings.skipEmptySpace = false;
  EXPECT_EQ(maxDifference(skipped, bag.raycaster.render(bag.view.camera, settings)), 0.0f);
}

TEST(Lens, TheSphereSkipMapIsKeptOnlyForTheSameSphere) {
  // The focus sphere's skip map is kept from one frame to the next: the frame again gives the
  // same bits, and after another transfer function the frame is that of a raycaster that never
  // kept one.
  BagLens bag;
  RenderSettings settings = bag.view.settings;
  settings.lens = liftingHiddenValues(bag);
  const Image first = bag.raycaster.render(bag.view.camera, settings);
  EXPECT_EQ(maxDifference(first, bag.raycaster.render(bag.view.camera, settings)), 0.0f);
  bag.raycaster.setTransferFunction(baggagePreset(3.0));
  const Image afterChange = bag.raycaster.render(bag.view.camera, settings);
  Raycaster fresh(bag256());
  fresh.setTransferFunction(baggagePreset(3.0));
  EXPECT_EQ(maxDifference(afterChange, fresh.render(bag.view.camera, settings)), 0.0f);
  EXPECT_GT(maxDifference(first, afterChange), 0.1f);
}

TEST(Lens, BadParametersAreRefused) {
  BagLens bag;
  auto refused = [&](auto change, const std::string& expected) {
    RenderSettings settings = bag.view.settings;
    settings.lens = bag.lens;
    change(*settings.lens);
    const std::string message = test::errorOf([&] { bag.raycaster.render(bag.view.camera, settings); });
    EXPECT_NE(message.find(expected), std::string::npos) << message;
  };
  refused([](LensParams& l) { l.radius = 0.0; }, "--radius");
  refused([](LensParams& l) { l.radius = -5.0; }, "--radius");
  refused([](LensParams& l) { l.alpha = 1.5; }, "--alpha");
  refused([](LensParams& l) { l.alpha = -0.1; }, "--alpha");
  refused([](LensParams& l) { l.beta = -1.0; }, "--beta");
  refused([](LensParams& l) { l.tMin = std::nan(""); }, "--tmin");
  refused([](LensParams& l) { l.center = Vec2d(-3.0, 10.0); }, "off the 320x180 image");
  refused([](LensParams& l) { l.center = Vec2d(10.0, 500.0); }, "off the 320x180 image");
  refused([](LensParams& l) { l.gap = Vec2d(330.0, 10.0); }, "gap (330, 10) is off the 320x180 image");
  refused([](LensParams& l) { l.pulse = ValuePulse{100.0f, 0.0f}; }, "sigma over 0");
  refused([](LensParams& l) { l.blendPower = 0.5; }, "border blend's power");
  refused([](LensParams& l) { l.blendPower = std::nan(""); }, "border blend's power");
  Camera orthographic = bag.view.camera;
  orthographic.orthographic = true;
  RenderSettings settings = bag.view.settings;
  settings.lens = bag.lens;
  EXPECT_NE(test::errorOf([&] { bag.raycaster.render(orthographic, settings); }).find("perspective"), std::string::npos);
  // Auto on a pixel that sees nothing says so.
  EXPECT_NE(test::errorOf([&] { autoLens(bag.raycaster, bag.view.camera, bag.view.settings, Vec2d(2, 2), LensParams{}); })
                .find("meets nothing visible"),
            std::string::npos);
}

}  // namespace
}  // namespace voxlens
