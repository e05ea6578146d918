// The raycaster against an independent dense reference on every SIMD target, packets against
// single rays per target, analytic cases, preset order on the labelled bag, thread-count
// determinism and bad settings.
#include "ReferenceRenderer.h"
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/Simd.h>

#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <optional>

namespace voxlens {
namespace {

using test::maxDifference;

using openvdb::Coord;
using openvdb::Vec3d;

const Volume& smallBag() {
  static const Volume bag = synthBaggage(96);
  return bag;
}

/// White, with opacity 0 below 0.999 and `alpha` at 1: only samples whose interpolated value is 1
/// count (the analytic slabs).
TransferFunction onlyOnes(float alpha) {
  return TransferFunction({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.999f, 0.0f}, {1.0f, alpha}});
}

/// A square frame of side pixels, step 1/4, without shading (the analytic cases).
RenderSettings unshadedSquare(int side) {
  RenderSettings settings;
  settings.width = settings.height = side;
  settings.step = 0.25;
  settings.shading.enabled = false;
  return settings;
}

/// Makes the kernel use one SIMD target while it lives.
struct ForcedTarget {
  explicit ForcedTarget(const std::string& name) { useSimdTarget(name); }
  ~ForcedTarget() { useSimdTarget("best"); }
};

bool hasTarget(const std::string& name) {
  const auto targets = simdTargets();
  return std::find(targets.begin(), targets.end(), name) != targets.end();
}

/// The SIMD targets a test runs on; those this processor or build lacks are skipped by name.
class OnEachTarget : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (!hasTarget(GetParam()))
      GTEST_SKIP() << "this processor or build has no " << GetParam() << " target (it has: " << ::testing::PrintToString(simdTargets())
                   << ")";
    forced_.emplace(GetParam());
    ASSERT_EQ(simdTarget(), GetParam());
  }
  void TearDown() override { forced_.reset(); }

 private:
  std::optional<ForcedTarget> forced_;
};

