// Selections: the block flood fill and the growth rules against brute-force breadth-first
// references, the facts of an analytic sphere, values under a mask, undo and redo.
#include "TestUtil.h"

#include <voxlens/sparse/Selection.h>

#include <tbb/global_control.h>

#include <array>
#include <cmath>
#include <queue>
#include <set>
#include <random>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;

const std::array<Coord, 6> kSteps{Coord(1, 0, 0), Coord(-1, 0, 0), Coord(0, 1, 0),
                                      Coord(0, -1, 0), Coord(0, 0, 1), Coord(0, 0, -1)};

/// A dense box of values over [origin, origin + dims), x fastest, with a grid built from it.
struct DenseBox {
  Coord origin, dims;
  std::vector<float> values;
  bool inside(const Coord& c) const {
    for (int a = 0; a < 3; ++a)
      if (c[a] < origin[a] || c[a] >= origin[a] + dims[a]) return false;
    return true;
  }
  size_t index(const Coord& c) const {
    const Coord l = c - origin;
    return size_t(l.x()) + size_t(dims.x()) * (size_t(l.y()) + size_t(dims.y()) * size_t(l.z()));
  }
  float at(const Coord& c) const { return inside(c) ? values[index(c)] : 0.0f; }
  /// Every voxel stored, active where the value is above `threshold`.
  openvdb::FloatGrid::Ptr grid(float threshold) const {
    auto grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) {
          const Coord c = origin.offsetBy(i, j, k);
          acc.setValue(c, at(c));
          acc.setActiveState(c, at(c) > threshold);
        }
    return grid;
  }
};

/// Random blobs of smoothly varying values over a box that straddles block boundaries (and the
/// origin, so negative coordinates are covered), deterministic.
DenseBox randomBlobs(unsigned seed) {
  DenseBox box{Coord(-13, -5, -21), Coord(41, 29, 37), {}};
  box.values.assign(size_t(box.dims.x()) * box.dims.y() * box.dims.z(), 0.0f);
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  struct Blob {
    Vec3d centre;
    double radius;
    float value;
  };
  std::vector<Blob> blobs;
  for (int n = 0; n < 24; ++n)
    blobs.push_back({Vec3d(box.origin.x() + unit(random) * box.dims.x(), box.origin.y() + unit(random) * box.dims.y(),
                           box.origin.z() + unit(random) * box.dims.z()),
                     2.0 + 6.0 * unit(random), float(100.0 + 300.0 * unit(random))});
  for (int k = 0; k < box.dims.z(); ++k)
    for (int j = 0; j < box.dims.y(); ++j)
      for (int i = 0; i < box.dims.x(); ++i) {
        const Coord c = box.origin.offsetBy(i, j, k);
        float value = 0.0f;
        for (const Blob& b : blobs)
          if ((c.asVec3d() - b.centre).length() < b.radius) value = std::max(value, b.value + float((i * 7 + j * 3 + k) % 11));
        box.values[box.index(c)] = value;
      }
  return box;
}

/// Breadth-first reference of the growth rules without erosion or rim: active (value > 50),
/// visible, within the tolerance of the seed's value, face steps under the gradient limit.
std::set<Coord> referenceGrowth(const DenseBox& box, const Coord& seed, const GrowOptions& options) {
  const float seedValue = box.at(seed);
  auto allowed = [&](const Coord& c) {
    const float v = box.at(c);
    return box.inside(c) && v > 50.0f && options.visible.contains(v) && std::abs(v - seedValue) <= options.valueTolerance;
  };
  std::set<Coord> reached;
  if (!allowed(seed)) return reached;
  std::queue<Coord> queue;
  queue.push(seed);
  reached.insert(seed);
  while (!queue.empty()) {
    const Coord c = queue.front();
    queue.pop();
    for (const Coord& step : kSteps) {
      const Coord n = c + step;
      if (reached.count(n) || !allowed(n) || std::abs(box.at(n) - box.at(c)) > options.maxGradient) continue;
      reached.insert(n);
      queue.push(n);
    }
  }
  return reached;
}

std::set<Coord> voxelsOf(const openvdb::MaskGrid& mask) {
  std::set<Coord> voxels;
  for (auto v = mask.cbeginValueOn(); v; ++v) voxels.insert(v.getCoord());
  return voxels;
}

