// Picking and growing selections on the labelled bag (IoU against ground truth), object facts,
// the eraser's two views, brushes, best viewpoint, undo and redo.
#include "RenderTestUtil.h"
#include "TestUtil.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Editing.h>
#include <voxlens/sparse/Selection.h>

#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/Morphology.h>

#include <chrono>
#include <cstdio>
#include <mutex>
#include <set>
#include <tuple>
#include <map>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec2d;
using openvdb::Vec3d;

const Volume& bag256() {
  static const Volume bag = synthBaggage(256);
  return bag;
}

/// At 512^3 (1.25 mm voxels) the bottle's wall is two voxels and the shuriken four thick: at
/// 256^3 they are thinner than the partial-volume blur, and no local rule can follow them.
const Volume& bag512() {
  static const Volume bag = synthBaggage(512);
  return bag;
}

/// Which voxels of a mask are on in a labelled volume's label set.
openvdb::MaskGrid::Ptr labelsMask(const Volume& volume, const std::vector<int>& labels) {
  auto mask = openvdb::MaskGrid::create();
  for (int label : labels) mask->topologyUnion(*labelMask(volume, label));
  return mask;
}

std::uint64_t overlap(const openvdb::MaskGrid& a, const openvdb::MaskGrid& b) {
  auto both = a.deepCopy();
  both->topologyIntersection(b);
  return both->activeVoxelCount();
}

/// How a user would get an object on screen: a preset, objects already erased, and the view
/// (of six around the bag) and pixel where the object shows most clearly.
struct Shot {
  int label;
  double preset;
  std::vector<int> erased;
  int erosionSteps = 1;  ///< 0: the user keeps an object whole where it narrows (folded clothes)
};

struct Framing {
  Camera camera;
  Vec2d pixel;
};

constexpr int kShotSize = 256;

/// The view and pixel where the object gives the most of the pixels' opacity, over their 3x3
/// neighbourhood (the pixel itself alone when the object shows only through a narrow gap).
Framing frame(const Raycaster& raycaster, const openvdb::MaskGrid& object, const RenderSettings& settings) {
  Framing best;
  double bestShare = -1.0;
  for (const auto& [az, el] : std::vector<std::pair<double, double>>{{0, 0}, {90, 0}, {180, 0}, {270, 0}, {0, 89}, {0, -89}}) {
    const Camera camera = Camera::fitted(raycaster.worldBounds(), az, el);
    const std::vector<float> share = raycaster.maskShare(camera, settings, object);
    for (int y = 1; y + 1 < settings.height; ++y)
      for (int x = 1; x + 1 < settings.width; ++x) {
        float low = 1.0f;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) low = std::min(low, share[size_t(y + dy) * settings.width + size_t(x + dx)]);
        const double score = low + 1e-3 * share[size_t(y) * settings.width + size_t(x)];
        if (score > bestShare) {
          bestShare = score;
          best = Framing{camera, Vec2d(x + 0.5, y + 0.5)};
        }
      }
  }
  return best;
}

/// The ground truth of a pick: the face-connected part, through `seed`'s neighbourhood, of the
/// object's voxels that the transfer function shows (four wheels are four objects; the
/// scissors' plastic rings are not seen when only metal is).
openvdb::MaskGrid::Ptr truthAt(const Volume& volume, int label, const ValueIntervals& visible, const Coord& seed) {
  auto shown = labelMask(volume, label);
  auto values = volume.grid->getConstAccessor();
  auto kept = openvdb::MaskGrid::create();
  for (auto v = shown->cbeginValueOn(); v; ++v)
    if (visible.contains(values.getValue(v.getCoord()))) kept->tree().setValueOn(v.getCoord());
  std::vector<openvdb::BoolGrid::Ptr> parts;
  openvdb::tools::extractActiveVoxelSegmentMasks(*kept, parts);
  openvdb::MaskGrid::Ptr best = openvdb::MaskGrid::create();
  double bestDistance = std::numeric_limits<double>::infinity();
  for (const auto& part : parts)
    for (auto v = part->cbeginValueOn(); v; ++v) {
      const double d = (v.getCoord().asVec3d() - seed.asVec3d()).lengthSqr();
      if (d < bestDistance) {
        bestDistance = d;
        best = openvdb::MaskGrid::create();
        best->topologyUnion(*part);
      }
    }
  return best;
}

