#include <voxlens/distributed/Distributed.h>

#include <IceT.h>
#include <IceTMPI.h>
#include <mpi.h>

#include <chrono>
#include <cmath>
#include <ctime>

namespace voxlens {

namespace fs = std::filesystem;

namespace {

double millisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

/// The processor time this process has used, in milliseconds (all its threads).
double cpuMilliseconds() { return double(std::clock()) * 1e3 / CLOCKS_PER_SEC; }

/// An IceT context over MPI's world, set up for ordered blending of premultiplied float RGBA
/// frames of one size, displayed on rank 0.
class Compositor {
 public:
  Compositor(int width, int height, bool displays)
      : communicator_(icetCreateMPICommunicator(MPI_COMM_WORLD)), context_(icetCreateContext(communicator_)), displays_(displays) {
    icetSetColorFormat(ICET_IMAGE_COLOR_RGBA_FLOAT);
    icetSetDepthFormat(ICET_IMAGE_DEPTH_NONE);
    icetCompositeMode(ICET_COMPOSITE_MODE_BLEND);
    icetEnable(ICET_ORDERED_COMPOSITE);
    icetDisable(ICET_CORRECT_COLORED_BACKGROUND);
    icetResetTiles();
    icetAddTile(0, 0, width, height, 0);
    // One tile: IceT's single-image compositing, its strategy (radix-k, binary swap, tree)
    // chosen for the rank count.
    icetStrategy(ICET_STRATEGY_SEQUENTIAL);
    icetSingleImageStrategy(ICET_SINGLE_IMAGE_STRATEGY_AUTOMATIC);
  }
  ~Compositor() {
    icetDestroyContext(context_);
    icetDestroyMPICommunicator(communicator_);
  }
  Compositor(const Compositor&) = delete;
  Compositor& operator=(const Compositor&) = delete;

