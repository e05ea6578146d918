/// @file Volume.h
/// @brief The voxlens volume model: a sparse OpenVDB float grid plus the facts users need.
///
/// A Volume is an openvdb::FloatGrid named "density" whose metadata carries the scan's facts
/// (spacing, orientation, modality, units, original value range and histogram, air threshold).
/// The grid's background is the air value. A voxel is active iff its value is above the air
/// threshold; 8^3 blocks that hold no active voxel are not stored at all, and blocks of one
/// uniform value collapse to tiles. Blocks that are stored keep their original values even for
/// inactive voxels, so that interpolation and gradients near surfaces are those of the scan.
///
/// Files are Blosc-compressed .vdb, written to a temporary name and renamed into place.
#pragma once

#include <voxlens/sparse/Error.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace voxlens {

/// Counts of values in equal bins over [lo, hi] (the last bin includes hi).
struct Histogram {
  double lo = 0.0;
  double hi = 0.0;
  std::vector<std::uint64_t> counts;

  std::uint64_t total() const;
  double binWidth() const { return counts.empty() ? 0.0 : (hi - lo) / double(counts.size()); }
  /// The value below which the given fraction (0..1) of the counted values lie (bin resolution).
  double quantile(double fraction) const;
};

/// The facts of a scan that travel with its grid.
struct VolumeInfo {
  openvdb::Coord dims{0, 0, 0};                        ///< voxels along i, j, k of the scan
  openvdb::Vec3d spacing{1.0, 1.0, 1.0};               ///< voxel size in mm along i, j, k
  openvdb::Vec3d origin{0.0, 0.0, 0.0};                ///< world position (mm) of voxel (0,0,0)
  openvdb::Mat3d orientation = openvdb::Mat3d::identity();  ///< columns: world directions of i, j, k
  /// The patient frame world coordinates are in: "LPS" (DICOM's, as NRRD and MetaImage with an
  /// anatomical space state it), "RAS" (tracts), or empty where the scan states none (mm of its own space).
  std::string frame;
  std::string modality = "unknown";                    ///< CT, MR, baggage-CT, density, ...
  std::string units = "raw";                           ///< HU, raw, density, label
  std::string source;                                  ///< what it was made from
  float threshold = 0.0f;                              ///< air cut: active iff value > threshold
  float background = 0.0f;                             ///< the air value stored outside blocks
  float valueMin = 0.0f;                               ///< original range, before the air cut
  float valueMax = 0.0f;
  Histogram histogram;                                 ///< of the original values
  std::map<std::string, std::string> attributes;       ///< other facts of the source (projection, counts)
};

/// A scan as voxlens holds it: the sparse grid, its facts, and optional ground-truth labels.
struct Volume {
  openvdb::FloatGrid::Ptr grid;
  VolumeInfo info;
  openvdb::Int32Grid::Ptr labels;             ///< optional: one id per object (synthetic data)
  std::map<int, std::string> labelNames;      ///< id -> object name, for labels
  openvdb::MaskGrid::Ptr mask;                ///< optional: the selection it was cut out with (a selection's file)
};

/// Index-to-world transform of a scan: world = origin + orientation * (spacing * ijk).
openvdb::math::Transform::Ptr makeTransform(const VolumeInfo& info);

/// @brief A dense array as a producer of z-slabs, so large scans are never copied whole.
/// fill(z0, z1, out) writes voxels [0,dims.x) x [0,dims.y) x [z0,z1) to out, x fastest.
/// It must be callable from several threads at once.
template <typename T>
struct DenseSlabs {
  openvdb::Coord dims{0, 0, 0};
  std::function<void(int z0, int z1, T* out)> fill;
};
using DenseSource = DenseSlabs<float>;
using LabelSource = DenseSlabs<std::int32_t>;

/// Range, non-finite count and histogram of every value of a dense source (TBB, deterministic).
struct ValueStatistics {
  float min = 0.0f;
  float max = 0.0f;
  std::uint64_t nonFinite = 0;
  double mean = 0.0;
  Histogram histogram;
};
ValueStatistics computeStatistics(const DenseSource& source, int bins = 256);

/// @brief The air cut used when the user gives none.
/// CT in HU: -900 HU (keeps lung, drops air and its noise). Otherwise the valley after the
/// lowest histogram peak (the background peak), the usual background/foreground split.
float defaultThreshold(const Histogram& histogram, const std::string& modality,
                       const std::string& units);