TEST(Selection, PickingEachObjectSelectsItAndNothingElse) {
  const Volume& bag = bag512();
  RenderSettings settings;
  settings.width = settings.height = kShotSize;
  const std::vector<int> outside{kBagShell, kBagFrame, kBagWheels, kBagHandleRods};
  std::vector<int> unpacked = outside;
  unpacked.push_back(kBagClothes);
  std::vector<int> noBottle = unpacked;
  noBottle.push_back(kBagBottle);
  const std::vector<Shot> shots{
      {kBagShell, 1, {}},           {kBagFrame, 2, {kBagShell}},   {kBagWheels, 1, {}},
      {kBagHandleRods, 3, {}},      {kBagClothes, 1, outside, 0},     {kBagMugA, 3, {}},
      {kBagMugB, 3, {}},            {kBagMugC, 3, {}},             {kBagShuriken, 3, {}},
      {kBagBottle, 1, unpacked},    {kBagLiquid, 1, noBottle},     {kBagEngine, 3, {}},
      {kBagScissors, 3, {}},
  };
  Raycaster raycaster(bag);
  for (const Shot& shot : shots) {
    raycaster.setTransferFunction(baggagePreset(shot.preset));
    // Erased as a user erases a selection: with the object's partial-volume rim.
    auto erased = labelsMask(bag, shot.erased);
    openvdb::tools::dilateActiveValues(erased->tree(), 2, openvdb::tools::NN_FACE);
    RenderSettings s = settings;
    s.view = VoxelView{erased.get(), false};
    const Framing framing = frame(raycaster, *labelMask(bag, shot.label), s);
    std::optional<PickHit> hit;
    GrowOptions options = GrowOptions::forValueRange(bag.info.valueMin, bag.info.valueMax);
    options.erosionSteps = shot.erosionSteps;
    auto selection = selectAt(raycaster, framing.camera, s, framing.pixel.x(), framing.pixel.y(), options, &hit);
    ASSERT_TRUE(hit) << bag.labelNames.at(shot.label);
    auto truth = truthAt(bag, shot.label, raycaster.transferFunction().visibleValues(), hit->shown.front());
    truth->tree().topologyDifference(erased->tree());
    const double iou = test::intersectionOverUnion(*selection, *truth);
    std::printf("%-14s preset %.0f  first hit label %2d value %7.1f  voxels %8llu truth %8llu  IoU %.3f\n",
                bag.labelNames.at(shot.label).c_str(), shot.preset, bag.labels->tree().getValue(hit->voxel), hit->value,
                (unsigned long long)selection->activeVoxelCount(), (unsigned long long)truth->activeVoxelCount(), iou);
    EXPECT_GE(iou, 0.9) << bag.labelNames.at(shot.label);
    // No leak into what touches it: the mugs and the shuriken, the bottle and its liquid.
    for (const auto& [object, touching] : std::vector<std::pair<int, int>>{
             {kBagShuriken, kBagMugA}, {kBagShuriken, kBagMugB}, {kBagMugA, kBagShuriken}, {kBagMugB, kBagShuriken},
             {kBagBottle, kBagLiquid}, {kBagLiquid, kBagBottle}})
      if (object == shot.label) {
        EXPECT_LE(overlap(*selection, *labelMask(bag, touching)), selection->activeVoxelCount() / 100)
            << bag.labelNames.at(object) << " leaks into " << bag.labelNames.at(touching);
      }
  }
}

