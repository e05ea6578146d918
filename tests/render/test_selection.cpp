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
#include <map>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec2d;
using openvdb::Vec3d;

/// At 512^3 (1.25 mm voxels) the bottle's wall is two voxels and the shuriken four thick: at
/// 256^3 they are thinner than the partial-volume blur, and no local rule can follow them.
const Volume& bag512() {
  static const Volume bag = synthBaggage(512);
  return bag;
}

/// Which voxels of a mask are on in a labelled volume's label set.
openvdb::MaskGrid::Ptr labelsMask(const Volume& volume, const std::vector<int>& labels) {
  auto mask = openvdb::MaskGrid::create();
  for (int label : labels) mask->topologyUnion(*test::labelMask(volume, label));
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
  auto shown = test::labelMask(volume, label);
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
    const Framing framing = frame(raycaster, *test::labelMask(bag, shot.label), s);
    std::optional<PickHit> hit;
    GrowOptions options = GrowOptions::forValueRange(bag.info.valueMin, bag.info.valueMax);
    options.erosionSteps = shot.erosionSteps;
    const auto start = std::chrono::steady_clock::now();
    auto selection = selectAt(raycaster, framing.camera, s, framing.pixel.x(), framing.pixel.y(), options, &hit);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(hit) << bag.labelNames.at(shot.label);
    auto truth = truthAt(bag, shot.label, raycaster.transferFunction().visibleValues(), hit->voxel);
    truth->tree().topologyDifference(erased->tree());
    const double iou = test::intersectionOverUnion(*selection, *truth);
    std::printf("%-14s preset %.0f  hit label %2d value %7.1f  voxels %8llu truth %8llu  IoU %.3f  %.1f ms\n",
                bag.labelNames.at(shot.label).c_str(), shot.preset, bag.labels->tree().getValue(hit->voxel), hit->value,
                (unsigned long long)selection->activeVoxelCount(), (unsigned long long)truth->activeVoxelCount(), iou, ms);
    EXPECT_GE(iou, 0.9) << bag.labelNames.at(shot.label);
  }
}

}  // namespace
}  // namespace voxlens