INSTANTIATE_TEST_SUITE_P(Simd, OnEachTarget, ::testing::Values("avx512", "avx2", "sse4", "scalar"),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

/// The small bag in slices 2.5 times as thick as its columns are wide, as a CT's often are.
const Volume& thickSlicedBag() {
  static const Volume bag = [] {
    Volume v = smallBag();
    v.grid = smallBag().grid->deepCopy();
    v.grid->transform().postScale(Vec3d(1.0, 1.0, 2.5));
    v.info.spacing = Vec3d(1.0, 1.0, 2.5);
    return v;
  }();
  return bag;
}

TEST_P(OnEachTarget, FramesMatchTheIndependentReference) {
  RenderSettings settings;
  settings.width = 96;
  settings.height = 64;
  int compared = 0;
  std::uint64_t framesWithBlocksLeftOut = 0;
  for (const Volume* bag : {&smallBag(), &thickSlicedBag()}) {
    const test::DenseVolume dense = test::denseCopy(*bag);
    Raycaster raycaster(*bag);
    for (double preset : {0.0, 2.0, 3.5, 5.0}) {
      // One transfer function for the three views: the later ones march runs without the blocks
      // the earlier ones found empty.
      const TransferFunction tf = baggagePreset(preset);
      raycaster.setTransferFunction(tf);
      for (const auto& [azimuth, elevation] : {std::pair{0.0, 0.0}, std::pair{35.0, 20.0}, std::pair{200.0, -40.0}}) {
        const Camera camera = Camera::fitted(raycaster.worldBounds(), azimuth, elevation, 1.3);
        RenderStats stats;
        const Image fast = raycaster.render(camera, settings, nullptr, &stats);
        const test::ImageDifference d = test::compareImages(fast, test::referenceRender(dense, tf, camera, settings));
        // The engine's table of 4096 colours and its interpolated x^shininess against exact ones:
        // about 5e-4 at most on this bag.
        const std::string where = "spacing z " + std::to_string(bag->info.spacing.z()) + ", preset " +
                                  std::to_string(preset) + ", azimuth " + std::to_string(azimuth);
        EXPECT_LE(d.mean, 0.1 / 255.0) << where;
        EXPECT_LE(d.largest, 2.0 / 255.0) << where;
        EXPECT_GT(d.pixels, 150u) << where;
        ++compared;
        framesWithBlocksLeftOut += stats.blocksLeftOut > 0;
      }
    }
  }
  EXPECT_EQ(compared, 24);
  EXPECT_GE(framesWithBlocksLeftOut, 2u) << "pruning empty blocks is not exercised";
}

/// The small bag under a baggage preset, from one view, in a small image.
struct SmallBagShot {
  Raycaster raycaster{smallBag()};
  RenderSettings settings;
  Camera camera;
  SmallBagShot(double preset, int width, int height, double azimuth, double elevation, double zoom) {
    raycaster.setTransferFunction(baggagePreset(preset));
    settings.width = width;
    settings.height = height;
    camera = Camera::fitted(raycaster.worldBounds(), azimuth, elevation, zoom);
  }
  Image render(RenderStats& stats) const { return raycaster.render(camera, settings, nullptr, &stats); }
};

TEST(Raycaster, FramesAfterPruningEqualTheFirst) {
  const SmallBagShot shot(2.0, 160, 100, 25, 15, 1.3);
  RenderStats first, second;
  const Image a = shot.render(first);
  const Image b = shot.render(second);
  EXPECT_EQ(first.blocksLeftOut, 0u);
  EXPECT_GT(second.blocksLeftOut, 0u);
  EXPECT_EQ(maxDifference(a, b), 0.0f);
  EXPECT_EQ(second.samples, first.samples);  // the same samples: only blocks without any are left out
}

TEST(Raycaster, SkippingReallySkips) {
  SmallBagShot shot(5.0, 96, 64, 30, 20, 1.0);
  RenderStats skipped, all;
  const Image a = shot.render(skipped);
  shot.settings.skipEmptySpace = false;
  const Image b = shot.render(all);
  EXPECT_LE(maxDifference(a, b), 1.0f / 255.0f);
  EXPECT_LT(skipped.samples * 5, all.samples) << skipped.samples << " vs " << all.samples;
}

TEST(Raycaster, ObjectsFarApartRenderWithoutADenseBlockField) {
  // Two 128^3 cubes at opposite corners of a 2120^3 box: the box of their blocks is larger
  // than a dense block field may be, so rays step between them block by block, and stay exact.
  Volume spread;
  spread.grid = openvdb::FloatGrid::create(0.0f);
  for (const Coord& corner : {Coord(8), Coord(1984)})
    spread.grid->tree().fill(openvdb::CoordBBox(corner, corner.offsetBy(127)), 1.0f, true);
  spread.info.dims = Coord(2120);
  spread.info.valueMax = 1.0f;
  Raycaster raycaster(spread);
  raycaster.setTransferFunction(TransferFunction({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.4f, 0.0f}, {0.5f, 0.5f}}));
  RenderSettings settings;
  settings.width = 48;
  settings.height = 32;
  settings.step = 1.0;
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 0, 0, 1.0);
  RenderStats skippedStats, allStats;
  const Image skipped = raycaster.render(camera, settings, nullptr, &skippedStats);
  settings.skipEmptySpace = false;
  const Image all = raycaster.render(camera, settings, nullptr, &allStats);
  EXPECT_LE(maxDifference(skipped, all), 1.0f / 255.0f);
  EXPECT_LT(skippedStats.samples * 100, allStats.samples);
  int seen = 0;
  for (const Rgba& p : skipped.pixels) seen += p.a > 0.1f;
  EXPECT_GE(seen, 2) << "both cubes show";
}