TEST(Eraser, TheTwoViewsShareEverySampleWithoutOverlap) {
  const Volume& bag = bag256();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(1));
  auto erased = labelMask(bag, kBagShell);
  erased->topologyUnion(*labelMask(bag, kBagMugA));
  RenderSettings settings;
  settings.width = 96;
  settings.height = 64;
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 25, 15);
  std::vector<Vec2d> pixels;
  for (int y = 0; y < settings.height; y += 3)
    for (int x = 0; x < settings.width; x += 3) pixels.emplace_back(x + 0.5, y + 0.5);
  // A sample in a cell with corners on both sides of the cut interpolates the background for
  // the corners its view hides, so its opacity depends on the view: only the other samples are
  // the same in every view.
  const auto erasedVoxels = erased->getConstAccessor();
  const auto straddles = [&](const Vec3d& world) {
    const Coord cell = Coord::floor(bag.grid->worldToIndex(world));
    int on = 0;
    for (int c = 0; c < 8; ++c) on += erasedVoxels.isValueOn(cell.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
    return on > 0 && on < 8;
  };
  // Every visible sample of every ray, passed through so that nothing ends a ray.
  auto samplesOf = [&](const VoxelView& view, std::size_t& straddling) {
    RenderSettings s = settings;
    s.view = view;
    std::vector<std::set<long>> samples(pixels.size());
    std::mutex lock;
    raycaster.traceRays(camera, s, pixels, [&](std::size_t ray, const RaySample& sample, const Coord&) {
      std::lock_guard<std::mutex> guard(lock);
      if (straddles(sample.world)) ++straddling;
      else samples[ray].insert(std::lround(sample.depth * 1000.0));
      return SampleUse::Pass;
    });
    return samples;
  };
  std::size_t straddling = 0, straddlingInViews = 0;
  const auto all = samplesOf(VoxelView{}, straddling);
  const auto main = samplesOf(VoxelView{erased.get(), false}, straddlingInViews);
  const auto second = samplesOf(VoxelView{erased.get(), true}, straddlingInViews);
  std::size_t total = 0, inSecond = 0;
  for (size_t ray = 0; ray < pixels.size(); ++ray) {
    std::set<long> together = main[ray];
    for (long d : second[ray]) EXPECT_TRUE(together.insert(d).second) << "a sample shown in both views";
    EXPECT_EQ(together, all[ray]) << "ray " << ray;
    total += all[ray].size();
    inSecond += second[ray].size();
  }
  EXPECT_GT(inSecond, total / 20);  // the shell and mug are a fair share of what rays meet
  EXPECT_LT(inSecond, total);
  EXPECT_LT(straddling, total);  // most samples are compared (the shell is thin: many straddle)
}

TEST(Eraser, ErasingLooksLikeCuttingTheVoxelsAway) {
  // The eraser's main view equals a render of the scan with the erased voxels set to the
  // background: no faint outline of the erased mug stays where it stood.
  const Volume& bag = bag256();
  Raycaster raycaster(bag);
  RenderSettings settings;
  settings.width = 640;
  settings.height = 360;
  raycaster.setTransferFunction(baggagePreset(2));  // the viewer's opening preset and view
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 30, 20, 1.0);
  const std::vector<float> share = raycaster.maskShare(camera, settings, *labelMask(bag, kBagMugB));
  const size_t best = size_t(std::max_element(share.begin(), share.end()) - share.begin());
  ASSERT_GT(share[best], 0.9f);
  const auto erased = selectAt(raycaster, camera, settings, double(best % 640) + 0.5, double(best / 640) + 0.5,
                               GrowOptions::forValueRange(bag.info.valueMin, bag.info.valueMax));
  ASSERT_GT(erased->activeVoxelCount(), 1000u);

  Volume cut = bag;
  cut.grid = bag.grid->deepCopy();
  auto voxels = cut.grid->getAccessor();
  for (auto v = erased->cbeginValueOn(); v; ++v) voxels.setValueOff(v.getCoord(), bag.grid->background());
  Raycaster cutRaycaster(cut);
  cutRaycaster.setTransferFunction(raycaster.transferFunction());
  const Image reference = cutRaycaster.render(camera, settings);
  const Image before = raycaster.render(camera, settings);
  RenderSettings erasing = settings;
  erasing.view = VoxelView{erased.get(), false};
  const Image after = raycaster.render(camera, erasing);

  const auto difference = [](const Rgba& a, const Rgba& b) {
    return std::max({std::abs(a.r - b.r), std::abs(a.g - b.g), std::abs(a.b - b.b), std::abs(a.a - b.a)});
  };
  int changed = 0, differing = 0;
  for (size_t i = 0; i < reference.pixels.size(); ++i) {
    changed += difference(before.pixels[i], reference.pixels[i]) > 2.0f / 255.0f;
    differing += difference(after.pixels[i], reference.pixels[i]) > 2.0f / 255.0f;
  }
  EXPECT_GT(changed, 300) << "the mug's footprint";
  // Where the mug touches the clothes and the shuriken, the views' rule (a sample goes with
  // its nearest voxel) and the cut scan's interpolation differ by a few pixels.
  EXPECT_LT(differing, changed / 100) << differing << " of " << changed << " pixels differ";
}

