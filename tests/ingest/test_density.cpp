// Kernel density estimation of polylines: the analytic profile of a straight line, mass
// conservation, equality with a brute-force dense splat, the synthetic cases' ground truth, and
// refused parameters.
#include "TestUtil.h"

#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Synth.h>

#include <random>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec3f;

/// A straight line along x through y = z = 0, long enough that its middle is far from its ends.
PolylineSet straightLine() {
  PolylineSet set;
  set.source = "straight line";
  set.add({Vec3f(0, 0, 0), Vec3f(100, 0, 0)});
  return set;
}

/// Random polylines in a 40 mm box (fixed seed), some with one point only.
PolylineSet randomLines(int count, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<float> coordinate(-20.0f, 20.0f), step(-3.0f, 3.0f);
  PolylineSet set;
  set.source = "random lines";
  for (int n = 0; n < count; ++n) {
    std::vector<Vec3f> line{Vec3f(coordinate(random), coordinate(random), coordinate(random))};
    const int points = 1 + int(random() % 12);
    for (int k = 1; k < points; ++k) line.push_back(line.back() + Vec3f(step(random), step(random), step(random)));
    set.add(line);
  }
  return set;
}

double sumOf(const openvdb::FloatGrid& grid) {
  double sum = 0.0;
  for (auto v = grid.cbeginValueOn(); v; ++v) sum += *v;
  return sum;
}

/// Density at the middle of the line: in a cross-section, voxel (pad + dy, pad + dz) holds
/// length-per-voxel-step x w[dy] x w[dz] (the line lies on voxel centres, its samples half a
/// voxel apart, so the deposit is uniform along x), and the continuous kernel integrated over
/// the line, kernel(dy) kernel(dz) per unit length.
void expectLineProfile(Kernel kernel, double radius, double continuousTolerance,
                       const std::function<double(double)>& continuousKernel) {
  const PolylineSet line = straightLine();
  KdeOptions options;
  options.resolution = 128;
  options.radius = radius;
  options.kernel = kernel;
  const KdeFrame frame = kdeFrame(line, options);
  const Volume volume = densityVolume(line, options);
  const std::vector<float> w = kernelWeights(kernel, radius);
  const int h = int(w.size() / 2), pad = h + 1, middle = frame.dims.x() / 2;
  const auto acc = volume.grid->getConstAccessor();
  const double perStep = frame.voxelSize;  // mm of line per voxel step along x
  const double peak = perStep * w[size_t(h)] * w[size_t(h)];
  double worstDiscrete = 0.0, worstContinuous = 0.0;
  for (int dy = -h - 1; dy <= h + 1; ++dy)
    for (int dz = -h - 1; dz <= h + 1; ++dz) {
      const double value = acc.getValue(Coord(middle, pad + dy, pad + dz));
      const double discrete = std::abs(dy) <= h && std::abs(dz) <= h ? perStep * w[size_t(dy + h)] * w[size_t(dz + h)] : 0.0;
      const double continuous = perStep * continuousKernel(dy) * continuousKernel(dz);
      worstDiscrete = std::max(worstDiscrete, std::abs(value - discrete));
      worstContinuous = std::max(worstContinuous, std::abs(value - continuous));
    }
  EXPECT_LT(worstDiscrete / peak, 1e-4);
  EXPECT_LT(worstContinuous / peak, continuousTolerance);
  std::printf("profile: worst difference %.2e (discrete kernel), %.2e (continuous), of the peak\n",
              worstDiscrete / peak, worstContinuous / peak);
}

TEST(Density, GaussianLineCrossSectionMatchesTheAnalyticProfile) {
  const double radius = 6.0, sigma = radius / 3.0;
  expectLineProfile(Kernel::Gaussian, radius, 0.01, [&](double x) {
    return std::exp(-x * x / (2.0 * sigma * sigma)) / (std::sqrt(2.0 * M_PI) * sigma);
  });
}

TEST(Density, EpanechnikovLineCrossSectionMatchesTheAnalyticProfile) {
  const double radius = 6.0;
  // Continuous 1D Epanechnikov: 3 / (4r) (1 - (x/r)^2); the discrete weights are its samples
  // normalised, which differ by (sum of samples) / (integral): under 2% at r = 6.
  expectLineProfile(Kernel::Epanechnikov, radius, 0.03, [&](double x) {
    return std::abs(x) < radius ? 0.75 / radius * (1.0 - (x / radius) * (x / radius)) : 0.0;
  });
}