/// A homogeneous slab of constant value, seen face-on: its opacity is 1 - (1-a)^L.
TEST(Raycaster, SlabTransmittanceIsAnalytic) {
  const Coord dims(32, 32, 32);
  const int thickness = 10;  // voxels z in [11, 20] hold 1, the rest 0
  DenseSource source{dims, [&](int z0, int z1, float* out) {
                       for (int z = z0; z < z1; ++z)
                         std::fill(out + size_t(z - z0) * 32 * 32, out + size_t(z - z0 + 1) * 32 * 32,
                                   (z >= 11 && z < 11 + thickness) ? 1.0f : 0.0f);
                     }};
  const float threshold = 0.5f;
  Volume slab = makeVolume(source, VolumeInfo{}, &threshold);
  Raycaster raycaster(slab);
  const float alpha = 0.1f;
  raycaster.setTransferFunction(onlyOnes(alpha));
  const RenderSettings settings = unshadedSquare(9);
  Camera camera;
  camera.orthographic = true;
  camera.orthoHeight = 8.0;
  camera.target = Vec3d(15.5, 15.5, 15.5);
  camera.distance = 100.0;
  const Image image = raycaster.render(camera, settings);
  // Samples with value exactly 1 lie in z in [11, 11 + thickness - 1]: (thickness-1)/step + 1 of them.
  const int samples = int((thickness - 1) / settings.step) + 1;
  const double expected = 1.0 - std::pow(1.0 - alpha, settings.step * samples);
  EXPECT_NEAR(image.at(4, 4).a, expected, 1e-5);
  EXPECT_NEAR(image.at(4, 4).r, expected, 1e-5);
}

TEST(Raycaster, OpacityIsPerWorldDistanceThroughVoxelsOfAnyShape) {
  // Voxels 1 x 1 x 4 mm, as a CT's thick slices are. Slabs of 1s seen down k (slices) and down i
  // (columns): the step is a world distance, in units of the shortest edge (1 mm), in every
  // direction, so a slab's opacity follows its world thickness. Marching in index steps would
  // see 3 slices as 2 units deep instead of 8 mm.
  const Coord dims(32, 32, 16);
  const auto render = [&](int axis, int from, int count) {
    DenseSource source{dims, [&](int z0, int z1, float* out) {
                         for (int z = z0; z < z1; ++z)
                           for (int y = 0; y < dims.y(); ++y)
                             for (int x = 0; x < dims.x(); ++x) {
                               const int along = axis == 0 ? x : z;
                               out[(size_t(z - z0) * dims.y() + y) * dims.x() + x] = along >= from && along < from + count ? 1.0f : 0.0f;
                             }
                       }};
    VolumeInfo info;
    info.spacing = Vec3d(1.0, 1.0, 4.0);
    const float threshold = 0.5f;
    const Volume slab = makeVolume(source, info, &threshold);
    Raycaster raycaster(slab);
    raycaster.setTransferFunction(onlyOnes(0.05f));
    const RenderSettings settings = unshadedSquare(9);
    Camera camera = Camera::fitted(raycaster.worldBounds(), axis == 0 ? 90.0 : 0.0, 0.0, 1.0);
    camera.orthographic = true;
    camera.orthoHeight = 8.0;
    const Vec3d view = camera.forward();
    EXPECT_NEAR(std::abs(view[axis]), 1.0, 1e-9) << "the camera looks down axis " << axis;
    return raycaster.render(camera, settings).at(4, 4).a;
  };
  // Samples of value exactly 1 lie between the centres of the first and last voxel of 1s: 8 mm for
  // slices 2 .. 4, 11 mm for columns 8 .. 19; thickness / step + 1 of them, the lattice falling on
  // whole millimetres here.
  const auto expected = [](double millimetres) { return 1.0 - std::pow(1.0 - 0.05, 0.25 * (millimetres / 0.25 + 1.0)); };
  EXPECT_NEAR(render(2, 2, 3), expected(8.0), 1e-4);
  EXPECT_NEAR(render(0, 8, 12), expected(11.0), 1e-4);
  // 3 slices and 9 columns: 8 mm each, the same opacity.
  EXPECT_NEAR(render(2, 2, 3), render(0, 8, 9), 1e-4);
}