TEST(Eraser, SkippingStaysExactWhenABandPassTransferFunctionMeetsCutVoxels) {
  // Clothes erased round the mugs under a transfer function that shows only a band of low
  // densities: where a mug's voxels meet cut ones, the samples between the mug's value and
  // the background cross the band. Skipping must not miss them.
  const Volume& bag = bag256();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(TransferFunction({{-1000, 1, 0.5, 0}, {2000, 1, 0.5, 0}},
                                                 {{-700, 0}, {-600, 0.4}, {-400, 0.4}, {-300, 0}}));
  const auto clothes = labelMask(bag, kBagClothes);
  RenderSettings settings;
  settings.width = 160;
  settings.height = 100;
  settings.view = VoxelView{clothes.get(), false};
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 30, 20, 1.3);
  const Image skipped = raycaster.render(camera, settings);
  settings.skipEmptySpace = false;
  const Image marched = raycaster.render(camera, settings);
  EXPECT_LE(test::maxDifference(skipped, marched), 1.0f / 255.0f);
}

/// A stroke of dabs over the metal bottle's footprint in the front view.
BrushStroke strokeOverBottle(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                             const Volume& bag) {
  const auto bottle = labelMask(bag, kBagBottle);
  const std::vector<float> share = raycaster.maskShare(camera, settings, *bottle);
  Vec2d lo(1e9), hi(-1e9);
  for (int y = 0; y < settings.height; ++y)
    for (int x = 0; x < settings.width; ++x)
      if (share[size_t(y) * settings.width + size_t(x)] > 0.0f) {
        lo = Vec2d(std::min(lo.x(), double(x)), std::min(lo.y(), double(y)));
        hi = Vec2d(std::max(hi.x(), double(x)), std::max(hi.y(), double(y)));
      }
  BrushStroke stroke;
  stroke.radius = 6.0;
  for (double y = lo.y(); y <= hi.y() + 6.0; y += 4.0)
    for (double x = lo.x(); x <= hi.x() + 6.0; x += 4.0) stroke.dabs.emplace_back(x, y);
  return stroke;
}

/// The front view of the bag with every density shown and the shell already erased, so the
/// clothes are in front of the bottle.
struct BrushScene {
  const Volume& bag = bag256();
  Raycaster raycaster{bag};
  RenderSettings settings;
  Camera camera;
  openvdb::MaskGrid::Ptr shell = labelMask(bag, kBagShell);
  BrushScene() {
    raycaster.setTransferFunction(baggagePreset(1));
    settings.width = settings.height = 160;
    camera = Camera::fitted(raycaster.worldBounds());
  }
};

TEST(Selection, SelectedVoxelsTurnGreyAndNothingElseChanges) {
  const Volume& bag = bag256();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(2));
  const auto mug = labelMask(bag, kBagMugA);
  const auto shell = labelMask(bag, kBagShell);
  RenderSettings settings;
  settings.width = 160;
  settings.height = 100;
  settings.view = VoxelView{shell.get(), false};  // the shell erased, so that the mug shows plainly
  const Camera camera = Camera::fitted(raycaster.worldBounds(), 20, 25, 1.3);
  const Image plain = raycaster.render(camera, settings);
  RenderSettings withGrey = settings;
  withGrey.grey = mug.get();
  const Image grey = raycaster.render(camera, withGrey);
  const std::vector<float> share = raycaster.maskShare(camera, settings, *mug);
  auto chroma = [](const Rgba& p) { return std::max({p.r, p.g, p.b}) - std::min({p.r, p.g, p.b}); };
  int mugPixels = 0;
  for (size_t n = 0; n < plain.pixels.size(); ++n) {
    const Rgba &p = plain.pixels[n], &q = grey.pixels[n];
    EXPECT_NEAR(p.a, q.a, 1e-6f) << "opacity must not change, pixel " << n;
    if (share[n] == 0.0f) {
      EXPECT_EQ(std::make_tuple(p.r, p.g, p.b), std::make_tuple(q.r, q.g, q.b)) << "pixel " << n << " shows no mug";
    } else if (share[n] > 0.95f && p.a > 0.5f) {
      ++mugPixels;
      EXPECT_GT(chroma(p), 0.15f * p.a) << "the mug is green in the plain view, pixel " << n;
      EXPECT_LT(chroma(q), 0.05f * q.a) << "and grey with the selection, pixel " << n;
    }
  }
  EXPECT_GT(mugPixels, 100);
}

