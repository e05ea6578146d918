/// @file FrameRenderer.h
/// @brief The viewer's render thread: it renders the newest frame request with its own raycaster
/// over the session's grid, keeping that raycaster's skip map, masks and block values warm
/// until the transfer function changes. Window-free, so that the viewer benchmark times the
/// window's own path.
#pragma once

#include <voxlens/render/Raycaster.h>
#include <voxlens/render/RenderJob.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

namespace voxlens {

class ViewerSession;

/// What one frame shows, handed to the render thread.
struct FrameRequest {
  Camera camera;
  RenderSettings settings;
  TransferFunction tf;
  openvdb::MaskGrid::ConstPtr removed;  // keeps settings.view.mask alive
  openvdb::MaskGrid::ConstPtr grey;     // keeps settings.grey alive
  std::optional<StereoPair> stereo;     // a side-by-side pair within the frame's size
  std::uint64_t serial = 0;
};

/// The main view's request for a session at a resolution scale.
FrameRequest mainViewRequest(const ViewerSession& session, double scale);

/// The resolution scale of frames while the view moves: the fraction of each side that renders
/// in about 66 ms (15 frames/s) at the measured cost per pixel (0.5 before anything is measured), in [0.1, 1].
double interactiveScale(double msPerPixel, int width, int height);

/// Renders the latest request on its own thread with its own raycaster over the same grid.
class FrameRenderer {
 public:
  /// `onFrame` is called on the render thread after each frame is finished (a server's worker
  /// wakes on it to send the frame at once, rather than find it at its next look).
  explicit FrameRenderer(const Volume& volume, std::function<void()> onFrame = {});
  ~FrameRenderer();
  FrameRenderer(const FrameRenderer&) = delete;
  FrameRenderer& operator=(const FrameRenderer&) = delete;

  /// Replaces any request not yet started. A full-resolution request also cancels a reduced one
  /// in progress: once the view rests, its full frame should not wait for a stale preview.
  void request(FrameRequest r);
  /// The newest finished frame, if it is newer than `serial`, swapped into `image` (no copy: the
  /// memory `image` held goes back to the render thread, so keep it from call to call).
  bool take(std::uint64_t& serial, Image& image, double& milliseconds, double& scale);
  /// Blocks until the frame of `serial` (or a newer one) is done.
  void wait(std::uint64_t serial);
  /// Transfer functions the raycaster was given: only when a request's differs from the last.
  std::uint64_t transferFunctionChanges() const { return tfChanges_; }

 private:
  void loop();

  Raycaster raycaster_;
  std::function<void()> onFrame_;
  std::optional<TransferFunction> tf_;  // the raycaster's, once it has one
  std::atomic<std::uint64_t> tfChanges_{0};
  std::mutex mutex_;
  std::condition_variable wake_, finished_;
  std::optional<FrameRequest> pending_;
  std::atomic<bool> cancel_{false};
  double renderingScale_ = 1.0;  // of the frame in progress (1 when none)
  Image done_, back_;  // the last finished frame, and the one being rendered (their memory is reused)
  std::uint64_t doneSerial_ = 0;  // 0: no frame yet
  double doneMs_ = 0.0, doneScale_ = 1.0;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace voxlens