TEST(Raycaster, SphereSilhouetteRadiusMatchesTheProjection) {
  const Coord dims(64, 64, 64);
  const double radius = 20.0;
  DenseSource source{dims, [&](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < 64; ++y)
                           for (int x = 0; x < 64; ++x)
                             out[n++] = float(std::clamp(radius + 0.5 - Vec3d(x - 31.5, y - 31.5, z - 31.5).length(), 0.0, 1.0));
                     }};
  const float threshold = 0.0f;
  Volume sphere = makeVolume(source, VolumeInfo{}, &threshold);
  Raycaster raycaster(sphere);
  raycaster.setTransferFunction(TransferFunction({{0, 1, 1, 1}, {1, 1, 1, 1}}, {{0.5f, 0.0f}, {0.5001f, 1.0f}}));
  const RenderSettings settings = unshadedSquare(201);
  Camera camera;
  camera.target = Vec3d(31.5, 31.5, 31.5);
  camera.distance = 200.0;
  camera.fovYDegrees = 20.0;
  const Image image = raycaster.render(camera, settings);
  // Perspective: the silhouette's angular radius is asin(r / d).
  const double expected = std::tan(std::asin(radius / camera.distance)) / std::tan(10.0 * M_PI / 180.0) * 100.5;
  int covered = 0;
  for (const Rgba& p : image.pixels) covered += p.a > 0.5f;
  EXPECT_NEAR(std::sqrt(covered / M_PI), expected, 1.0);
}

TEST(Raycaster, PresetsFilterMoreAndPresetFiveShowsOnlyMetal) {
  const Volume& bag = smallBag();
  Raycaster raycaster(bag);
  RenderSettings settings;
  settings.width = 120;
  settings.height = 80;
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 30, 20);
  size_t previous = SIZE_MAX;
  for (int preset = 0; preset <= 5; ++preset) {
    raycaster.setTransferFunction(baggagePreset(preset));
    const Image image = raycaster.render(camera, settings);
    size_t visible = 0;
    for (const Rgba& p : image.pixels) visible += p.a > 0.02f;
    EXPECT_LE(visible, previous) << "preset " << preset;
    previous = visible;
  }
  // Preset 5: every visible pixel's first visible sample lies on a metal object.
  raycaster.setTransferFunction(baggagePreset(5));
  const Image image = raycaster.render(camera, settings);
  auto labels = bag.labels->getConstAccessor();
  int metal = 0, other = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const float depth = image.depth[size_t(y) * image.width + x];
      if (std::isinf(depth)) continue;
      const Ray ray = camera.rayThrough(x + 0.5, y + 0.5, image.width, image.height);
      // The label at or just behind the first visible sample.
      int label = 0;
      for (double ahead = 0.0; ahead < 4.0 * bag.info.spacing.x() && label == 0; ahead += 0.5)
        label = labels.getValue(bag.grid->transform().worldToIndexCellCentered(ray.origin + ray.direction * (depth + ahead)));
      const bool isMetal = label == kBagHandleRods || label == kBagBottle || label == kBagEngine || label == kBagScissors;
      (isMetal ? metal : other)++;
      EXPECT_NE(label, kBagClothes);
    }
  EXPECT_GT(metal, 200);
  EXPECT_LT(other, metal / 20) << "metal " << metal << " other " << other;
}

TEST(Raycaster, TheImageDoesNotDependOnTheThreadCount) {
  const Volume& bag = smallBag();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(1.5));
  RenderSettings settings;
  settings.width = 80;
  settings.height = 60;
  settings.jitter = true;
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 60, 10);
  Image one;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = raycaster.render(camera, settings);
  }
  const Image many = raycaster.render(camera, settings);
  EXPECT_EQ(maxDifference(one, many), 0.0f);
}