TEST(Density, MassEqualsTotalLengthOrSegmentCount) {
  const PolylineSet set = randomLines(300, 7);
  std::size_t segments = 0;
  for (std::size_t i = 0; i < set.count(); ++i) segments += set.size(i) > 1 ? set.size(i) - 1 : 0;
  for (Kernel kernel : {Kernel::Gaussian, Kernel::Epanechnikov}) {
    KdeOptions options;
    options.resolution = 96;
    options.radius = 5.0;
    options.kernel = kernel;
    const Volume byLength = densityVolume(set, options);
    EXPECT_NEAR(sumOf(*byLength.grid), set.totalLength(), 0.01 * set.totalLength());
    EXPECT_EQ(byLength.info.units, "mm/voxel");
    options.weightByLength = false;
    const Volume bySegment = densityVolume(set, options);
    EXPECT_NEAR(sumOf(*bySegment.grid), double(segments), 0.01 * double(segments));
    EXPECT_EQ(bySegment.info.units, "segments/voxel");
    options.normalisation = Normalisation::Peak;
    const Volume peak = densityVolume(set, options);
    EXPECT_FLOAT_EQ(peak.info.valueMax, 1.0f);
    float max = 0.0f;
    for (auto v = peak.grid->cbeginValueOn(); v; ++v) max = std::max(max, *v);
    EXPECT_FLOAT_EQ(max, 1.0f);
  }
}

TEST(Density, SparseResultEqualsABruteForceDenseSplat) {
  const PolylineSet set = randomLines(60, 11);
  for (Kernel kernel : {Kernel::Gaussian, Kernel::Epanechnikov}) {
    KdeOptions options;
    options.resolution = 72;  // more than one 64^3 brick along each side
    options.radius = 3.5;
    options.kernel = kernel;
    const KdeFrame frame = kdeFrame(set, options);
    const Volume volume = densityVolume(set, options);
    const std::vector<float> reference = splatDensityReference(set, options, 0, set.count());
    const std::vector<float> sparse = toDense(*volume.grid, frame.dims);
    ASSERT_EQ(sparse.size(), reference.size());
    const float peak = *std::max_element(reference.begin(), reference.end());
    double worst = 0.0, referenceMass = 0.0;
    for (size_t i = 0; i < reference.size(); ++i) {
      worst = std::max(worst, double(std::abs(sparse[i] - reference[i])));
      referenceMass += reference[i];
    }
    EXPECT_LT(worst / peak, 1e-5) << "kernel " << int(kernel);
    EXPECT_NEAR(referenceMass, set.totalLength(), 1e-3 * set.totalLength());
    // Every voxel with density is active, and only those.
    std::uint64_t positive = 0;
    for (float v : reference) positive += v > 0.0f;
    EXPECT_NEAR(double(volume.grid->activeVoxelCount()), double(positive), 0.001 * double(positive));
  }
}

TEST(Density, TheVolumeCarriesItsFactsAndFitsItsFrame) {
  const PolylineSet set = randomLines(50, 3);
  KdeOptions options;
  options.resolution = 64;
  options.radius = 4.0;
  const KdeFrame frame = kdeFrame(set, options);
  const Volume volume = densityVolume(set, options);
  EXPECT_EQ(std::max({frame.dims.x(), frame.dims.y(), frame.dims.z()}), 64);
  EXPECT_EQ(volume.info.dims, frame.dims);
  EXPECT_EQ(volume.info.modality, "density");
  EXPECT_DOUBLE_EQ(volume.info.spacing.x(), frame.voxelSize);
  // Nothing reaches the outermost voxel layer: the padding holds the whole kernel.
  const openvdb::CoordBBox active = volume.grid->evalActiveVoxelBoundingBox();
  EXPECT_GE(active.min().x(), 1);
  EXPECT_LE(active.max().x(), frame.dims.x() - 2);
  EXPECT_EQ(volume.info.histogram.total(), std::uint64_t(frame.dims.x()) * frame.dims.y() * frame.dims.z());
  EXPECT_NE(volume.info.attributes.at("kde").find("gaussian kernel, radius 4"), std::string::npos);
}