TEST(FloodFill, MatchesBreadthFirstSearchOnRandomBlobs) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const DenseBox box = randomBlobs(seed);
    const auto grid = box.grid(50.0f);
    GrowOptions options;  // no limits: plain connected components of the active voxels
    options.visible.intervals = {{-1e9f, 1e9f}};
    options.erosionSteps = 0;
    options.rimSteps = 0;
    int compared = 0;
    for (size_t n = 0; n < box.values.size(); n += 997) {
      const Coord c = box.origin.offsetBy(int(n % size_t(box.dims.x())), int(n / size_t(box.dims.x()) % size_t(box.dims.y())),
                                          int(n / size_t(box.dims.x() * box.dims.y())));
      if (box.at(c) <= 50.0f) continue;
      ++compared;
      EXPECT_EQ(voxelsOf(*growSelection(*grid, {c}, options)), referenceGrowth(box, c, options)) << "seed " << c;
    }
    EXPECT_GT(compared, 10);
  }
}

TEST(Growth, GradientLimitToleranceAndVisibilityMatchTheReference) {
  const DenseBox box = randomBlobs(7);
  const auto grid = box.grid(50.0f);
  GrowOptions options;
  options.visible.intervals = {{120.0f, 330.0f}};
  options.maxGradient = 40.0f;
  options.valueTolerance = 90.0f;
  options.erosionSteps = 0;
  options.rimSteps = 0;
  int nonTrivial = 0;
  for (size_t n = 0; n < box.values.size(); n += 331) {
    const Coord c = box.origin.offsetBy(int(n % size_t(box.dims.x())), int(n / size_t(box.dims.x()) % size_t(box.dims.y())),
                                        int(n / size_t(box.dims.x() * box.dims.y())));
    const std::set<Coord> expected = referenceGrowth(box, c, options);
    if (expected.size() > 1) ++nonTrivial;
    EXPECT_EQ(voxelsOf(*growSelection(*grid, {c}, options)), expected) << "seed " << c;
  }
  EXPECT_GT(nonTrivial, 10);
}

TEST(Growth, TheSameSelectionForAnyThreadCount) {
  const DenseBox box = randomBlobs(4);
  const auto grid = box.grid(50.0f);
  GrowOptions options = GrowOptions::forValueRange(0.0f, 400.0f);
  options.visible.intervals = {{60.0f, 1e9f}};
  Coord seed;
  for (size_t n = 0; n < box.values.size(); ++n)
    if (box.values[n] > 200.0f) {
      seed = box.origin.offsetBy(int(n % size_t(box.dims.x())), int(n / size_t(box.dims.x()) % size_t(box.dims.y())),
                                 int(n / size_t(box.dims.x() * box.dims.y())));
      break;
    }
  const auto many = growSelection(*grid, {seed}, options);
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const auto single = growSelection(*grid, {seed}, options);
  EXPECT_GT(many->activeVoxelCount(), 1u);
  EXPECT_EQ(voxelsOf(*many), voxelsOf(*single));
}

TEST(Growth, ErosionSeparatesTwoTouchingBallsOfOneDensity) {
  // Two balls of radius 9 whose surfaces touch at one point, and a bar through the first.
  DenseBox box{Coord(0), Coord(48, 24, 24), {}};
  box.values.assign(size_t(48 * 24 * 24), 0.0f);
  const Vec3d a(12, 12, 12), b(30.5, 12, 12);
  std::set<Coord> ballA, ballB;
  for (int k = 0; k < 24; ++k)
    for (int j = 0; j < 24; ++j)
      for (int i = 0; i < 48; ++i) {
        const Coord c(i, j, k);
        const bool inA = (c.asVec3d() - a).length() <= 9.0, inB = (c.asVec3d() - b).length() <= 9.5;
        if (inA || inB) box.values[box.index(c)] = 1000.0f;
        if (inA) ballA.insert(c);
        else if (inB) ballB.insert(c);
      }
  const auto grid = box.grid(50.0f);
  GrowOptions options = GrowOptions::forValueRange(0.0f, 1000.0f);
  options.visible.intervals = {{100.0f, 1e9f}};
  options.erosionSteps = 0;
  const auto joined = growSelection(*grid, {Coord(12, 12, 12)}, options);
  ASSERT_EQ(joined->activeVoxelCount(), ballA.size() + ballB.size()) << "the balls must touch for this test";
  options.erosionSteps = 1;
  const std::set<Coord> separated = voxelsOf(*growSelection(*grid, {Coord(12, 12, 12)}, options));
  std::size_t fromB = 0;
  for (const Coord& c : separated) fromB += ballB.count(c);
  EXPECT_LE(fromB, 3u);
  EXPECT_GE(separated.size() - fromB, ballA.size() - 3);
}