TEST_P(OnEachTarget, AVisibleBackgroundIsSampledEverywhere) {
  // A transfer function that gives the background (air) some opacity: rays must sample the whole
  // volume's box, blocks or not, and skipping must not apply.
  const Volume& bag = smallBag();
  const test::DenseVolume dense = test::denseCopy(bag);
  Raycaster raycaster(bag);
  const TransferFunction haze({{-1100, 0.3f, 0.6f, 1.0f}, {3000, 1.0f, 0.8f, 0.2f}}, {{-1100, 0.004f}, {3000, 0.05f}});
  raycaster.setTransferFunction(haze);
  RenderSettings settings;
  settings.width = 80;
  settings.height = 60;
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 30, 20, 1.0);
  const Image fast = raycaster.render(camera, settings);
  const test::ImageDifference d = test::compareImages(fast, test::referenceRender(dense, haze, camera, settings));
  EXPECT_LE(d.mean, 0.1 / 255.0);
  EXPECT_LE(d.largest, 2.0 / 255.0);
  int hazy = 0;  // pixels that see only air still get its colour
  for (const Rgba& p : fast.pixels) hazy += p.a > 0.05f;
  EXPECT_GT(hazy, 2000);
  // Pixels outside the box's outline on the image are not traced: from afar (most pixels), from
  // inside the box (corners behind the eye: every pixel traced) and orthographically, the hazy
  // box still ends where the reference's does.
  Camera far = camera, inside = camera, orthographic = camera;
  far.distance *= 4.0;
  inside.distance = 0.1 * (raycaster.worldBounds().max() - raycaster.worldBounds().min()).length();
  ASSERT_TRUE(raycaster.worldBounds().isInside(inside.eye()));
  orthographic.orthographic = true;
  for (const Camera* view : {&far, &inside, &orthographic}) {
    const Image shot = raycaster.render(*view, settings);
    const test::ImageDifference e = test::compareImages(shot, test::referenceRender(dense, haze, *view, settings));
    EXPECT_LE(e.mean, 0.1 / 255.0);
    EXPECT_LE(e.largest, 2.0 / 255.0);
  }
}

TEST_P(OnEachTarget, RaysMarchedInPacketsComposeAsRaysMarchedAlone) {
  // On this target rays are marched a vector at a time. The same kernel on the one-lane
  // baseline ("scalar") marches each ray alone, and so does the march without skipping; both
  // must composite the same bits, whatever the settings the packets read.
  struct Case {
    const char* name;
    void (*set)(RenderSettings&);
  };
  const Case cases[] = {
      {"default", [](RenderSettings&) {}},
      {"jitter", [](RenderSettings& s) { s.jitter = true; }},
      {"fine step", [](RenderSettings& s) { s.step = 0.3; }},
      {"no shading", [](RenderSettings& s) { s.shading.enabled = false; }},
      {"light", [](RenderSettings& s) { s.shading.lightDirection = Vec3d(0.3, -1.0, 0.2); }},
      {"early termination", [](RenderSettings& s) { s.earlyTermination = 0.5f; }},
      {"a layer behind", [](RenderSettings&) {}},
      {"a mug erased, a mug grey", [](RenderSettings& s) {
         static const openvdb::MaskGrid::Ptr erased = labelMask(smallBag(), kBagMugA), grey = labelMask(smallBag(), kBagMugB);
         s.view.mask = erased.get();
         s.grey = grey.get();
       }},
      {"the bottle alone", [](RenderSettings& s) {
         static const openvdb::MaskGrid::Ptr bottle = labelMask(smallBag(), kBagBottle);
         s.view.mask = bottle.get();
         s.view.only = true;
       }},
      {"clothes hidden, not cut away", [](RenderSettings& s) {
         static const openvdb::MaskGrid::Ptr clothes = labelMask(smallBag(), kBagClothes);
         s.view.mask = clothes.get();
         s.view.cutAway = false;
       }},
  };
  for (const Case& c : cases) {
    SmallBagShot shot(2.0, 97, 61, 40, 25, 1.3);  // odd sizes: tiles that do not fill the lanes
    c.set(shot.settings);
    // An opaque layer over the left half of the frame, at the depth of the bag's middle.
    Image layer(97, 61);
    if (std::string(c.name) == "a layer behind") {
      for (int y = 0; y < 61; ++y)
        for (int x = 0; x < 48; ++x) {
          layer.at(x, y) = Rgba{0.2f, 0.5f, 0.9f, 1.0f};
          layer.depth[size_t(y) * 97 + size_t(x)] = float(shot.camera.distance);
        }
      shot.settings.behind = &layer;
    }
    RenderStats packed, alone;
    const Image a = shot.render(packed);
    Image b;
    {
      ForcedTarget oneLane("scalar");
      b = shot.render(alone);
    }
    EXPECT_EQ(maxDifference(a, b), 0.0f) << c.name;
    EXPECT_EQ(a.depth, b.depth) << c.name;
    EXPECT_EQ(packed.samples, alone.samples) << c.name;
    EXPECT_GT(packed.samples, 200u) << c.name;
    shot.settings.skipEmptySpace = false;
    const Image everySample = shot.render(alone);
    EXPECT_EQ(maxDifference(a, everySample), 0.0f) << c.name;
    EXPECT_EQ(a.depth, everySample.depth) << c.name;
  }
}

