/// @file ViewerSession.h
/// @brief What the lens viewer knows and does, without a window: the volume, the camera, the
/// transfer-function preset, the tool, selections and erased voxels (undoable), the lens and
/// its animation, snapshots, and the status line. Every user action arrives as a typed
/// InputEvent (InputEvent.h), from the window or from a recorded script, so a replay reproduces a session exactly.
#pragma once

#include "InputEvent.h"

#include <voxlens/render/Camera.h>
#include <voxlens/render/Editing.h>
#include <voxlens/render/Lens.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/sparse/Selection.h>
#include <voxlens/sparse/Volume.h>

#include <nlohmann/json.hpp>

#include <optional>
#include <utility>
#include <string>
#include <vector>

namespace voxlens {

/// A view the camera and the preset make: the before and after of an automatic transition.
struct ViewInstance {
  Camera camera;
  double preset = 2.0;
};

/// The camera u of the way from a to b (target, distance and pan linearly, orientation by slerp).
Camera cameraBetween(const Camera& a, const Camera& b, double u);

/// A distance between two points picked on visible surfaces (world mm).
struct Ruler {
  openvdb::Vec3d a, b;
  double lengthMm() const { return (b - a).length(); }
};

/// The values in a sphere about a picked point (world mm).
struct Probe {
  openvdb::Vec3d centre;
  double radiusMm = 0.0;
  SelectionFacts facts;
};

/// A saved view: everything that sets what the main view shows.
struct Snapshot {
  std::string name;
  Camera camera;
  double preset = 2.0;
  std::optional<LensParams> lens;
  EditState edits;
  std::vector<Ruler> rulers;
};

/// A file as the viewer opens it: a .vdb read as it is, any other scan ingested (its warnings on stderr).
/// @throw Error naming the file.
Volume openForViewing(const std::filesystem::path& file);

class ViewerSession {
 public:
  /// `view`: the opening patient view (Camera::opening; "" for the volume's default).
  ViewerSession(Volume volume, int width, int height, const std::string& view = "");
  // The raycaster refers to the session's own volume: a session stays where it was made.
  ViewerSession(const ViewerSession&) = delete;
  ViewerSession& operator=(const ViewerSession&) = delete;

  void handle(const InputEvent& event);
  /// Moves animations (preset transitions, the lens opening or closing, snapshot restores) to `now`.
  void advance(double now);
  bool animating() const;
  /// Whether the user is dragging (frames render at reduced resolution meanwhile).
  bool dragging() const { return drag_.has_value(); }

  /// The frame for the current state: camera, transfer function and settings to render with.
  const Camera& camera() const { return camera_; }
  double presetPosition() const { return preset_; }
  TransferFunction transferFunction() const { return transferFunctionAt(preset_); }
  TransferFunction transferFunctionAt(double preset) const { return presets_.at(preset); }
  RenderSettings settings(double resolutionScale = 1.0) const;
  /// The second view (a third of the main view's size, same camera): the erased voxels alone or
  /// the selections alone; none when it is off.
  std::optional<RenderSettings> secondSettings() const;
  /// The mask the second view's settings point to (keep it while they are in use).
  openvdb::MaskGrid::ConstPtr secondMask() const;
  /// The second view's camera: the main one while linked.
  const Camera& secondCamera() const { return secondCamera_ ? *secondCamera_ : camera_; }
  bool secondLinked() const { return !secondCamera_; }
  /// The union of the selections, which the main view's settings draw in grey (keep it while
  /// they are in use).
  openvdb::MaskGrid::ConstPtr selectedVoxels() const { return selectedVoxels_; }
  const std::string& secondView() const { return secondView_; }
  /// Side-by-side stereo (each eye half the view's width, eyes 1/30 of the distance apart).
  bool stereo() const { return stereo_; }
  /// The 2D slice view: on or off, and its plane, through the lens' focus point across the lens
  /// axis when the lens is open, else through the camera's target across the view direction.
  bool sliceView() const { return sliceView_; }
  /// The panels around the main view that can be hidden, and whether one is shown (all are at first).
  static const std::vector<std::string>& panelNames();
  bool panelShown(const std::string& name) const;
  /// The before and after of the last automatic transition (best viewpoint, preset, snapshot),
  /// and a serial number that changes with them.
  const std::optional<std::pair<ViewInstance, ViewInstance>>& instances() const { return instances_; }
  int instancesSerial() const { return instancesSerial_; }
  std::pair<openvdb::Vec3d, openvdb::Vec3d> slicePlane() const;
  /// The object the camera is locked on (its world bounds): the rotation centre, framed in red.
  const std::optional<openvdb::BBoxd>& locked() const { return locked_; }
  const Raycaster& raycaster() const { return raycaster_; }
  Raycaster& raycaster() { return raycaster_; }

