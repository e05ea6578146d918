// The viewer's keys: one table that key events are dispatched through and the help lists.
#include "ViewerSession.h"

#include <algorithm>

namespace voxlens {

const std::vector<ViewerSession::KeyBinding>& ViewerSession::keyBindings() {
  constexpr int ctrl = input::kCtrl;
  static const std::vector<KeyBinding> bindings = {
      {"f1", 0, "show or hide this help (also ?)", [](ViewerSession& s) { s.helpShown_ = !s.helpShown_; }},
      {"?", 0, "show or hide this help", [](ViewerSession& s) { s.helpShown_ = !s.helpShown_; }},
      {"space", 0, "save a snapshot of the view, the lens and the edits", [](ViewerSession& s) { s.takeSnapshot(); }},
      {"escape", 0, "close the lens", [](ViewerSession& s) { s.closeLens(); }},
      {"up", 0, "lens: reach deeper (t_min up 2%)", [](ViewerSession& s) { if (s.lens_) s.lens_->tMin *= 1.02; }},
      {"down", 0, "lens: reach less deep (t_min down 2%)", [](ViewerSession& s) { if (s.lens_) s.lens_->tMin /= 1.02; }},
      {"z", ctrl, "undo the last edit", [](ViewerSession& s) {
         s.message_ = s.edits_.undo() ? "undone" : "nothing to undo";
         s.updateSelectedVoxels();
       }},
      {"y", ctrl, "redo", [](ViewerSession& s) {
         s.message_ = s.edits_.redo() ? "redone" : "nothing to redo";
         s.updateSelectedVoxels();
       }},
      {"l", 0, "lock the camera on the last selected object, or unlock it", [](ViewerSession& s) { s.toggleLock(); }},
      {"s", 0, "slice view through the focus on or off", [](ViewerSession& s) { s.sliceView_ = !s.sliceView_; }},
      {"s", ctrl, "save the main view as a PNG (the window: beside the data, a new name each time; the browser: a download)",
       [](ViewerSession& s) { s.exportRequested_ = true; }},
      {"3", 0, "stereo pair on or off", [](ViewerSession& s) {
         s.stereo_ = !s.stereo_;
         s.message_ = s.stereo_ ? "stereo side by side" : "mono";
       }},
      {"home", 0, "back to the opening view", [](ViewerSession& s) { s.goHome(); }},
      {"delete", 0, "remove the last ruler (or the one being placed)", [](ViewerSession& s) { s.removeLastRuler(); }},
  };
  return bindings;
}

void ViewerSession::act(const input::Key& e) {
  const auto& bindings = keyBindings();
  // Ctrl must be held exactly as the binding says (ctrl+s is not s); shift and alt are
  // ignored, as "?" needs shift on most layouts.
  const auto it = std::find_if(bindings.begin(), bindings.end(), [&](const KeyBinding& b) {
    return b.key == e.name && (e.mods & input::kCtrl) == (b.mods & input::kCtrl);
  });
  if (it != bindings.end()) it->act(*this);
}

const std::vector<std::pair<std::string, std::string>>& ViewerSession::mouseHelp() {
  static const std::vector<std::pair<std::string, std::string>> help = {
      {"left drag", "turn the view (in the second view, unlinked: turn it)"},
      {"middle drag", "pan"},
      {"wheel", "zoom about the pointer; lens tool: its radius (shift: fan-out beta, ctrl: gather alpha)"},
      {"double-click", "what the tool does: select, erase, open the lens"},
      {"click", "ruler tool: a point of a ruler on the visible surface under the pointer"},
      {"shift+click", "probe: mean, sd and range of the values in a sphere about the visible point (radius in the view menu)"},
      {"right drag", "what the tool does: brush, turn the lens axis"},
      {"drop a file", "open it in place of this one (the session is saved first)"},
  };
  return help;
}

}  // namespace voxlens