TEST(Raycaster, EveryTargetGivesTheSameImage) {
  const SmallBagShot shot(2.5, 97, 61, 40, 25, 1.3);
  RenderStats stats;
  const Image best = shot.render(stats);
  for (const std::string& target : simdTargets()) {
    ForcedTarget forced(target);
    EXPECT_EQ(maxDifference(shot.render(stats), best), 0.0f) << target;
  }
}

TEST(Raycaster, SimdTargetsAreNamedAndChecked) {
  const auto targets = simdTargets();
  ASSERT_FALSE(targets.empty());
  EXPECT_EQ(targets.back(), "scalar") << "the portable baseline is always there";
  EXPECT_EQ(simdTarget(), targets.front()) << "the best by default";
  EXPECT_THROW(useSimdTarget("neon"), Error);
  {
    ForcedTarget forced("scalar");
    EXPECT_EQ(simdTarget(), "scalar");
    EXPECT_EQ(simdLanes(), 1);
  }
  EXPECT_EQ(simdTarget(), targets.front());
  if (hasTarget("avx2")) {
    ForcedTarget forced("avx2");
    EXPECT_EQ(simdLanes(), 8);
  }
  if (hasTarget("avx512")) {
    ForcedTarget forced("avx512");
    EXPECT_EQ(simdLanes(), 16);
  }
}

/// A ball seen face-on under the headlight, opaque at its surface: each pixel shows the
/// Blinn-Phong intensity of the sphere's normal there, ambient + diffuse cos + specular cos^s,
/// with cos = sqrt(1 - (r/R)^2) at distance r from the centre of the disc.
TEST(Raycaster, ShadingOfABallIsBlinnPhong) {
  const Coord dims(96, 96, 96);
  const double radius = 40.0;
  const Vec3d center(47.5, 47.5, 47.5);
  DenseSource source{dims, [&](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < 96; ++y)
                           for (int x = 0; x < 96; ++x) out[n++] = float(radius - (Vec3d(x, y, z) - center).length());
                     }};
  const float threshold = -8.0f;
  Volume ball = makeVolume(source, VolumeInfo{}, &threshold);
  Raycaster raycaster(ball);
  raycaster.setTransferFunction(TransferFunction({{-10, 1, 1, 1}, {50, 1, 1, 1}}, {{-0.01f, 0.0f}, {0.0f, 1.0f}}));
  RenderSettings settings;
  settings.width = settings.height = 81;
  settings.step = 0.05;
  Camera camera;
  camera.orthographic = true;
  camera.orthoHeight = 2.0 * radius;  // the disc fills the image
  camera.target = center;
  camera.distance = 200.0;
  const Image image = raycaster.render(camera, settings);
  const Shading& s = settings.shading;
  int compared = 0;
  double worst = 0.0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const double r = std::hypot(x + 0.5 - 40.5, y + 0.5 - 40.5) / 40.5;  // of the radius
      if (r > 0.8) continue;                                              // the rim: normals turn within a step
      const double cosine = std::sqrt(1.0 - r * r);
      const double expected = s.ambient + s.diffuse * cosine + s.specular * std::pow(cosine, double(s.shininess));
      const Rgba& p = image.at(x, y);
      ASSERT_GT(p.a, 0.98f) << x << ", " << y;
      worst = std::max(worst, std::abs(p.r / p.a - expected));
      ++compared;
    }
  EXPECT_GT(compared, 3000);
  EXPECT_LT(worst, 0.01) << "largest difference from the closed form";
}

TEST(Raycaster, TheEngineAppliesNoPreset) {
  Raycaster raycaster(smallBag());
  RenderSettings settings;
  settings.width = 64;
  settings.height = 48;
  const Camera camera = Camera::fitted(raycaster.worldBounds());
  RenderStats stats;
  const Image nothing = raycaster.render(camera, settings, nullptr, &stats);
  for (const Rgba& p : nothing.pixels) ASSERT_EQ(p.a, 0.0f) << "a fresh raycaster shows nothing";
  raycaster.setTransferFunction(baggagePreset(2.0));
  int seen = 0;
  for (const Rgba& p : raycaster.render(camera, settings).pixels) seen += p.a > 0.1f;
  EXPECT_GT(seen, 100);
}

