/// @file RenderJob.h
/// @brief `voxlens render` as one library call, shared by the CLI, the viewer's render thread and
/// Python, so that each renders the same frame of the same view:
/// - renderFrame(): one frame, mono or a stereo pair, of the volume alone, drawn into an
///   isosurface, or of the isosurface alone;
/// - RenderView: the job around it. Brush strokes are applied in order, the camera moves to the
///   viewpoint that best shows a selection, the lens is given or chosen from the data, and then
///   the view's frame or a turntable of it is rendered.
#pragma once

#include <voxlens/render/Editing.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/Surface.h>
#include <voxlens/sparse/Progress.h>
#include <voxlens/sparse/Selection.h>
#include <voxlens/sparse/Volume.h>

#include <atomic>
#include <memory>
#include <optional>
#include <vector>

namespace voxlens {

/// A stereo pair side by side within the frame's width x height, as the viewer's window and
/// side-by-side displays show it: each eye is half the width, its camera shifted sideways by
/// half the separation.
struct StereoPair {
  double eyeSeparation = 0.0;  ///< world units (mm); 0: 1/30 of the camera's distance
};

/// The cameras of a pair's left and right eyes; the left eye takes the first width / 2 pixels.
std::pair<Camera, Camera> stereoEyes(const Camera& camera, const StereoPair& pair);

/// An isosurface the frame draws (ray-traced with Embree): the volume is drawn into it, its rays
/// ending at the opaque surface, or the surface is drawn alone.
struct SurfaceLayer {
  const SurfaceRenderer& surface;
  Rgba colour;  ///< opaque; the transfer function's colour at the iso-value
  bool alone = false;
};

/// What one frame composes besides the volume.
struct FrameLayout {
  std::optional<StereoPair> stereo;
  const SurfaceLayer* surface = nullptr;
};

/// @brief One frame into `image` (its memory reused when it has the frame's size). A set cancel
/// flag stops the work between tiles (stats->cancelled); stats sum both eyes of a pair.
/// @throw Error as Raycaster::render, and for the lens with a stereo pair or a surface (the lens
/// is placed in the pixels of one mono volume view).
void renderFrame(const Raycaster& raycaster, const Camera& camera, const RenderSettings& settings,
                 const FrameLayout& layout, Image& image, const std::atomic<bool>* cancel = nullptr,
                 RenderStats* stats = nullptr);

/// The lens a job asks for.
struct LensRequest {
  /// Centre, radius, alpha and local effects; beta and t_min too unless automatic. Its rotations
  /// are set from the turns below, in the frame of the camera the job renders from.
  LensParams params;
  bool automatic = false;  ///< choose t_min and beta from the data at the centre (autoLens)
  /// Turns of the fan about the focus point and of the local light: azimuth and elevation in
  /// degrees, about the view's up and then its right axis.
  openvdb::Vec2d axisTurn{0.0, 0.0}, lightTurn{0.0, 0.0};
  std::optional<double> animationSeconds;  ///< render the lens this far into its opening animation
  double animationDuration = 0.8;          ///< seconds the opening animation lasts
  /// The fan's turn as a rotation (a viewer's LensParams::axisRotation), in place of axisTurn.
  std::optional<openvdb::math::Quatd> axisRotation;
};

/// Everything `voxlens render` is asked for.
struct RenderJob {
  Camera camera;
  /// Size (of the whole frame, a stereo pair included), sampling and shading. The job sets the
  /// view's voxels and the lens itself.
  RenderSettings settings;
  ViewedVoxels voxels;  ///< hidden and kept alone; brush strokes add to or take from the hidden
  std::vector<BrushStroke> brushes;  ///< applied in order, each to the view the ones before left
  openvdb::MaskGrid::ConstPtr bestViewOf;  ///< a selection: render from the viewpoint that shows it best
  std::optional<LensRequest> lens;
  std::optional<StereoPair> stereo;
  std::optional<float> surfaceIso;  ///< also draw the isosurface at this value
  bool surfaceAlone = false;        ///< draw the isosurface alone
};

/// What one brush stroke of a job changed.
struct BrushResult {
  BrushMode mode;
  openvdb::Index64 voxels;  ///< removed (range, magic) or put back (restore)
};

/// The viewpoint a job moved to, and how much the job's own camera showed.
struct BestViewResult {
  Viewpoint best;
  std::uint64_t pixelsFromGivenView = 0;
  int resolution = 64;  ///< of the ranking's first-hit pass (resolution^2 pixels)
};

/// Where a frame was rendered from: its camera, and its lens before the animation moment.
struct FrameView {
  Camera camera;
  std::optional<LensParams> openedLens;
};

/// A render job made ready: its edits applied, its camera and lens chosen, its surface meshed.
class RenderView {
 public:
  /// @param raycaster made from `volume`, with the transfer function to render under.
  /// @param progress hears the best view's ranking (what it throws ends the job).
  /// @throw Error for bad settings, a brush with voxels kept alone, a lens with stereo or a
  /// surface, an empty surface, and what the steps throw.
  RenderView(const Volume& volume, const Raycaster& raycaster, RenderJob job, const Progress& progress = {});
  ~RenderView();

  const Camera& camera() const { return camera_; }
  /// The lens the frame is rendered with (automatic parameters chosen, at its animation moment).
  const std::optional<LensParams>& lens() const { return settings_.lens; }
  /// The lens before its animation moment.
  const std::optional<LensParams>& openedLens() const { return openedLens_; }
  const std::vector<BrushResult>& brushResults() const { return brushResults_; }
  const std::optional<BestViewResult>& bestView() const { return bestView_; }
  /// The view's voxels after the brush strokes.
  const ViewedVoxels& voxels() const { return job_.voxels; }

  /// The view's frame.
  Image frame() const;
  /// Frame k of a full turn in `count` views about the volume's centre and the view's vertical
  /// (the world axis nearest its up). An automatic lens is chosen anew for each view; a view
  /// whose centre ray meets nothing keeps the lens of the frame rendered before it, so render
  /// the frames in order. `seen`, when given, receives where the frame was rendered from.
  Image turntableFrame(int k, int count, FrameView* seen = nullptr);

 private:
  Image frameAt(const Camera& camera, const RenderSettings& settings) const;

  const Raycaster& raycaster_;
  RenderJob job_;
  Camera camera_;
  RenderSettings settings_;
  std::optional<LensParams> openedLens_;
  std::vector<BrushResult> brushResults_;
  std::optional<BestViewResult> bestView_;
  std::optional<Mesh> mesh_;
  std::unique_ptr<SurfaceRenderer> surface_;
  std::optional<SurfaceLayer> layer_;
  std::optional<openvdb::Vec3d> turnCentre_;  // the centre of the volume's bounds, found on the first turn
  std::optional<LensParams> turnOpenedLens_;  // the lens the last turntable frame opened
};

}  // namespace voxlens