  /// The ranks' frames blended front to back in `order` (ranks, nearest first); the display
  /// rank gets the result in `frame`, the others' frames are left as they were.
  void composite(Image& frame, const std::vector<int>& order) {
    icetCompositeOrder(order.data());
    const IceTInt viewport[4] = {0, 0, frame.width, frame.height};
    const IceTDouble identity[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    const IceTFloat clear[4] = {0, 0, 0, 0};
    const IceTImage result = icetCompositeImage(frame.pixels.data(), nullptr, viewport, identity, identity, clear);
    if (icetGetError() != ICET_NO_ERROR) throw Error("IceT could not composite the frame");
    if (!displays_) return;  // the other ranks' images hold no colour
    if (icetImageGetNumPixels(result) != IceTSizeType(frame.pixels.size()))
      throw Error("IceT composited a frame of another size");
    const IceTFloat* colour = icetImageGetColorcf(result);
    for (size_t n = 0; n < frame.pixels.size(); ++n, colour += 4) frame.pixels[n] = Rgba{colour[0], colour[1], colour[2], colour[3]};
  }

 private:
  IceTCommunicator communicator_;
  IceTContext context_;
  bool displays_;  // this rank gets the composited frame
};

static_assert(sizeof(Rgba) == 4 * sizeof(IceTFloat), "frames go to IceT as they are: RGBA floats");

/// The bricks in the order a view's rays meet them, from its camera.
std::vector<int> visibilityOrder(const BrickSplit& split, const openvdb::GridBase& grid, const Camera& camera) {
  if (camera.orthographic) return split.frontToBackAlong(grid.transform().worldToIndex(camera.eye() + camera.forward()) - grid.transform().worldToIndex(camera.eye()));
  return split.frontToBack(grid.transform().worldToIndex(camera.eye()));
}

/// This rank's part of the surface layer (RenderJob::surfaceIso): the isosurface of the cells
/// its brick owns (their lower corners in it; beyond the volume's faces the background closes
/// it, as in one process), ray-traced. Depths are this rank's own until nearestOfAll().
Image surfacePart(const RankBrick& brick, const Camera& camera, const RenderSettings& settings, float iso, const Rgba& colour,
                  std::uint64_t& triangles) {
  const openvdb::BBoxd owned = brick.split.ownedBox(brick.brick);
  const openvdb::Coord dims = brick.volume.info.dims;
  openvdb::CoordBBox cells;
  for (int a = 0; a < 3; ++a) {
    cells.min()[a] = std::isfinite(owned.min()[a]) ? int(owned.min()[a]) : -1;
    cells.max()[a] = std::isfinite(owned.max()[a]) ? int(owned.max()[a]) - 1 : dims[a];
  }
  IsosurfaceOptions options;
  options.region = cells;
  const Mesh mesh = extractIsosurface(*brick.volume.grid, iso, options);
  triangles = mesh.triangles.size();
  if (mesh.triangles.empty()) return Image(settings.width, settings.height);
  return SurfaceRenderer(mesh).render(camera, settings, colour);
}

/// The layer every rank's rays end in: the nearest surface any rank met, drawn by the rank whose
/// cells it lies in, clear on the others.
void nearestOfAll(Image& layer) {
  std::vector<float> nearest = layer.depth;
  MPI_Allreduce(MPI_IN_PLACE, nearest.data(), int(nearest.size()), MPI_FLOAT, MPI_MIN, MPI_COMM_WORLD);
  for (size_t n = 0; n < nearest.size(); ++n) {
    if (layer.depth[n] != nearest[n]) layer.pixels[n] = Rgba{};
    layer.depth[n] = nearest[n];
  }
}

}  // namespace

void refuseUndistributed(const RenderJob& job, bool turntable) {
  const auto refuse = [](const std::string& what) {
    throw Error(what + " is not distributed: render it in one process (without mpirun), or leave it out");
  };
  if (job.lens) refuse("the lens (its bent rays cross the bricks in no single order)");
  if (job.surfaceIso && job.stereo) refuse("the surface layer with a stereo pair");
  if (!job.brushes.empty()) refuse("a brush stroke");
  if (job.bestViewOf) refuse("the best view");
  if (turntable) refuse("a turntable");
}

RankBrick readRankBrick(const Ranks& ranks, const fs::path& path) {
  RankBrick out;
  ranks.together([&] {
    // Every rank splits the same topology the same way, and keeps its own brick.
    out.volume = readVolumeLazily(path);
    const openvdb::FloatGrid& whole = *out.volume.grid;
    out.split = splitIntoBricks(activeBlockCounts(whole), out.volume.info.dims, ranks.size());
    out.brick = ranks.rank();
    openvdb::CoordBBox active = whole.evalActiveVoxelBoundingBox();
    if (active.empty()) active = openvdb::CoordBBox(openvdb::Coord(0), out.volume.info.dims - openvdb::Coord(1));
    out.worldBounds = worldBoxOf(whole, active);
    openvdb::CoordBBox owned = out.split.bricks[size_t(out.brick)];
    owned.expand(1);  // the ghost voxels its samples' trilinear corners reach
    keepBlocksMeeting(out.volume, owned);
    out.values = sampledValues(*out.volume.grid);
  });
  // The whole volume's values, as one raycaster over all of it would code them.
  float lo = out.values.lo, hi = out.values.hi;
  int integral = out.values.integral ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &lo, 1, MPI_FLOAT, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &hi, 1, MPI_FLOAT, MPI_MAX, MPI_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, &integral, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
  out.values = SampledValues{lo, hi, integral != 0};
  return out;
}

std::optional<Image> renderOnRanks(const Ranks& ranks, const RankBrick& brick, const TransferFunction& tf, RenderJob job,
                                   RankTimes* times) {
  refuseUndistributed(job, false);
  Image frame;
  std::optional<Raycaster> raycaster;
  RankTimes took;  // this rank's own times, before the ranks agree on how the step went
  RenderSettings settings = job.settings;
  settings.brick = brick.split.ownedBox(brick.brick);
  settings.view = job.voxels.view();
  std::optional<Image> layer;  // the surface the rays end in: opaque, so it ends them on its brick
  if (job.surfaceIso) {
    std::uint64_t triangles = 0;
    ranks.together([&] {
      const auto meshing = std::chrono::steady_clock::now();
      const double cpu = cpuMilliseconds();
      const Rgba colour = tf.evaluate(*job.surfaceIso);
      layer = surfacePart(brick, job.camera, settings, *job.surfaceIso, Rgba{colour.r, colour.g, colour.b, 1.0f}, triangles);
      took.renderMs = millisecondsSince(meshing);
      took.renderCpuMs = cpuMilliseconds() - cpu;
    });
    nearestOfAll(*layer);
    MPI_Allreduce(MPI_IN_PLACE, &triangles, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
    if (triangles == 0) throw Error(emptySurfaceMessage(brick.volume.info, *job.surfaceIso));  // on every rank alike
  }
  ranks.together([&] {
    const auto rendering = std::chrono::steady_clock::now();
    const double cpu = cpuMilliseconds();
    if (layer && job.surfaceAlone) {
      frame = *layer;
    } else {
      raycaster.emplace(brick.volume, brick.values);
      raycaster->setTransferFunction(tf);
      settings.behind = layer ? &*layer : nullptr;
      RenderStats stats;
      renderFrame(*raycaster, job.camera, settings, FrameLayout{job.stereo, nullptr}, frame, nullptr, &stats);
      took.samples = stats.samples;
    }
    took.renderMs += millisecondsSince(rendering);
    took.renderCpuMs += cpuMilliseconds() - cpu;
  });
  const openvdb::GridBase& grid = *brick.volume.grid;
  Compositor compositor(frame.width, frame.height, ranks.rank() == 0);
  std::optional<Image> out;
  ranks.together([&] {
    const auto compositing = std::chrono::steady_clock::now();
    if (!job.stereo) {
      compositor.composite(frame, visibilityOrder(brick.split, grid, job.camera));
    } else {
      // Each eye has its own order: the pair is composited once per eye, and each keeps its half.
      const auto [left, right] = stereoEyes(job.camera, *job.stereo);
      Image rightFrame = frame;
      compositor.composite(frame, visibilityOrder(brick.split, grid, left));
      compositor.composite(rightFrame, visibilityOrder(brick.split, grid, right));
      const int leftWidth = frame.width / 2;
      for (int y = 0; y < frame.height; ++y)
        for (int x = leftWidth; x < frame.width; ++x) frame.at(x, y) = rightFrame.at(x, y);
    }
    std::fill(frame.depth.begin(), frame.depth.end(), std::numeric_limits<float>::infinity());
    took.compositeMs = millisecondsSince(compositing);
  });
  if (times) *times = took;
  if (ranks.rank() == 0) out = std::move(frame);
  return out;
}

}  // namespace voxlens