TEST(Raycaster, CancelledFramesStopAndSettingsAreChecked) {
  const Volume& bag = smallBag();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(2.0));
  std::atomic<bool> cancel{true};
  RenderStats stats;
  RenderSettings settings;
  raycaster.render(Camera::fitted(raycaster.worldBounds()), settings, &cancel, &stats);
  EXPECT_TRUE(stats.cancelled);
  EXPECT_EQ(stats.samples, 0u);
  settings.resolutionScale = 0.25;
  EXPECT_EQ(raycaster.render(Camera::fitted(raycaster.worldBounds()), settings).width, 160);
  settings.width = 0;
  EXPECT_THROW(validateRenderSettings(settings), Error);
  settings.width = 100000;
  EXPECT_THROW(validateRenderSettings(settings), Error);
  EXPECT_THROW(baggagePreset(5.5), Error);
  EXPECT_THROW(TransferFunction::fromJson("{\"colors\": [1,2", "tf.json"), Error);
  EXPECT_THROW(Camera::fromJson("{}", "cam.json"), Error);
}

TEST(Camera, ProjectIsTheInverseOfRayThrough) {
  for (bool orthographic : {false, true}) {
    Camera c = Camera::fitted(openvdb::BBoxd(Vec3d(0), Vec3d(10, 20, 30)), 40, 15, 2);
    c.orthographic = orthographic;
    const Ray ray = c.rayThrough(123.25, 45.5, 320, 200);
    const openvdb::Vec2d back = c.project(ray.origin + ray.direction * 17.0, 320, 200);
    EXPECT_NEAR(back.x(), 123.25, 1e-9);
    EXPECT_NEAR(back.y(), 45.5, 1e-9);
  }
}

TEST(Camera, JsonThatIsNoCameraIsRefusedInOneLine) {
  // Found by the fuzz label: a zero quaternion reached OpenVDB's normalisation, whose exception
  // ended the process.
  const auto error = [](const std::string& json) { return test::errorOf([&] { Camera::fromJson(json, "cam.json"); }); };
  EXPECT_NE(error(R"({"target": [1, 2, 3], "distance": 500, "orientation": [0, 0, 0, 0, 0]})").find("cam.json: camera orientation is not a rotation"),
            std::string::npos);
  EXPECT_NE(error(R"({"target": [1e300, 2, 3], "distance": 500, "orientation": [0, 0, 0, 1]})").find("must be finite"), std::string::npos);
  EXPECT_NE(error(R"({"target": [1, 2, 3], "distance": 500, "orientation": [0, 0, 0, 1], "ortho_height": 0})").find("ortho_height"),
            std::string::npos);
}

TEST(Camera, JsonRoundTrip) {
  Camera c = Camera::fitted(openvdb::BBoxd(Vec3d(0), Vec3d(10, 20, 30)), 40, 15, 2);
  c.orthographic = true;
  const Camera back = Camera::fromJson(c.toJson(), "cam");
  EXPECT_TRUE(back.eye().eq(c.eye(), 1e-9));
  EXPECT_TRUE(back.forward().eq(c.forward(), 1e-9));
  EXPECT_TRUE(back.orthographic);
}

