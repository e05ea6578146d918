#include <voxlens/distributed/Distributed.h>

#include <IceT.h>
#include <IceTMPI.h>
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <functional>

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
/// it, as in one process). Its frames' depths are this rank's own until nearestOfAll().
Mesh surfacePart(const RankBrick& brick, float iso) {
  const openvdb::BBoxd owned = brick.split.ownedBox(brick.brick);
  const openvdb::Coord dims = brick.volume.info.dims;
  openvdb::CoordBBox cells;
  for (int a = 0; a < 3; ++a) {
    cells.min()[a] = std::isfinite(owned.min()[a]) ? int(owned.min()[a]) : -1;
    cells.max()[a] = std::isfinite(owned.max()[a]) ? int(owned.max()[a]) - 1 : dims[a];
  }
  IsosurfaceOptions options;
  options.region = cells;
  return extractIsosurface(*brick.volume.grid, iso, options);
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

/// The opacity each of this brick's rays starts with in its second march: the opacity in front
/// of it (the bricks before `position` in the view's order, from an exclusive product scan of
/// the bricks' transmittances), where one ray through every brick would have ended in or before
/// this brick (early termination at `termination`); 1 (nothing to march again) where the
/// brick's own frame is already that ray's part.
std::vector<float> startOpacities(const Image& image, int position, float termination) {
  MPI_Comm ordered;
  MPI_Comm_split(MPI_COMM_WORLD, 0, position, &ordered);
  const size_t n = image.pixels.size();
  std::vector<float> clear(n), front(n, 1.0f);
  for (size_t i = 0; i < n; ++i) clear[i] = 1.0f - image.pixels[i].a;
  MPI_Exscan(clear.data(), front.data(), int(n), MPI_FLOAT, MPI_PROD, ordered);
  MPI_Comm_free(&ordered);
  if (position == 0) std::fill(front.begin(), front.end(), 1.0f);  // Exscan leaves the first rank's undefined
  std::vector<float> start(n, 1.0f);
  for (size_t i = 0; i < n; ++i) {
    const float a = image.pixels[i].a;
    const bool endsBefore = front[i] <= 1.0f - termination;
    const bool endsHere = front[i] < 1.0f && 1.0f - front[i] * (1.0f - a) >= termination;
    if (endsBefore || endsHere) start[i] = 1.0f - front[i];
  }
  return start;
}

/// A pixel of a march that started at opacity `start` as the brick's own part: what it added.
Rgba ownPart(const Rgba& p, float start) {
  const float clear = 1.0f - start;
  if (clear <= 0.0f || p.a <= start) return Rgba{};
  return Rgba{p.r / clear, p.g / clear, p.b / clear, (p.a - start) / clear};
}

}  // namespace

void refuseUndistributed(const RenderJob& job, bool turntable) {
  const auto refuse = [](const std::string& what) {
    throw Error(what + " is not distributed: render it in one process (without mpirun), or leave it out");
  };
  if (job.lens) refuse("the lens (its bent rays cross the bricks in no single order)");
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
  RankTimes took;  // this rank's own times, before the ranks agree on how the step went
  RenderSettings settings = job.settings;
  settings.brick = brick.split.ownedBox(brick.brick);
  settings.view = job.voxels.view();
  // The views the frame is made of: itself, or a stereo pair's eyes side by side, each eye
  // composited in its own visibility order.
  struct View {
    Camera camera;
    int x0, width;
  };
  std::vector<View> views{{job.camera, 0, settings.width}};
  if (job.stereo) {
    const auto [left, right] = stereoEyes(job.camera, *job.stereo);
    views = {{left, 0, settings.width / 2}, {right, settings.width / 2, settings.width - settings.width / 2}};
  }
  // The surface the rays end in: opaque, so it ends them on the brick that holds it.
  std::optional<Mesh> mesh;
  std::unique_ptr<SurfaceRenderer> surface;
  Rgba surfaceColour;
  if (job.surfaceIso) {
    std::uint64_t triangles = 0;
    ranks.together([&] {
      const auto meshing = std::chrono::steady_clock::now();
      const double cpu = cpuMilliseconds();
      const Rgba colour = tf.evaluate(*job.surfaceIso);
      surfaceColour = Rgba{colour.r, colour.g, colour.b, 1.0f};
      mesh = surfacePart(brick, *job.surfaceIso);
      triangles = mesh->triangles.size();
      if (triangles) surface = std::make_unique<SurfaceRenderer>(*mesh);
      took.renderMs = millisecondsSince(meshing);
      took.renderCpuMs = cpuMilliseconds() - cpu;
    });
    MPI_Allreduce(MPI_IN_PLACE, &triangles, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
    if (triangles == 0) throw Error(emptySurfaceMessage(brick.volume.info, *job.surfaceIso));  // on every rank alike
  }
  std::optional<Raycaster> raycaster;
  if (!(mesh && job.surfaceAlone))
    ranks.together([&] {
      const auto making = std::chrono::steady_clock::now();
      const double cpu = cpuMilliseconds();
      raycaster.emplace(brick.volume, brick.values);
      raycaster->setTransferFunction(tf);
      took.renderMs += millisecondsSince(making);
      took.renderCpuMs += cpuMilliseconds() - cpu;
    });
  Image frame(settings.width, settings.height);
  for (const View& view : views) {
    RenderSettings eye = settings;
    eye.width = view.width;
    const std::vector<int> order = visibilityOrder(brick.split, *brick.volume.grid, view.camera);
    const int position = int(std::find(order.begin(), order.end(), brick.brick) - order.begin());
    Image image;
    const auto timed = [&](const std::function<void()>& step) {
      ranks.together([&] {
        const auto started = std::chrono::steady_clock::now();
        const double cpu = cpuMilliseconds();
        step();
        took.renderMs += millisecondsSince(started);
        took.renderCpuMs += cpuMilliseconds() - cpu;
      });
    };
    std::optional<Image> layer;
    if (mesh) {
      timed([&] { layer = surface ? surface->render(view.camera, eye, surfaceColour) : Image(eye.width, eye.height); });
      nearestOfAll(*layer);
      eye.behind = &*layer;
    }
    timed([&] {
      RenderStats stats;
      if (raycaster) raycaster->render(view.camera, eye, image, nullptr, &stats);
      else image = *layer;
      took.samples += stats.samples;
    });
    if (raycaster) {
      // Each brick ended its rays at its own opacity; they end where one ray through every
      // brick would have, once each brick knows the opacity in front of it.
      const std::vector<float> start = startOpacities(image, position, eye.earlyTermination);
      timed([&] {
        if (std::none_of(start.begin(), start.end(), [](float a) { return a < 1.0f; })) return;
        RenderSettings again = eye;
        again.startOpacity = &start;
        RenderStats stats;
        Image ended;
        raycaster->render(view.camera, again, ended, nullptr, &stats);
        took.samples += stats.samples;
        for (size_t n = 0; n < start.size(); ++n)
          if (start[n] < 1.0f) image.pixels[n] = ownPart(ended.pixels[n], start[n]);
      });
    }
    ranks.together([&] {
      const auto compositing = std::chrono::steady_clock::now();
      Compositor(image.width, image.height, ranks.rank() == 0).composite(image, order);
      for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x) frame.at(view.x0 + x, y) = image.at(x, y);
      took.compositeMs += millisecondsSince(compositing);
    });
  }
  if (times) *times = took;
  std::optional<Image> out;
  if (ranks.rank() == 0) out = std::move(frame);
  return out;
}

}  // namespace voxlens