TEST(Brush, RangeBrushStopsAtTheBottleAndRestorePutsBackExactlyWhatItTook) {
  BrushScene scene;
  const auto& [bag, raycaster, settings, camera, shell] = scene;
  BrushStroke stroke = strokeOverBottle(raycaster, camera, settings, bag);
  stroke.mode = BrushMode::Range;
  stroke.lo = -400.0f;  // clothes (-210..-130) and the liquid (60) are in range; the bottle
  stroke.hi = 100.0f;   // and the erased shell (150) are not
  std::vector<double> dabMs;
  const auto removed = brushStroke(raycaster, camera, settings, *shell, stroke, &dabMs);
  EXPECT_EQ(dabMs.size(), stroke.dabs.size());
  EXPECT_GT(overlap(*removed, *labelMask(bag, kBagClothes)), 1000u);
  EXPECT_EQ(overlap(*removed, *labelMask(bag, kBagLiquid)), 0u) << "the bottle shields its liquid";
  EXPECT_EQ(overlap(*removed, *labelMask(bag, kBagBottle)), 0u);
  auto values = bag.grid->getConstAccessor();
  for (auto v = removed->cbeginValueOn(); v; ++v) {
    EXPECT_GE(values.getValue(v.getCoord()), stroke.lo);
    EXPECT_LE(values.getValue(v.getCoord()), stroke.hi);
  }

  // Restore, with the same range and dabs, sees only removed voxels and brings back every one in
  // range under its dabs: all the stroke took, and the erased shell's in-range edge voxels.
  auto nowRemoved = shell->deepCopy();
  nowRemoved->topologyUnion(*removed);
  BrushStroke restore = stroke;
  restore.mode = BrushMode::Restore;
  const auto restored = brushStroke(raycaster, camera, settings, *nowRemoved, restore);
  EXPECT_EQ(overlap(*restored, *removed), removed->activeVoxelCount());
  auto extra = restored->deepCopy();
  extra->topologyDifference(*removed);
  EXPECT_EQ(overlap(*extra, *shell), extra->activeVoxelCount());
  for (auto v = extra->cbeginValueOn(); v; ++v) {
    EXPECT_GE(values.getValue(v.getCoord()), stroke.lo);
    EXPECT_LE(values.getValue(v.getCoord()), stroke.hi);
  }
}

TEST(Brush, MagicBrushTakesTheDensityOfWhatItFirstMeets) {
  BrushScene scene;
  const auto& [bag, raycaster, settings, camera, shell] = scene;
  BrushStroke stroke = strokeOverBottle(raycaster, camera, settings, bag);
  stroke.mode = BrushMode::Magic;
  const auto removed = brushStroke(raycaster, camera, settings, *shell, stroke);
  EXPECT_GT(overlap(*removed, *labelMask(bag, kBagClothes)), 1000u);
  EXPECT_EQ(overlap(*removed, *labelMask(bag, kBagBottle)), 0u);
  EXPECT_EQ(overlap(*removed, *labelMask(bag, kBagLiquid)), 0u);
}

TEST(Brush, BadStrokesAreRefused) {
  EXPECT_THROW(BrushStroke::fromJson(R"({"mode": "range", "dabs": [[1, 2]]})", "s.json"), Error);  // no range
  EXPECT_THROW(BrushStroke::fromJson(R"({"mode": "smudge", "range": [0, 1], "dabs": [[1, 2]]})", "s.json"), Error);
  EXPECT_THROW(BrushStroke::fromJson(R"({"mode": "range", "range": [5, 1], "dabs": [[1, 2]]})", "s.json"), Error);
  EXPECT_THROW(BrushStroke::fromJson(R"({"mode": "magic", "radius": -3, "dabs": [[1, 2]]})", "s.json"), Error);
  EXPECT_THROW(BrushStroke::fromJson(R"({"mode": "magic", "dabs": []})", "s.json"), Error);
  EXPECT_THROW(BrushStroke::fromJson("{not json", "s.json"), Error);
  const BrushStroke ok = BrushStroke::fromJson(R"({"mode": "restore", "range": [-5, 7], "radius": 9, "dabs": [[1, 2], [3, 4]]})", "s.json");
  EXPECT_EQ(ok.mode, BrushMode::Restore);
  EXPECT_EQ(ok.dabs.size(), 2u);
  EXPECT_EQ(ok.radius, 9.0);
}