TEST(Growth, BadOptionsAreRefused) {
  const DenseBox box = randomBlobs(1);
  const auto grid = box.grid(50.0f);
  GrowOptions options;
  options.erosionSteps = -1;
  EXPECT_THROW(growSelection(*grid, {Coord(0)}, options), Error);
  options = GrowOptions();
  options.maxGradient = 0.0f;
  EXPECT_THROW(growSelection(*grid, {Coord(0)}, options), Error);
  options = GrowOptions();
  EXPECT_TRUE(growSelection(*grid, {}, options)->empty());
}

TEST(SelectionFacts, AnalyticSphere) {
  // A sphere of radius 10 mm on anisotropic voxels (0.5 x 0.4 x 0.8 mm), values 100 + (i+j+k) % 7.
  const Vec3d spacing(0.5, 0.4, 0.8), centre(12.0, 11.0, 13.0);
  const double radius = 10.0;
  const Coord dims(50, 60, 34);
  std::vector<float> values(size_t(dims.x()) * dims.y() * dims.z(), 0.0f);
  double sum = 0.0;
  std::uint64_t count = 0;
  for (int k = 0; k < dims.z(); ++k)
    for (int j = 0; j < dims.y(); ++j)
      for (int i = 0; i < dims.x(); ++i) {
        const Vec3d p(i * spacing.x(), j * spacing.y(), k * spacing.z());
        if ((p - centre).length() > radius) continue;
        const float v = 100.0f + float((i + j + k) % 7);
        values[size_t(i) + size_t(dims.x()) * (size_t(j) + size_t(dims.y()) * size_t(k))] = v;
        sum += v;
        ++count;
      }
  VolumeInfo info;
  info.dims = dims;
  info.spacing = spacing;
  const float threshold = 50.0f;
  const Volume volume = makeVolume({dims, [&](int z0, int z1, float* out) {
                                      const size_t slice = size_t(dims.x()) * dims.y();
                                      std::copy(values.begin() + std::ptrdiff_t(slice * z0),
                                                values.begin() + std::ptrdiff_t(slice * z1), out);
                                    }},
                                   info, &threshold);
  auto mask = openvdb::MaskGrid::create();
  mask->topologyUnion(*volume.grid);
  const SelectionFacts facts = selectionFacts(*volume.grid, *mask);
  const double sphere = 4.0 / 3.0 * M_PI * radius * radius * radius;
  EXPECT_EQ(facts.voxels, count);
  EXPECT_NEAR(facts.volumeMm3, sphere, 0.01 * sphere);
  EXPECT_NEAR(facts.volumeMl(), sphere / 1000.0, 0.01 * sphere / 1000.0);
  EXPECT_NEAR(facts.mean, sum / double(count), 1e-9);
  EXPECT_EQ(facts.min, 100.0);
  EXPECT_EQ(facts.max, 106.0);
  EXPECT_GT(facts.standardDeviation, 1.5);
  EXPECT_LT(facts.standardDeviation, 2.5);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(facts.centroidMm[a], centre[a], 0.05);
    EXPECT_NEAR(facts.boundsMm.min()[a], centre[a] - radius, spacing[a]);
    EXPECT_NEAR(facts.boundsMm.max()[a], centre[a] + radius, spacing[a]);
  }
}

TEST(ValuesUnder, KeepsTheMaskedValuesAndNothingElse) {
  const DenseBox box = randomBlobs(5);
  const auto grid = box.grid(50.0f);
  auto mask = openvdb::MaskGrid::create();
  for (int i = -5; i < 9; ++i) mask->tree().setValueOn(Coord(i, 3, -2));
  const auto cut = valuesUnder(*grid, *mask);
  EXPECT_EQ(cut->activeVoxelCount(), 14u);
  for (int i = -5; i < 9; ++i) EXPECT_EQ(cut->tree().getValue(Coord(i, 3, -2)), box.at(Coord(i, 3, -2)));
  EXPECT_EQ(cut->tree().getValue(Coord(0, 4, -2)), grid->background());
}

