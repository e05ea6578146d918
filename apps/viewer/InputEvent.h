/// @file InputEvent.h
/// @brief The viewer's input as typed values: every user action the window, a widget, a replayed
/// script (or, next, a browser) sends a ViewerSession. An action's values are checked when it is
/// made from JSON, so the session receives only well-formed ones. The JSON format of event
/// scripts (--record, --replay) is {"type", "time", "x", "y", "button", "mods", "wheel", "value"}.
#pragma once

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <variant>

namespace voxlens {

/// Restore: a brush whose right drag puts back what the eraser and brushes removed (as Shift does with a brush).
enum class Tool { Navigate, Select, Eraser, RangeBrush, MagicBrush, Restore, Lens, DensityPicker, Ruler };
const char* toolName(Tool tool);
/// The tool of a name toolName() gives; none for another name.
std::optional<Tool> toolNamed(const std::string& name);

/// The actions. Pointer positions are in main-view pixels (x right, y down), or in the second
/// view's own pixels where `inSecondView`.
namespace input {

constexpr int kShift = 1, kCtrl = 2, kAlt = 4;

struct Pointer {
  double x = 0.0, y = 0.0;
  int button = 0;  ///< 0 left, 1 right, 2 middle
  int mods = 0;    ///< kShift | kCtrl | kAlt
  /// A press there starts a drag of an unlinked second view's own camera (its moves and release
  /// are in its pixels too); a double-click there moves an erased object back (eraser tool).
  bool inSecondView = false;
};
/// A left press and release less than kClickPixels apart are a click (ruler points; shift: the probe).
struct Press : Pointer {};
struct Release : Pointer {};
struct Move : Pointer {};
struct DoubleClick : Pointer {};
struct Wheel {
  double x = 0.0, y = 0.0;
  double steps = 0.0;  ///< > 0 away from the user
  int mods = 0;
};
/// A key of ViewerSession::keyBindings() ("space", "escape", "z" with kCtrl, "f1", ...).
struct Key {
  std::string name;
  int mods = 0;
};
struct ChooseTool {
  Tool tool = Tool::Navigate;
};
/// A preset position, reached by an animated transition.
struct Preset {
  double position = 0.0;
};
/// A preset position set at once (dragging along the strip).
struct Blend {
  double position = 0.0;
};
/// The view between the last automatic transition's before (0) and after (1).
struct Instant {
  double u = 1.0;
};
/// The range brush's values, lo <= hi.
struct BrushRange {
  float lo = 0.0f, hi = 0.0f;
};
/// Whether selection and the eraser split touching objects of one density (it grows the last
/// selection or erasure again when it is the last edit).
struct Separate {
  bool on = true;
};
/// The probe's sphere radius, 0.1 to 100 mm.
struct ProbeRadius {
  double mm = 5.0;
};
/// What the second view shows: "off", "erased" or "selected".
struct SecondView {
  std::string shows = "off";
};
/// Whether the second view follows the main camera, or keeps a camera of its own (starting from the main one).
struct LinkSecondView {
  bool linked = true;
};
/// One of ViewerSession::panelNames() shown or hidden.
struct Panel {
  std::string name;
  bool shown = true;
};
struct RestoreSnapshot {
  int index = 0;
};
struct RenameSnapshot {
  int index = 0;
  std::string name;
};
struct ForgetSnapshot {
  int index = 0;
};
/// A file to open instead (the window handles it, as a file dropped on it).
struct Open {
  std::string file;
};

constexpr double kClickPixels = 3.0;

}  // namespace input

using InputAction = std::variant<input::Press, input::Release, input::Move, input::DoubleClick, input::Wheel, input::Key,
                                 input::ChooseTool, input::Preset, input::Blend, input::Instant, input::BrushRange,
                                 input::Separate, input::ProbeRadius, input::SecondView, input::LinkSecondView,
                                 input::Panel, input::RestoreSnapshot, input::RenameSnapshot, input::ForgetSnapshot,
                                 input::Open>;

/// One user action at a time: seconds since the session started.
struct InputEvent {
  double time = 0.0;
  InputAction action;

  nlohmann::json toJson() const;
  /// @throw Error naming `what` for malformed events: an unknown type, a missing or ill-typed
  /// field, a value out of its range.
  static InputEvent fromJson(const nlohmann::json& j, const std::string& what);
};

}  // namespace voxlens
