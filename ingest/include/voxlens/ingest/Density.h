/// @file Density.h
/// @brief Polylines to density volumes by kernel density estimation (the thesis' KDE step for
/// streamlines, trajectories and fibre tracts).
///
/// Each polyline is resampled at no more than half a voxel; every sample deposits its weight
/// trilinearly into a sparse accumulation grid (one per thread, summed with OpenVDB's compSum).
/// The accumulation is then convolved with a separable kernel, brick by brick (64^3 voxels plus
/// a halo of the kernel radius), three 1D passes per brick, and only bricks near deposited
/// voxels are visited. The total mass is kept exactly: the voxel values sum to the total weight.
#pragma once

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/sparse/Volume.h>

#include <vector>

namespace voxlens {

/// Gaussian: sigma = radius / 3, cut at radius (isotropic: a product of 1D Gaussians is one).
/// Epanechnikov: the product of 1D kernels (1 - (x/r)^2), the separable form of product-kernel
/// KDE; its support is the cube of half-side r, not the ball.
enum class Kernel { Gaussian, Epanechnikov };

/// Count: a voxel holds the weight that fell near it (line length or segments per voxel), so the
/// values sum to the total. Peak: the same scaled to a maximum of 1.
enum class Normalisation { Count, Peak };

struct KdeOptions {
  int resolution = 256;        ///< voxels along the longest side of the volume
  Kernel kernel = Kernel::Gaussian;
  double radius = 8.0;         ///< kernel radius in voxels (the thesis: 15 for DTI at 512^3)
  Normalisation normalisation = Normalisation::Count;
  bool weightByLength = true;  ///< weight = segment length; false: every segment weighs 1
};

/// The 1D kernel's 2 * ceil(radius) + 1 weights, summing to 1.
std::vector<float> kernelWeights(Kernel kernel, double radius);

/// Voxel grid of a KDE volume: the set's bounds padded by the kernel radius (plus one voxel for
/// the trilinear deposit), with voxel size = longest padded side / resolution.
struct KdeFrame {
  openvdb::Vec3d origin;     ///< world position of voxel (0, 0, 0)
  double voxelSize = 1.0;
  openvdb::Coord dims;
  openvdb::Vec3d toIndex(const openvdb::Vec3f& p) const { return (openvdb::Vec3d(p) - origin) / voxelSize; }
};
/// @throw Error (naming the set's source) for empty sets, non-finite points, radius or
/// resolution out of range.
KdeFrame kdeFrame(const PolylineSet& set, const KdeOptions& options);

/// Calls deposit(indexPosition, weight) for the samples of every polyline (at most half a voxel
/// apart; each segment's weight split evenly among its samples), polylines [first, last).
template <typename Deposit>
void forEachSample(const PolylineSet& set, const KdeFrame& frame, bool weightByLength, std::size_t first,
                   std::size_t last, Deposit&& deposit);

/// The density of a set in a frame, before normalisation (weight per voxel), active above zero:
/// the steps below, over all its polylines.
openvdb::FloatGrid::Ptr densityGrid(const PolylineSet& set, const KdeFrame& frame, const KdeOptions& options,
                                    const Progress& progress = {});

// The steps of densityGrid(), for a density split across processes (distributed/). Progress is
// reported as densityGrid's: 0 to 0.3 depositing, 0.3 to 0.95 convolving.

/// @brief Refuses, before any work, a density whose deposits (one per voxel of path) or whose
/// convolution (three 1D passes over each brick the kernel reaches, with its halo) is over
/// budget. The bricks are estimated by walking the polylines in steps no longer than a brick's
/// half, marking the bricks within the kernel's reach of each step.
/// @throw Error naming the set's source and the option to lower.
void refuseDensityOverBudget(const PolylineSet& set, const KdeFrame& frame, const KdeOptions& options);
/// The weights the samples of polylines [first, last) deposit (trilinearly), not yet convolved.
openvdb::FloatGrid::Ptr depositedWeights(const PolylineSet& set, const KdeFrame& frame, const KdeOptions& options,
                                         std::size_t first, std::size_t last, const Progress& progress = {});
/// The convolution works in bricks of kDensityBrick^3 voxels (eight leaves a side, so that
/// bricks own whole leaves), each read with a halo of the kernel's half width.
constexpr int kDensityBrick = 64;
/// The bricks (by index: voxel / kDensityBrick) whose halo meets the leaf of deposits at `leafOrigin`.
std::vector<openvdb::Coord> bricksReachedFrom(const openvdb::Coord& leafOrigin, const KdeOptions& options);
/// Every brick some deposited leaf reaches, sorted.
std::vector<openvdb::Coord> reachedBricks(const openvdb::FloatTree& deposits, const KdeOptions& options);
/// The density of `bricks`: the deposits (all that their halos meet) convolved with the kernel,
/// active above zero.
openvdb::FloatGrid::Ptr convolvedBricks(const openvdb::FloatTree& deposits, const std::vector<openvdb::Coord>& bricks,
                                        const KdeOptions& options, const Progress& progress = {});

/// The density volume of a set: modality "density", units after the normalisation and weight
/// ("mm/voxel", "segments/voxel", "peak=1"), active where the density is above zero.
Volume densityVolume(const PolylineSet& set, const KdeOptions& options, const Progress& progress = {});
/// `voxlens ingest --kde` once the polylines are read: those the filter keeps (a minimum length,
/// a box), then their density. @throw Error naming the set's source when the filter keeps none.
Volume densityVolume(const PolylineSet& set, const PolylineFilter& filter, const KdeOptions& options,
                     const Progress& progress = {});
/// Whether a filter leaves any polyline out.
bool filters(const PolylineFilter& filter);
/// The polylines the filter keeps. @throw Error naming the set's source when it keeps none.
PolylineSet filteredForDensity(const PolylineSet& set, const PolylineFilter& filter);
/// The same from a density computed by densityGrid (it is normalised in place).
Volume densityVolume(openvdb::FloatGrid::Ptr density, const KdeFrame& frame, const PolylineSet& set,
                     const KdeOptions& options);

/// @brief Reference and peer: the same density with every sample splatting the full 3D kernel
/// into a dense array (x fastest, frame.dims), for polylines [first, last). Brute force, for
/// tests and the benchmark only.
std::vector<float> splatDensityReference(const PolylineSet& set, const KdeOptions& options, std::size_t first,
                                         std::size_t last);

// ---- implementation ----------------------------------------------------------------------

template <typename Deposit>
void forEachSample(const PolylineSet& set, const KdeFrame& frame, bool weightByLength, std::size_t first,
                   std::size_t last, Deposit&& deposit) {
  for (std::size_t line = first; line < last; ++line) {
    const openvdb::Vec3f* p = set.begin(line);
    const std::size_t n = set.size(line);
    for (std::size_t s = 0; s + 1 < n; ++s) {
      const openvdb::Vec3d a = frame.toIndex(p[s]), b = frame.toIndex(p[s + 1]);
      const double voxels = (b - a).length();
      const double weight = weightByLength ? voxels * frame.voxelSize : 1.0;
      // Samples at the midpoints of equal pieces no longer than half a voxel.
      const int pieces = std::max(1, int(std::ceil(voxels / 0.5)));
      const double share = weight / pieces;
      for (int k = 0; k < pieces; ++k) deposit(a + (b - a) * ((k + 0.5) / pieces), share);
    }
  }
}

}  // namespace voxlens
