/// @file Distributed.h
/// @brief Rendering on MPI ranks for volumes that outgrow one process (`mpirun -np N voxlens
/// render`), sort-last as ParaView and VisIt do it:
/// - the volume's active blocks are split into N convex bricks (Bricks.h), one per rank; each
///   rank reads only its brick and one block of ghost voxels around it (readVolumeBrick), which
///   holds every voxel its samples and gradients interpolate;
/// - each rank renders its brick with the same kernel, on the whole volume's sample lattice
///   (RenderSettings::brick), to premultiplied RGBA;
/// - IceT blends the ranks' frames front to back in the camera's visibility order of the bricks
///   (icetCompositeOrder, ICET_COMPOSITE_MODE_BLEND), and rank 0 gets the frame.
/// Density estimation of polylines is distributed too (densityOnRanks).
/// Distributed: transfer functions and presets, shading, --hide/--only views, stereo pairs
/// (each eye composited in its own order) and the surface layer (each rank meshes and traces the
/// cells its brick owns; every rank's rays end at the nearest surface any rank met). Refused:
/// the lens (its bent rays cross bricks in no single order), brush strokes, the best view and
/// turntables.
#pragma once

#include <voxlens/ingest/Density.h>
#include <voxlens/render/RenderJob.h>
#include <voxlens/sparse/Bricks.h>
#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Volume.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>

namespace voxlens {

/// This process' place among the processes mpirun started.
class Ranks {
 public:
  /// Joins MPI's world when a launcher (mpirun: OMPI_COMM_WORLD_SIZE or PMI_SIZE) started this
  /// process among more than one; none otherwise, and MPI is never started.
  static std::unique_ptr<Ranks> joinIfLaunched(int& argc, char**& argv);
  ~Ranks();  ///< leaves MPI
  Ranks(const Ranks&) = delete;
  Ranks& operator=(const Ranks&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }

  /// Runs `step` on every rank, then agrees on how it went: if it threw on any rank, it throws
  /// on all of them, on rank 0 the lowest failing rank's message (naming that rank when it is
  /// not 0), on the others OtherRankFailed. No rank waits for one that failed.
  void together(const std::function<void()>& step) const;

 private:
  Ranks(int rank, int size) : rank_(rank), size_(size) {}
  int rank_, size_;
};

/// What ranks other than 0 throw when a rank failed: rank 0 says why, so they stay quiet.
class OtherRankFailed : public Error {
 public:
  using Error::Error;
};

/// One rank's part of a volume split across the ranks.
struct RankBrick {
  BrickSplit split;
  int brick = 0;  ///< this rank's: brick r for rank r
  Volume volume;  ///< the brick and its ghost layer, with the whole volume's facts
  SampledValues values;  ///< the whole volume's (Raycaster)
  openvdb::BBoxd worldBounds;  ///< the whole volume's active voxels (Raycaster::worldBounds)
};

/// @brief Every rank reads the file's topology, splits it into one brick per rank, and reads its
/// own brick with a ghost block around it; the ranks then agree on the whole volume's values
/// and bounds. @throw Error (or OtherRankFailed) as Ranks::together, naming the file.
RankBrick readRankBrick(const Ranks& ranks, const std::filesystem::path& path);

/// Timings of a rank's part in a distributed frame.
struct RankTimes {
  double renderMs = 0.0;     ///< making its raycaster and rendering its brick
  /// The processor time its process spent on that: its work, however the ranks share cores.
  double renderCpuMs = 0.0;
  double compositeMs = 0.0;  ///< IceT's compositing, as this rank saw it
  std::uint64_t samples = 0;  ///< the samples its rays took: its share of the frame's work
};

/// @brief Renders `job` (camera, settings, view voxels, stereo) on every rank over its brick,
/// under `tf`, and composites the frames; the frame on rank 0, none on the others.
/// @throw Error for what is refused (see above) and as Ranks::together.
std::optional<Image> renderOnRanks(const Ranks& ranks, const RankBrick& brick, const TransferFunction& tf, RenderJob job,
                                   RankTimes* times = nullptr);

/// Refuses, before any file is read, what distributed rendering does not do.
void refuseUndistributed(const RenderJob& job, bool turntable);

/// @brief `mpirun voxlens ingest --kde`: the density of the polylines the filter keeps, as
/// densityVolume() makes it, on every rank. Each rank deposits an equal share of the points into
/// its own sparse grid; the convolution's 64^3 bricks are shared out in runs, and each owner sums
/// (through MPI) every rank's deposits that its bricks' halos meet, then convolves them; rank 0
/// gathers the density. Every rank has read the whole set (the file is split by polyline, not
/// read in parts). The volume on rank 0, none on the others.
/// @throw Error as densityVolume(), and as Ranks::together.
std::optional<Volume> densityOnRanks(const Ranks& ranks, const PolylineSet& set, const PolylineFilter& filter,
                                     const KdeOptions& options);

}  // namespace voxlens