TEST(Brush, DabsCloseTogetherMergeAndOverlongStrokesAreRefused) {
  BrushStroke stroke;
  stroke.radius = 20.0;
  for (int x = 0; x <= 20; ++x) stroke.dabs.emplace_back(100.0 + x, 50.0);
  const BrushStroke merged = stroke.coalesced();
  EXPECT_EQ(merged.dabs, (std::vector<Vec2d>{{100, 50}, {105, 50}, {110, 50}, {115, 50}, {120, 50}}));
  for (const Vec2d& dab : stroke.dabs) {
    double nearest = 1e9;
    for (const Vec2d& kept : merged.dabs) nearest = std::min(nearest, (dab - kept).length());
    EXPECT_LT(nearest, 0.25 * stroke.radius) << "every dab lies within a quarter radius of one kept";
  }
  // 40,000 dabs a half radius apart stay 40,000: refused at once, in one line, before any ray.
  const Volume& bag = bag256();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(1));
  RenderSettings settings;
  settings.width = settings.height = 200;
  BrushStroke huge;
  huge.radius = 20.0;
  for (int y = 0; y < 200; ++y)  // 10 px apart, along a serpentine path
    for (int x = 0; x < 200; ++x) huge.dabs.emplace_back(10.0 * (y % 2 ? 199 - x : x), 10.0 * y);
  const std::string error = test::errorOf([&] {
    brushStroke(raycaster, Camera::fitted(raycaster.worldBounds()), settings, *openvdb::MaskGrid::create(), huge);
  });
  EXPECT_NE(error.find("a brush stroke of 40000 dabs (40000 given"), std::string::npos) << error;
  EXPECT_NE(error.find("over the limit of 2000; split it into shorter strokes"), std::string::npos) << error;
}

TEST(BestViewpoint, FindsTheSideThatShowsAHiddenObject) {
  // The shuriken hides between three mugs: from the front and the back only slivers show.
  const Volume& bag = bag256();
  Raycaster raycaster(bag);
  raycaster.setTransferFunction(baggagePreset(3));
  const auto shuriken = labelMask(bag, kBagShuriken);
  RenderSettings settings;
  const Camera front = Camera::fitted(raycaster.worldBounds());
  const int resolution = 48;
  const std::vector<Viewpoint> ranked = rankViewpoints(raycaster, *shuriken, front, settings, 26, resolution);
  ASSERT_EQ(ranked.size(), 27u);
  for (size_t i = 1; i < ranked.size(); ++i) EXPECT_GE(ranked[i - 1].visiblePixels, ranked[i].visiblePixels);
  const auto current = std::find_if(ranked.begin(), ranked.end(), [&](const Viewpoint& v) {
    return (v.direction + front.forward()).length() < 1e-9;
  });
  ASSERT_NE(current, ranked.end());
  EXPECT_GT(ranked.front().visiblePixels, current->visiblePixels + current->visiblePixels / 2);
  // The count is what a first-hit probe of each pixel sees, checked pixel by pixel.
  RenderSettings small = settings;
  small.width = small.height = resolution;
  std::uint64_t seen = 0;
  auto inShuriken = shuriken->getConstAccessor();
  for (int y = 0; y < resolution; ++y)
    for (int x = 0; x < resolution; ++x) {
      const auto hit = pick(raycaster, ranked.front().camera, small, x + 0.5, y + 0.5);
      if (hit && inShuriken.isValueOn(hit->voxel)) ++seen;
    }
  EXPECT_EQ(seen, ranked.front().visiblePixels);
  // One report per direction, the current one included; what progress throws ends the ranking.
  int reports = 0;
  rankViewpoints(raycaster, *shuriken, front, settings, 6, 8, [&](double f) { EXPECT_DOUBLE_EQ(f, ++reports / 7.0); });
  EXPECT_EQ(reports, 7);
  EXPECT_EQ(test::errorOf([&] { rankViewpoints(raycaster, *shuriken, front, settings, 6, 8, [](double) { throw Error("stop"); }); }),
            "stop");
  EXPECT_NE(test::errorOf([&] { rankViewpoints(raycaster, *shuriken, front, settings, 5000, 8); }).find("at most 4096"),
            std::string::npos);
}

}  // namespace
}  // namespace voxlens