TEST(EditSession, UndoAndRedoReturnBitIdenticalStates) {
  auto boxMask = [](const Coord& lo, const Coord& hi) {
    auto m = openvdb::MaskGrid::create();
    m->tree().fill(openvdb::CoordBBox(lo, hi), true, true);
    m->tree().voxelizeActiveTiles();
    return m;
  };
  EditSession session;
  EXPECT_FALSE(session.canUndo());
  const int mug = session.addSelection("mug", boxMask(Coord(0), Coord(9)));
  const int star = session.addSelection("shuriken", boxMask(Coord(20), Coord(25)));
  EXPECT_NE(mug, star);
  EXPECT_NE(session.find(mug)->colour, session.find(star)->colour);
  session.removeVoxels(*session.find(mug)->mask);  // erase the mug into the second view
  const auto afterErase = session.state().removed;
  session.removeVoxels(*boxMask(Coord(5), Coord(30)));  // a brush stroke
  const auto afterBrush = session.state().removed;
  session.restoreVoxels(*boxMask(Coord(0), Coord(3)));  // put part back
  const auto afterRestore = session.state().removed;
  session.removeSelection(star);
  EXPECT_EQ(session.state().selections.size(), 1u);
  EXPECT_THROW(session.removeSelection(99), Error);

  auto same = [](const openvdb::MaskGrid& a, const openvdb::MaskGrid& b) {
    return a.tree().hasSameTopology(b.tree()) && a.activeVoxelCount() == b.activeVoxelCount();
  };
  ASSERT_TRUE(session.undo());  // selection back
  EXPECT_EQ(session.state().selections.size(), 2u);
  ASSERT_TRUE(session.undo());
  EXPECT_TRUE(same(*session.state().removed, *afterBrush));
  ASSERT_TRUE(session.undo());
  EXPECT_TRUE(same(*session.state().removed, *afterErase));
  EXPECT_EQ(session.state().removed->activeVoxelCount(), 1000u);
  ASSERT_TRUE(session.redo());
  ASSERT_TRUE(session.redo());
  EXPECT_TRUE(same(*session.state().removed, *afterRestore));
  // A new edit drops the redo history.
  ASSERT_TRUE(session.undo());
  session.clearSelections();
  EXPECT_FALSE(session.canRedo());
  EXPECT_TRUE(session.state().selections.empty());
  while (session.undo()) {
  }
  EXPECT_TRUE(session.state().selections.empty());
  EXPECT_EQ(session.state().removed->activeVoxelCount(), 0u);
}

TEST(SphereMask, HoldsExactlyTheVoxelsWithinTheRadiusForAnySpacingAndOrientation) {
  auto transform = openvdb::math::Transform::createLinearTransform(1.0);
  transform->preScale(Vec3d(0.7, 1.1, 2.5));
  transform->postRotate(0.4, openvdb::math::Z_AXIS);
  transform->postTranslate(Vec3d(-30.0, 12.0, 5.0));
  const Vec3d centre(-20.3, 25.1, 17.7);
  const double radius = 9.0;
  const auto mask = sphereMask(*transform, centre, radius);
  // Inside: every voxel's centre; just outside: every face neighbour left out.
  const auto acc = mask->getConstAccessor();
  std::uint64_t outsideNeighbours = 0;
  for (auto v = mask->cbeginValueOn(); v; ++v) {
    ASSERT_LE((transform->indexToWorld(v.getCoord()) - centre).length(), radius);
    for (int axis = 0; axis < 3; ++axis)
      for (int step : {-1, 1}) {
        Coord n = v.getCoord();
        n[axis] += step;
        if (acc.isValueOn(n)) continue;
        ++outsideNeighbours;
        EXPECT_GT((transform->indexToWorld(n) - centre).length(), radius) << n;
      }
  }
  EXPECT_GT(outsideNeighbours, 100u);
  // About the sphere's volume in voxels.
  const double voxelVolume = 0.7 * 1.1 * 2.5;
  EXPECT_NEAR(double(mask->activeVoxelCount()) * voxelVolume, 4.0 / 3.0 * M_PI * std::pow(radius, 3), 0.03 * 4.0 / 3.0 * M_PI * std::pow(radius, 3));
  EXPECT_THROW(sphereMask(*transform, centre, 0.0), Error);
  EXPECT_THROW(sphereMask(*transform, centre, std::nan("")), Error);
  EXPECT_NE(test::errorOf([&] { sphereMask(*transform, centre, 1000.0, 1000); }).find("smaller radius"), std::string::npos);
}

}  // namespace
}  // namespace voxlens