TEST(Density, BadParametersAndSetsAreRefused) {
  const PolylineSet line = straightLine();
  KdeOptions options;
  options.radius = 0.0;
  EXPECT_NE(test::errorOf([&] { densityVolume(line, options); }).find("kernel radius"), std::string::npos);
  options.radius = 8.0;
  options.resolution = 12;
  EXPECT_NE(test::errorOf([&] { densityVolume(line, options); }).find("resolution 12 is out of range"), std::string::npos);
  options.resolution = 64;
  PolylineSet single;
  single.source = "one.tck";
  single.add({Vec3f(1, 2, 3)});
  EXPECT_EQ(test::errorOf([&] { densityVolume(single, options); }),
            "one.tck: no polyline with two or more points: nothing to estimate a density from");
  PolylineSet nan = line;
  nan.points[1].y() = std::nanf("");
  EXPECT_NE(test::errorOf([&] { densityVolume(nan, options); }).find("not finite"), std::string::npos);
}

/// The hidden structure of each synthetic case is labelled, compact, and denser than what
/// hides it where it lies.
TEST(Density, WorkOverBudgetIsRefusedBeforeItStarts) {
  // A random walk of 20,000 unit steps: at 4096 voxels and radius 64 its kernel reaches tens of
  // thousands of bricks, some 1e14 multiply-adds. Refused at once, saying which options bound it.
  PolylineSet set;
  set.source = "walk";
  std::mt19937 random(3);
  std::normal_distribution<float> step(0.0f, 1.0f);
  std::vector<Vec3f> walk{Vec3f(0.0f)};
  for (int k = 0; k < 20000; ++k) walk.push_back(walk.back() + Vec3f(step(random), step(random), step(random)));
  set.add(walk);
  KdeOptions options;
  options.resolution = 4096;
  options.radius = 64;
  std::vector<double> fractions;
  const std::string error = test::errorOf([&] { densityVolume(set, options, [&](double f) { fractions.push_back(f); }); });
  EXPECT_NE(error.find("walk: the density would take "), std::string::npos) << error;
  EXPECT_NE(error.find("kernel operations"), std::string::npos) << error;
  EXPECT_NE(error.find("; lower --resolution or --radius"), std::string::npos) << error;
  EXPECT_TRUE(fractions.empty()) << "refused before any work";
  // The same walk at a modest size goes through, and a progress report that throws stops it.
  options.resolution = 128;
  options.radius = 4;
  EXPECT_GT(densityVolume(set, options).grid->activeVoxelCount(), 0u);
  EXPECT_EQ(test::errorOf([&] { densityVolume(set, options, [](double f) { if (f > 0.0) throw Error("stopped"); }); }), "stopped");
}

TEST(Density, SyntheticCasesLabelTheirHiddenStructure) {
  for (const char* kind : {"flow", "flights", "fibres"}) {
    const Volume volume = synthPolylineVolume(kind, 128);
    ASSERT_TRUE(volume.labels) << kind;
    const auto hidden = labelMask(volume, kHiddenLines);
    const std::uint64_t voxels = hidden->activeVoxelCount();
    std::printf("%-8s %s: %llu labelled voxels of %llu active\n", kind, volume.labelNames.at(kHiddenLines).c_str(),
                (unsigned long long)voxels, (unsigned long long)volume.grid->activeVoxelCount());
    EXPECT_GT(voxels, 100u) << kind;
    EXPECT_LT(double(voxels), 0.2 * double(volume.grid->activeVoxelCount())) << kind;
  }
  // The vortex is a ball of radius 8 at the basin's centre.
  const Volume flow = synthPolylineVolume("flow", 128);
  const auto vortex = labelMask(flow, kHiddenLines);
  const openvdb::BBoxd box = flow.grid->transform().indexToWorld(vortex->evalActiveVoxelBoundingBox());
  EXPECT_NEAR(box.getCenter().x(), 64.0, 2.0);
  EXPECT_NEAR(box.getCenter().y(), 42.5, 2.0);
  EXPECT_NEAR(box.getCenter().z(), 21.0, 2.0);
  EXPECT_LT(box.extents().x(), 24.0);
}

TEST(Density, SyntheticSetsAreDeterministicAndAtTheThesisScale) {
  const PolylineSet a = synthFlowLines(), b = synthFlowLines();
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.count(), 4595u);
  EXPECT_NEAR(double(a.points.size()), 183e3, 3e3);
  const PolylineSet dti = synthFibreTracts(120593, 53);
  EXPECT_NEAR(double(dti.points.size()), 6.4e6, 0.05e6);
}

}  // namespace
}  // namespace voxlens