  Tool tool() const { return tool_; }
  /// A key the session handles: its name as key events carry it, the modifiers it needs (kCtrl,
  /// ...), what it does, and the doing. key events go through this table, and the help lists it.
  struct KeyBinding {
    std::string key;
    int mods = 0;
    std::string does;
    void (*act)(ViewerSession&);
  };
  static const std::vector<KeyBinding>& keyBindings();
  /// Each tool's name (as tool events and the toolbar carry it) and what it does, in toolbar order.
  static std::vector<std::pair<std::string, std::string>> toolHelp();
  /// What the mouse does in the main view under every tool, for the help.
  static const std::vector<std::pair<std::string, std::string>>& mouseHelp();
  /// The help overlay (F1 or ?): every tool, key and mouse action.
  bool helpShown() const { return helpShown_; }
  /// Whether Ctrl+S asked for the main view as a PNG since the last call (the window writes it,
  /// at full resolution, beside the data).
  bool takeExportRequest() { return std::exchange(exportRequested_, false); }
  const EditSession& edits() const { return edits_; }
  const std::vector<Snapshot>& snapshots() const { return snapshots_; }
  /// Changes with every snapshot taken, renamed or deleted (for the window's thumbnails).
  int snapshotsSerial() const { return snapshotsSerial_; }
  const std::optional<LensParams>& lens() const { return lens_; }
  std::pair<float, float> brushRange() const { return brushRange_; }
  /// The rulers measured, and the first point of the one being placed.
  const std::vector<Ruler>& rulers() const { return rulers_; }
  const std::optional<openvdb::Vec3d>& rulerStart() const { return rulerStart_; }
  /// The last probe (shift+click), and the radius the next one takes.
  const std::optional<Probe>& probe() const { return probe_; }
  double probeRadius() const { return probeRadius_; }
  /// Whether selection and the eraser split touching objects of one density (erosion).
  bool separating() const { return separating_; }
  const std::string& status() const { return status_; }
  const std::string& message() const { return message_; }
  /// Puts a message in the status line (the window's own news: a file it cannot open).
  void say(std::string message) { message_ = std::move(message); }
  /// Names of the preset strip's entries (the modality's presets: ModalityPresets).
  const std::vector<std::string>& presetNames() const { return presets_.names(); }
  const VolumeInfo& info() const { return volume_.info; }

  /// The state tests and the session file read: tool, camera, preset, lens, selections, erased
  /// voxel count, snapshots.
  nlohmann::json state() const;
  /// state() without what only the status line shows (pointer readout, messages): what a frame
  /// and a saved session depend on, so hovering neither re-renders nor re-saves.
  std::string viewKey() const;
  /// Where the before/after slider stands (1 right after a transition).
  double instantPosition() const { return instantPosition_; }

  /// @brief Sessions beside the data: `<scan>.voxlens.json` (camera, preset, tool, lens, second
  /// view, brush range, selections, snapshots, and the scan's size and time to recognise it) and
  /// `<scan>.voxlens-masks.vdb` (erased voxels and selections). Both are written atomically; the
  /// scan itself is never written. A named session (one of `voxlens serve`'s clients) is
  /// `<scan>.voxlens-NAME.json` and `<scan>.voxlens-NAME-masks.vdb`.
  void saveSession(const std::filesystem::path& scan, const std::string& name = "") const;
  /// Restores a session saved for this scan. Returns false (and says why in message()) when
  /// there is none, or it was saved for another version of the scan; throws nothing for those.
  bool restoreSession(const std::filesystem::path& scan, const std::string& name = "");
  static std::filesystem::path sessionPath(const std::filesystem::path& scan, const std::string& name = "");