/// @brief Builds the sparse grid of a dense source: blocks with a value above threshold are
/// stored whole, with voxels above threshold active; other blocks are left as background.
/// Uniform blocks are then pruned to tiles. Parallel over z-slabs one leaf thick.
openvdb::FloatGrid::Ptr buildSparseGrid(const DenseSource& source, float threshold,
                                        float background);

/// Builds a label grid (background 0): blocks holding a nonzero label are stored, nonzero active.
openvdb::Int32Grid::Ptr buildLabelGrid(const LabelSource& source);

/// Builds a Volume from a dense source and its facts (spacing, orientation, modality, units and
/// source must be set in info; range, histogram, threshold and background are filled in).
/// @throw Error if the data holds NaN or Inf values.
Volume makeVolume(const DenseSource& source, VolumeInfo info, const float* threshold = nullptr);

/// @brief Writes a volume to a Blosc-compressed .vdb: to a temporary file beside the target,
/// then renamed over it, so a failure never leaves a partial file.
/// @throw Error if the directory is missing or unwritable.
void writeVolume(const Volume& volume, const std::filesystem::path& path);

/// @brief Reads a volume written by writeVolume (or any .vdb holding a float grid).
/// @throw Error naming the file for missing, corrupt or foreign files.
Volume readVolume(const std::filesystem::path& path);

/// @brief readVolume, lazily: the grids' topology now, each block's values when something first
/// reads them (OpenVDB's delayed loading, from the file mapped into memory), so that the
/// topology-only work (activeBlockCounts, active bounds) and keepBlocksMeeting() load nothing.
/// The file must stay in place while the volume lives. @throw Error as readVolume.
Volume readVolumeLazily(const std::filesystem::path& path);
/// Drops the blocks of a volume's grids (density, labels, mask) that do not meet `voxels`: a
/// brick of a split volume and its ghost layer. Blocks are kept or dropped whole.
void keepBlocksMeeting(Volume& volume, const openvdb::CoordBBox& voxels);

/// Names and types of every grid in a .vdb file. @throw Error for unreadable files.
std::vector<std::pair<std::string, std::string>> listGrids(const std::filesystem::path& path);

/// Calls visit(origin, value) for every 8^3 block covered by an active tile above the leaf level,
/// walking the tiles only (an iterator over active values would also walk every active voxel).
template <typename TreeT, typename Visit>
void forEachTileBlock(const TreeT& tree, Visit&& visit) {
  auto tile = tree.cbeginValueOn();
  tile.setMaxDepth(tile.getLeafDepth() - 1);
  for (; tile; ++tile) {
    const openvdb::CoordBBox box = tile.getBoundingBox();
    for (int x = box.min().x(); x <= box.max().x(); x += 8)
      for (int y = box.min().y(); y <= box.max().y(); y += 8)
        for (int z = box.min().z(); z <= box.max().z(); z += 8) visit(openvdb::Coord(x, y, z), *tile);
  }
}

/// The active voxels of a .vdb file's grid (a selection: any grid type; the one named "mask" if
/// there is one, else the first) as a mask. @throw Error naming the file.
openvdb::MaskGrid::Ptr readMask(const std::filesystem::path& path);

/// The voxels of any of the selections (readMask of each): a fresh mask, empty for none.
openvdb::MaskGrid::Ptr readMaskUnion(const std::vector<std::filesystem::path>& paths);

/// The mask grids of a .vdb file by name (the viewer's saved edits), read as readVolume reads:
/// trial-parsed in a child first. @throw Error naming the file.
std::map<std::string, openvdb::MaskGrid::Ptr> readMaskGrids(const std::filesystem::path& path);

/// The voxels of a labelled volume that carry `label` (ground truth for tests and benchmarks),
/// as a mask of voxels only (tiles voxelized). Empty when the volume has no labels.
openvdb::MaskGrid::Ptr labelMask(const Volume& volume, int label);

/// Copies a grid's values in [0,dims) to a dense array, x fastest (tests and reference paths).
std::vector<float> toDense(const openvdb::FloatGrid& grid, const openvdb::Coord& dims);

/// The whole content of a small text file (JSON settings). @throw Error "<path>: cannot open <what>".
std::string readTextFile(const std::filesystem::path& path, const std::string& what);

/// @brief Atomically replaces path with what write() puts in a temporary file beside it.
/// Refuses a missing directory; removes the temporary on any failure.
void writeFileAtomically(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& tmp)>& write);

}  // namespace voxlens