TEST(Camera, ATurntableTurnsAboutTheVerticalKeepingTheElevation) {
  const openvdb::BBoxd box(Vec3d(0), Vec3d(10, 20, 30));
  const Camera start = Camera::fitted(box, 30, 20);
  EXPECT_EQ(start.vertical(), Vec3d(0, 1, 0));
  EXPECT_EQ(Camera::fitted(box, 30, 200).vertical(), Vec3d(0, -1, 0)) << "upside down: the vertical points down";
  // Turned by 180 degrees about y through the centre: the view from azimuth 210 at the same elevation.
  const Camera turned = start.turnedAbout(box.getCenter(), start.vertical(), 180.0), expected = Camera::fitted(box, 210, 20);
  EXPECT_TRUE(turned.eye().eq(expected.eye(), 1e-9)) << turned.eye() << " " << expected.eye();
  EXPECT_TRUE(turned.forward().eq(expected.forward(), 1e-9));
  EXPECT_TRUE(turned.up().eq(expected.up(), 1e-9));
  // A full turn comes back; a pan turns with the camera (rigidly, about any centre).
  Camera panned = start;
  panned.pan = openvdb::Vec2d(3, -2);
  const Vec3d centre(1, 2, 3);
  const Camera quarter = panned.turnedAbout(centre, Vec3d(0, 1, 0), 90.0);
  EXPECT_NEAR((quarter.eye() - centre).length(), (panned.eye() - centre).length(), 1e-9);
  EXPECT_NEAR(quarter.eye().y(), panned.eye().y(), 1e-9);
  EXPECT_NEAR((quarter.eye() - centre).dot(panned.eye() - centre), std::pow(panned.eye().y() - centre.y(), 2), 1e-6);
  EXPECT_TRUE(panned.turnedAbout(centre, Vec3d(0, 1, 0), 360.0).eye().eq(panned.eye(), 1e-9));
}

TEST(Camera, PatientViewsStandThePatientAsSlicerDoes) {
  const openvdb::BBoxd box(Vec3d(-100, -120, 600), Vec3d(100, 80, 800));
  // Where the eye stands and which way is up, in LPS (x to the patient's left, y to the back,
  // z to the head): written out from the views' definitions, not from the code's table.
  struct Expected {
    const char* view;
    Vec3d eyeSide, up;
  };
  for (const Expected& e : {Expected{"anterior", {0, -1, 0}, {0, 0, 1}}, Expected{"posterior", {0, 1, 0}, {0, 0, 1}},
                            Expected{"left", {1, 0, 0}, {0, 0, 1}}, Expected{"right", {-1, 0, 0}, {0, 0, 1}},
                            Expected{"superior", {0, 0, 1}, {0, -1, 0}}, Expected{"inferior", {0, 0, -1}, {0, -1, 0}}}) {
    const Camera lps = Camera::patientView(box, "LPS", e.view);
    EXPECT_TRUE((lps.eye() - box.getCenter()).unitSafe().eq(e.eyeSide, 1e-9)) << e.view << " " << lps.eye();
    EXPECT_TRUE(lps.up().eq(e.up, 1e-9)) << e.view << " " << lps.up();
    EXPECT_NEAR(lps.right().dot(lps.forward().cross(lps.up())), 1.0, 1e-9) << "a rotation, not a mirror";
    // In RAS the patient's left and back are -x and -y: the same view, mirrored in x and y.
    const Camera ras = Camera::patientView(box, "RAS", e.view);
    const Vec3d flip(-1, -1, 1);
    EXPECT_TRUE((ras.eye() - box.getCenter()).unitSafe().eq(e.eyeSide * flip, 1e-9)) << e.view;
    EXPECT_TRUE(ras.up().eq(e.up * flip, 1e-9)) << e.view;
    EXPECT_NEAR((lps.eye() - box.getCenter()).length(), (Camera::fitted(box).eye() - box.getCenter()).length(), 1e-9)
        << "framed as fitted() frames the box";
  }
  // Patient scans open anterior; turned 90 degrees about the view's vertical, the eye reaches the
  // patient's left. Other volumes open as before, 30 round and 20 up.
  EXPECT_TRUE(Camera::opening(box, "LPS").eye().eq(Camera::patientView(box, "LPS", "anterior").eye(), 1e-9));
  EXPECT_TRUE(Camera::opening(box, "LPS", "", 90.0).eye().eq(Camera::patientView(box, "LPS", "left").eye(), 1e-6));
  EXPECT_TRUE(Camera::opening(box, "LPS", "anterior", 0.0, 30.0).eye().z() > box.getCenter().z()) << "elevation looks down";
  EXPECT_TRUE(Camera::opening(box, "none").eye().eq(Camera::fitted(box, 30, 20).eye(), 1e-12));
  EXPECT_NE(test::errorOf([&] { Camera::patientView(box, "LPS", "front"); }).find("--view front: use anterior, posterior"),
            std::string::npos);
  EXPECT_NE(test::errorOf([&] { Camera::opening(box, "none", "anterior"); }).find("states no patient frame"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
