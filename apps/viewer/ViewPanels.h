/// @file ViewPanels.h
/// @brief The pictures beside the main view, window-free: the second view (on a render thread
/// of its own), the slice, the overview, the snapshots' thumbnails and the last transition's
/// before and after. Each is made again only when what it shows changes. The window shows them
/// as textures; `voxlens serve` sends them to the browser.
#pragma once

#include "FrameRenderer.h"
#include "ViewerSession.h"

#include <functional>
#include <memory>
#include <utility>
#include <vector>

namespace voxlens {

class ViewPanels {
 public:
  /// The overview is rendered here, once: the whole volume from the session's opening view.
  /// `onSecondFrame` is called on the second view's render thread when one of its frames is done.
  ViewPanels(const Volume& volume, const ViewerSession& session, std::function<void()> onSecondFrame = {});

  /// Asks for the second view of the session as it is now (nothing when the view is off).
  void requestSecond(const ViewerSession& session);
  /// Blocks until the second view last asked for is done.
  void waitSecond();
  /// The newest second view, swapped into `image` when it is newer than the last one taken
  /// (keep `image` from call to call: its memory goes back to the render thread).
  bool takeSecond(Image& image);

  /// What update() made again.
  struct Changes {
    bool slice = false, snapshots = false, instants = false;
  };
  /// Brings the slice and the thumbnails up to date with the session.
  Changes update(const ViewerSession& session);

  const Image& overview() const { return overview_; }
  const Image& slice() const { return slice_; }  // empty while the slice view is off
  const std::vector<Image>& snapshots() const { return snapshots_; }
  /// The before and after of the last automatic transition (empty images before there is one).
  const std::pair<Image, Image>& instants() const { return instants_; }

 private:
  Image thumbnail(const ViewerSession& session, const ViewInstance& view);

  const Volume& volume_;
  std::function<void()> onSecondFrame_;
  std::unique_ptr<FrameRenderer> second_;  // made when the second view is first asked for
  std::uint64_t secondRequested_ = 0, secondShown_ = 0;
  Raycaster thumbnails_;
  int thumbnailWidth_, thumbnailHeight_;
  Image overview_, slice_;
  std::string sliceKey_;
  std::vector<Image> snapshots_;
  int snapshotsSerial_ = 0;
  std::pair<Image, Image> instants_;
  int instantsSerial_ = 0;
};

}  // namespace voxlens