 private:
  // What each action does (handle).
  void act(const input::Press& e);
  void act(const input::Release& e);
  void act(const input::Move& e);
  void act(const input::DoubleClick& e);
  void act(const input::Wheel& e);
  void act(const input::Key& e);  // ViewerKeys.cpp
  void act(const input::ChooseTool& e);
  void act(const input::Preset& e);
  void act(const input::Blend& e);
  void act(const input::Instant& e);
  void act(const input::BrushRange& e);
  void act(const input::Separate& e);
  void act(const input::ProbeRadius& e);
  void act(const input::SecondView& e);
  void act(const input::LinkSecondView& e);
  void act(const input::Panel& e);
  void act(const input::RestoreSnapshot& e);
  void act(const input::RenameSnapshot& e);
  void act(const input::ForgetSnapshot& e);
  void act(const input::Open&) {}  // the window opens files
  // What keys do (keyBindings).
  void takeSnapshot();
  void closeLens();
  void toggleLock();
  void goHome();
  void pickUnder(double x, double y);
  void openLens(double x, double y, double now);
  void finishStroke();
  void moveBack(double x, double y);
  // Measuring (ViewerMeasure.cpp): a click places a ruler point or, with shift, probes.
  void click(double x, double y, int mods);
  void placeRulerPoint(double x, double y);
  void probeAt(double x, double y);
  void removeLastRuler();
  // Selection and erasure grow the object under a pixel; the last one is kept to grow again
  // when separation is switched.
  void growAt(double x, double y, const Camera& camera, Tool tool);
  void setSeparating(bool on);

  Volume volume_;
  Raycaster raycaster_;
  ModalityPresets presets_;
  int width_, height_;
  Camera camera_, home_;
  double preset_ = 2.0;
  Tool tool_ = Tool::Navigate;
  EditSession edits_;
  std::optional<LensParams> lens_;
  std::vector<Snapshot> snapshots_;
  int snapshotsSerial_ = 0;
  /// The index when there is such a snapshot. @throw Error naming the action otherwise.
  std::size_t snapshotAt(int index, const std::string& action) const;
  std::string status_, message_;

  struct Drag {
    int button;
    int mods;
    double x, y;
    double pressX, pressY;
    bool inSecond = false;  // turns the second view's own camera
  };
  std::optional<Drag> drag_;
  std::optional<BrushStroke> stroke_;  // the dabs of a brush drag, applied when it ends
  std::pair<float, float> brushRange_;
  std::string secondView_ = "off";
  std::vector<Ruler> rulers_;
  std::optional<openvdb::Vec3d> rulerStart_;
  openvdb::Vec2d rulerStartPixel_{0.0, 0.0};
  std::optional<Probe> probe_;
  double probeRadius_ = 5.0;
  bool separating_ = true;
  struct Growth {
    double x, y;
    Camera camera;
    Tool tool;
    EditState after;  // the edit state it made: it is the last edit while this is current
  };
  std::optional<Growth> lastGrowth_;
  bool helpShown_ = false;
  bool exportRequested_ = false;
  std::optional<Camera> secondCamera_;     // none: linked to camera_
  std::vector<std::string> hiddenPanels_;  // sorted
  bool stereo_ = false, sliceView_ = false;
  std::optional<openvdb::BBoxd> locked_;
  std::optional<std::pair<ViewInstance, ViewInstance>> instances_;
  int instancesSerial_ = 0;
  double instantPosition_ = 1.0;
  void startCameraTransition(const Camera& to, double duration);
  void startPresetTransition(double to, double duration);
  void recordInstances(const ViewInstance& after);
  openvdb::MaskGrid::Ptr selectedVoxels_;  // the union of the selections: drawn grey, and the second view
  void updateSelectedVoxels();

  // Animations run from a start state to an end state over a duration, eased.
  struct PresetTransition { double from, to, start, duration; };
  std::optional<PresetTransition> presetTransition_;
  struct LensAnimation { LensParams target; double start; bool closing; };
  std::optional<LensAnimation> lensAnimation_;
  struct CameraTransition { Camera from, to; double start, duration; };
  std::optional<CameraTransition> cameraTransition_;
  double now_ = 0.0;
};

/// Writes JSON (with a final newline) atomically; `what` names it in the error.
void writeJsonFile(const std::filesystem::path& path, const nlohmann::json& j, const std::string& what);

/// The replay script: {"events": [...]} or a bare list. @throw Error naming the file.
std::vector<InputEvent> loadEvents(const std::filesystem::path& path);
void saveEvents(const std::vector<InputEvent>& events, const std::filesystem::path& path);

}  // namespace voxlens
