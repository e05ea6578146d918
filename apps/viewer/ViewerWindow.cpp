// The viewer's window: input becomes InputEvents for the session (or comes from a replay), the
// frame is rendered on a background thread at reduced resolution while the user drags and at
// full resolution once idle, and ImGui draws the few widgets around the main view.
#include "ViewerWindow.h"

#include "FrameRenderer.h"
#include "ViewerSession.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/render/Image.h>
#include <voxlens/render/Slice.h>

#include <GLFW/glfw3.h>
#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <cstdio>
#include <mutex>

namespace voxlens {

namespace fs = std::filesystem;

namespace {

constexpr int kToolbarHeight = 34, kStatusHeight = 26;
constexpr double kDoubleClickSeconds = 0.3, kIdleSeconds = 0.15, kInteractiveFrameMs = 66.0;  // 15 frames/s while the view moves

}  // namespace

double interactiveScale(double msPerPixel, int width, int height) {
  if (!(msPerPixel > 0.0)) return 0.5;
  const double fullMs = msPerPixel * double(width) * double(height);
  return std::clamp(std::sqrt(kInteractiveFrameMs / fullMs), 0.1, 1.0);
}

namespace {

/// The scan a path names: itself, or for a session file the scan it was saved for.
fs::path scanOf(const fs::path& file) {
  const std::string name = file.filename().string();
  const std::string suffix = ".voxlens.json";
  if (name.size() <= suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return file;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(readTextFile(file, "session"));
  } catch (const nlohmann::json::exception& e) {
    throw errorAbout(file.string(), std::string("not a readable session: ") + e.what());
  }
  if (!j.contains("scan") || !j["scan"].contains("path")) throw errorAbout(file.string(), "not a voxlens session (no scan path)");
  const fs::path scan = j["scan"]["path"].get<std::string>();
  std::error_code ec;
  if (!fs::exists(scan, ec)) throw errorAbout(file.string(), "its scan " + scan.string() + " is missing");
  return scan;
}

Volume openVolume(const fs::path& file) {
  std::string ext = file.extension().string();
  if (ext == ".vdb") return readVolume(file);
  return ingest(readScan({file}, {}));
}

/// An OpenGL texture holding a frame composited over black.
struct FrameTexture {
  GLuint id = 0;
  int width = 0, height = 0;
  FrameTexture() = default;
  FrameTexture(const FrameTexture&) = delete;
  FrameTexture& operator=(const FrameTexture&) = delete;
  ~FrameTexture() {
    if (id) glDeleteTextures(1, &id);
  }
  void upload(const Image& image) {
    std::vector<unsigned char> rgba(size_t(image.width) * size_t(image.height) * 4);
    for (size_t i = 0; i < image.pixels.size(); ++i) {
      const Rgba& p = image.pixels[i];  // premultiplied: over black is the colour itself
      rgba[4 * i + 0] = (unsigned char)std::lround(std::clamp(p.r, 0.0f, 1.0f) * 255.0f);
      rgba[4 * i + 1] = (unsigned char)std::lround(std::clamp(p.g, 0.0f, 1.0f) * 255.0f);
      rgba[4 * i + 2] = (unsigned char)std::lround(std::clamp(p.b, 0.0f, 1.0f) * 255.0f);
      rgba[4 * i + 3] = 255;
    }
    if (!id) glGenTextures(1, &id);
    glBindTexture(GL_TEXTURE_2D, id);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA, image.width, image.height, 0, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
    width = image.width;
    height = image.height;
  }
  ImTextureID handle() const { return (ImTextureID)(intptr_t)id; }
};

/// The window's framebuffer as an image (for --screenshot).
Image readFramebuffer(int width, int height) {
  std::vector<unsigned char> rgb(size_t(width) * size_t(height) * 3);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());
  Image image(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const unsigned char* p = &rgb[(size_t(height - 1 - y) * size_t(width) + size_t(x)) * 3];
      image.at(x, y) = Rgba{p[0] / 255.0f, p[1] / 255.0f, p[2] / 255.0f, 1.0f};
    }
  return image;
}

/// Everything the GLFW callbacks need.
struct WindowInput {
  ViewerSession* session = nullptr;
  std::vector<InputEvent>* recorded = nullptr;
  std::chrono::steady_clock::time_point start;
  double lastPressTime = -1.0, lastPressX = 0.0, lastPressY = 0.0;
  double lastInput = 0.0;
  // When the view counts as resting: a while after most input (wheel ticks and pauses in a drag
  // come in bursts), at once when a button is released.
  double restsAt = 0.0;
  double x = 0.0, y = 0.0;
  int mods = 0;

  bool secondDrag = false;  // a drag that started in an unlinked second view: it turns that view's camera
  bool replaying = false;  // a replay's result must not depend on where the pointer happens to be
  fs::path dropped;        // a file dropped on the window, to open next

  double now() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  void send(InputEvent e) {
    if (replaying) return;
    e.time = now();
    lastInput = e.time;
    restsAt = e.type == "release" ? e.time : e.time + kIdleSeconds;
    try {
      session->handle(e);
    } catch (const Error&) {
      // A refused action (an unknown snapshot, a tool name) leaves the session as it was.
    }
    if (recorded) recorded->push_back(e);
  }
  /// What a widget does: an event of a type with a value.
  void send(const std::string& type, const std::string& value) {
    InputEvent e;
    e.type = type;
    e.value = value;
    send(std::move(e));
  }
};

int modsOf(int glfwMods) {
  return (glfwMods & GLFW_MOD_SHIFT ? InputEvent::kShift : 0) | (glfwMods & GLFW_MOD_CONTROL ? InputEvent::kCtrl : 0) |
         (glfwMods & GLFW_MOD_ALT ? InputEvent::kAlt : 0);
}

WindowInput& inputOf(GLFWwindow* window) { return *static_cast<WindowInput*>(glfwGetWindowUserPointer(window)); }

/// Whether the pointer is over the second view (top right, a third of the main view), and the
/// pointer in its pixels.
bool secondViewPixel(GLFWwindow* w, const WindowInput& in, double& x, double& y) {
  int width = 0, height = 0;
  glfwGetWindowSize(w, &width, &height);
  height -= kToolbarHeight + kStatusHeight;
  const double left = width - width / 3 - 6.0, top = 6.0;
  x = in.x - left;
  y = in.y - top;
  return in.session->secondView() != "off" && x >= 0 && x < width / 3 && y >= 0 && y < height / 3;
}


/// <scan>.view-N.png beside the scan, N the first number not taken.
fs::path freshExportPath(const fs::path& scan) {
  for (int n = 1;; ++n) {
    const fs::path candidate = scan.parent_path() / (scan.filename().string() + ".view-" + std::to_string(n) + ".png");
    std::error_code ec;
    if (!fs::exists(candidate, ec)) return candidate;
  }
}

/// The GLFW keys of the key names ViewerSession::keyBindings() uses; a name not here (as "?")
/// comes as the character it types.
const std::map<std::string, int> kGlfwKeyOfName = {
    {"f1", GLFW_KEY_F1},     {"space", GLFW_KEY_SPACE}, {"escape", GLFW_KEY_ESCAPE}, {"up", GLFW_KEY_UP},
    {"down", GLFW_KEY_DOWN}, {"z", GLFW_KEY_Z},         {"y", GLFW_KEY_Y},           {"l", GLFW_KEY_L},
    {"s", GLFW_KEY_S},       {"3", GLFW_KEY_3},         {"home", GLFW_KEY_HOME}};

/// The session's key names by GLFW key, for the bindings that have one.
const std::map<int, std::string>& glfwKeys() {
  static const std::map<int, std::string> keys = [] {
    std::map<int, std::string> byKey;
    for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings())
      if (const auto it = kGlfwKeyOfName.find(b.key); it != kGlfwKeyOfName.end()) byKey[it->second] = b.key;
    return byKey;
  }();
  return keys;
}

void installCallbacks(GLFWwindow* window) {
  glfwSetDropCallback(window, [](GLFWwindow* w, int count, const char** paths) {
    if (count > 0 && !inputOf(w).replaying) inputOf(w).dropped = paths[0];
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
    WindowInput& in = inputOf(w);
    in.x = x, in.y = y - kToolbarHeight;
    if (ImGui::GetIO().WantCaptureMouse && !in.session->dragging()) return;
    InputEvent e;
    e.type = "move";
    e.x = in.x, e.y = in.y, e.mods = in.mods;
    if (in.secondDrag) {
      secondViewPixel(w, in, e.x, e.y);
      e.value = "second";
    }
    in.send(e);
  });
  glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int mods) {
    ImGui_ImplGlfw_MouseButtonCallback(w, button, action, mods);
    WindowInput& in = inputOf(w);
    if (ImGui::GetIO().WantCaptureMouse && action == GLFW_PRESS) return;
    InputEvent e;
    e.type = action == GLFW_PRESS ? "press" : "release";
    e.button = button == GLFW_MOUSE_BUTTON_RIGHT ? 1 : button == GLFW_MOUSE_BUTTON_MIDDLE ? 2 : 0;
    e.x = in.x, e.y = in.y, e.mods = in.mods = modsOf(mods);
    double secondX = 0.0, secondY = 0.0;
    const bool overSecond = secondViewPixel(w, in, secondX, secondY);
    if (action == GLFW_PRESS) in.secondDrag = overSecond && !in.session->secondLinked();
    if (in.secondDrag) {
      e.x = secondX, e.y = secondY;
      e.value = "second";
    }
    in.send(e);
    if (action == GLFW_RELEASE) in.secondDrag = false;
    if (action == GLFW_PRESS && e.button == 0) {
      const double t = in.now();
      if (t - in.lastPressTime < kDoubleClickSeconds && std::abs(in.x - in.lastPressX) < 4 && std::abs(in.y - in.lastPressY) < 4) {
        e.type = "double";
        // Inside the second view: in its own pixels.
        e.x = in.x, e.y = in.y;
        e.value.clear();
        if (overSecond) {
          e.value = "second";
          e.x = secondX, e.y = secondY;
        }
        in.send(e);
        in.lastPressTime = -1.0;
      } else {
        in.lastPressTime = t, in.lastPressX = in.x, in.lastPressY = in.y;
      }
    }
  });
  glfwSetScrollCallback(window, [](GLFWwindow* w, double dx, double dy) {
    ImGui_ImplGlfw_ScrollCallback(w, dx, dy);
    WindowInput& in = inputOf(w);
    if (ImGui::GetIO().WantCaptureMouse) return;
    InputEvent e;
    e.type = "wheel";
    e.x = in.x, e.y = in.y, e.wheel = dy, e.mods = in.mods;
    in.send(e);
  });
  glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int scancode, int action, int mods) {
    ImGui_ImplGlfw_KeyCallback(w, key, scancode, action, mods);
    WindowInput& in = inputOf(w);
    in.mods = modsOf(mods);
    if (action != GLFW_PRESS || ImGui::GetIO().WantCaptureKeyboard) return;
    const auto& keys = glfwKeys();
    const auto it = keys.find(key);
    if (it == keys.end()) return;
    InputEvent e;
    e.type = "key";
    e.value = it->second;
    e.mods = in.mods;
    in.send(e);
  });
  // Keys named by the character they type ("?", whatever the layout), and text for ImGui's fields.
  glfwSetCharCallback(window, [](GLFWwindow* w, unsigned int codepoint) {
    ImGui_ImplGlfw_CharCallback(w, codepoint);
    if (ImGui::GetIO().WantCaptureKeyboard || codepoint >= 128) return;
    const std::string typed(1, char(codepoint));
    for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings())
      if (b.key == typed && kGlfwKeyOfName.count(typed) == 0) {
        InputEvent e;
        e.type = "key";
        e.value = typed;
        inputOf(w).send(e);
      }
  });
}


/// The toolbar (tools and presets), the snapshot list and the status line, around the main view.
/// The pictures around the main view; null where a panel is hidden.
struct Panels {
  const FrameTexture* overview = nullptr;
  const FrameTexture* second = nullptr;
  const FrameTexture* slice = nullptr;
  std::pair<const FrameTexture*, const FrameTexture*> instants{nullptr, nullptr};
  const std::vector<std::unique_ptr<FrameTexture>>* snapshots = nullptr;
};

/// The transfer-function panel, top left (collapsible): the histogram of the scan's values with
/// the transfer function over it (bars in its colours, its opacity as a line) and the brush
/// range shaded, the range slider under it, then the preset strip (click: animated transition;
/// drag the slider: in-between presets). Returns the panel's bottom edge.
float drawTransferPanel(ViewerSession& session, WindowInput& input) {
  if (!session.panelShown("transfer-function")) return float(kToolbarHeight);
  constexpr float kPlotWidth = 240.0f, kPlotHeight = 40.0f;
  ImGui::SetNextWindowPos(ImVec2(4, float(kToolbarHeight + 4)), ImGuiCond_Always);
  const bool open = ImGui::Begin("transfer function", nullptr, ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_AlwaysAutoResize |
                                                                   ImGuiWindowFlags_NoMove);
  if (open) {
    const VolumeInfo& info = session.info();
    const float lo = info.valueMin, hi = std::max(info.valueMax, info.valueMin + 1e-6f);
    const TransferFunction tf = session.transferFunction();
    const ImVec2 at = ImGui::GetCursorScreenPos();
    const float plotWidth = kPlotWidth;
    ImDrawList* draw = ImGui::GetWindowDrawList();
    draw->AddRectFilled(at, ImVec2(at.x + plotWidth, at.y + kPlotHeight), IM_COL32(20, 20, 24, 255));
    auto xOf = [&](float value) { return at.x + plotWidth * (value - lo) / (hi - lo); };
    const auto [brushLo, brushHi] = session.brushRange();
    draw->AddRectFilled(ImVec2(xOf(std::max(brushLo, lo)), at.y), ImVec2(xOf(std::min(brushHi, hi)), at.y + kPlotHeight),
                        IM_COL32(90, 90, 120, 110));
    const Histogram& histogram = info.histogram;
    double peak = 0.0;
    for (auto count : histogram.counts) peak = std::max(peak, std::log1p(double(count)));
    // Bars on a log scale (air dwarfs everything else), in the colour the transfer function gives.
    for (size_t b = 0; b < histogram.counts.size() && peak > 0.0; ++b) {
      const float v0 = float(histogram.lo + histogram.binWidth() * double(b)), v1 = v0 + float(histogram.binWidth());
      const float height = kPlotHeight * float(std::log1p(double(histogram.counts[b])) / peak);
      const Rgba c = tf.evaluate(0.5f * (v0 + v1));
      draw->AddRectFilled(ImVec2(xOf(v0), at.y + kPlotHeight - height), ImVec2(std::max(xOf(v1), xOf(v0) + 1.0f), at.y + kPlotHeight),
                          ImGui::GetColorU32(ImVec4(0.25f + 0.75f * c.r, 0.25f + 0.75f * c.g, 0.25f + 0.75f * c.b, 1.0f)));
    }
    // The opacity curve.
    constexpr int kCurvePoints = 128;
    ImVec2 curve[kCurvePoints];
    for (int i = 0; i < kCurvePoints; ++i) {
      const float v = lo + (hi - lo) * float(i) / float(kCurvePoints - 1);
      curve[i] = ImVec2(xOf(v), at.y + kPlotHeight * (1.0f - std::clamp(tf.evaluate(v).a, 0.0f, 1.0f)));
    }
    draw->AddPolyline(curve, kCurvePoints, IM_COL32(255, 255, 255, 230), 0, 1.5f);
    ImGui::Dummy(ImVec2(plotWidth, kPlotHeight));
    // The brush range: what the range brush takes.
    float rangeLo = brushLo, rangeHi = brushHi;
    ImGui::SetNextItemWidth(plotWidth);
    if (ImGui::DragFloatRange2("##range", &rangeLo, &rangeHi, (hi - lo) / 500.0f, lo, hi, "%.0f"))
      input.send("range", std::to_string(rangeLo) + " " + std::to_string(rangeHi));
    // The preset strip, wrapping to the panel's width.
    const auto names = session.presetNames();
    const float right = ImGui::GetCursorScreenPos().x + plotWidth;
    for (size_t p = 0; p < names.size(); ++p) {
      const float buttonWidth = ImGui::CalcTextSize(names[p].c_str()).x + 2.0f * ImGui::GetStyle().FramePadding.x;
      if (p > 0) {
        ImGui::SameLine();
        if (ImGui::GetItemRectMax().x + ImGui::GetStyle().ItemSpacing.x + buttonWidth > right) ImGui::NewLine();
      }
      const bool current = std::lround(session.presetPosition()) == long(p);
      if (current) ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.8f, 0.45f, 0.1f, 1.0f));
      if (ImGui::Button(names[p].c_str())) input.send("preset", std::to_string(p));
      if (current) ImGui::PopStyleColor();
    }
    float position = float(session.presetPosition());
    ImGui::SetNextItemWidth(plotWidth);
    if (ImGui::SliderFloat("##strip", &position, 0.0f, float(names.size() - 1), "preset %.2f"))
      input.send("blend", std::to_string(position));
  }
  const float bottom = ImGui::GetWindowPos().y + ImGui::GetWindowSize().y;
  ImGui::End();
  return bottom;
}

/// The help overlay: every tool, key and mouse action, from the tables the session's input
/// handling uses (ViewerSession::toolHelp, keyBindings, mouseHelp). It takes the main view's
/// width up to 760 pixels and its height, and scrolls where the view is too small to show it all.
void drawHelp(int width, int height) {
  const ImVec2 size(std::min(float(width) - 16.0f, 760.0f), float(height) - 8.0f);
  ImGui::SetNextWindowPos(ImVec2((float(width) - size.x) / 2.0f, float(kToolbarHeight) + 4.0f), ImGuiCond_Always);
  ImGui::SetNextWindowSize(size, ImGuiCond_Always);
  ImGui::SetNextWindowBgAlpha(0.94f);
  ImGui::SetNextWindowFocus();
  ImGui::Begin("help: F1 or ? closes it, the wheel scrolls it", nullptr,
               ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoCollapse | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoMove);
  const auto section = [](const char* title, const std::vector<std::pair<std::string, std::string>>& rows) {
    ImGui::TextColored(ImVec4(1.0f, 0.6f, 0.2f, 1.0f), "%s", title);
    if (ImGui::BeginTable(title, 2)) {
      ImGui::TableSetupColumn("what", ImGuiTableColumnFlags_WidthFixed);
      ImGui::TableSetupColumn("does", ImGuiTableColumnFlags_WidthStretch);
      for (const auto& [what, does] : rows) {
        ImGui::TableNextRow();
        ImGui::TableNextColumn();
        ImGui::TextUnformatted(what.c_str());
        ImGui::TableNextColumn();
        ImGui::TextWrapped("%s", does.c_str());
      }
      ImGui::EndTable();
    }
  };
  std::vector<std::pair<std::string, std::string>> keys;
  for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings())
    keys.emplace_back(std::string(b.mods & InputEvent::kCtrl ? "ctrl+" : "") + b.key, b.does);
  section("tools", ViewerSession::toolHelp());
  section("keys", keys);
  section("mouse", ViewerSession::mouseHelp());
  ImGui::End();
}

void drawWidgets(ViewerSession& session, WindowInput& input, int width, int height, const std::string& frameInfo,
                 const Panels& panels) {
  const FrameTexture* second = panels.second;
  const FrameTexture* slice = panels.slice;
  const auto& instants = panels.instants;
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(float(width), float(kToolbarHeight)));
  ImGui::Begin("toolbar", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  for (const auto& [name, does] : ViewerSession::toolHelp()) {
    const bool current = toolName(session.tool()) == name;
    if (current) ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.8f, 0.45f, 0.1f, 1.0f));
    if (ImGui::Button(name.c_str())) input.send("tool", name);
    if (current) ImGui::PopStyleColor();
    ImGui::SameLine();
  }
  // The view options: which panels show, what the second view shows, the slice view, stereo.
  if (ImGui::Button("view")) ImGui::OpenPopup("view");
  if (ImGui::BeginPopup("view")) {
    for (const std::string& name : ViewerSession::panelNames()) {
      bool shown = session.panelShown(name);
      if (ImGui::Checkbox(name.c_str(), &shown)) input.send("panel", name + (shown ? " on" : " off"));
    }
    ImGui::Separator();
    ImGui::TextUnformatted("second view:");
    for (const char* shows : {"off", "erased", "selected"}) {
      ImGui::SameLine();
      if (ImGui::RadioButton(shows, session.secondView() == shows)) input.send("second", shows);
    }
    bool linked = session.secondLinked();
    if (ImGui::Checkbox("second view follows the main camera", &linked)) input.send("link", linked ? "on" : "off");
    bool slice = session.sliceView(), stereo = session.stereo();
    if (ImGui::Checkbox("slice through the focus (S)", &slice)) input.send("key", "s");
    if (ImGui::Checkbox("stereo pair (3)", &stereo)) input.send("key", "3");
    ImGui::EndPopup();
  }
  ImGui::End();

  const float transferBottom = drawTransferPanel(session, input);
  if (!session.snapshots().empty() && session.panelShown("snapshots")) {
    ImGui::SetNextWindowPos(ImVec2(4, transferBottom + 4), ImGuiCond_Always);
    ImGui::Begin("snapshots", nullptr, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings);
    // Each: its thumbnail (click: fly back to it), its name (edit, Enter), and a close icon.
    const ImVec2 thumb(float(width) / 10.0f, float(height) / 10.0f);
    for (size_t s = 0; s < session.snapshots().size(); ++s) {
      ImGui::PushID(int(s));
      const FrameTexture* picture = panels.snapshots && s < panels.snapshots->size() ? (*panels.snapshots)[s].get() : nullptr;
      if (picture && picture->id ? ImGui::ImageButton(picture->handle(), thumb) : ImGui::Button("view", thumb))
        input.send("restore", std::to_string(s));
      ImGui::SameLine();
      ImGui::BeginGroup();
      char name[64];
      std::snprintf(name, sizeof name, "%s", session.snapshots()[s].name.c_str());
      ImGui::SetNextItemWidth(120.0f);
      if (ImGui::InputText("##name", name, sizeof name, ImGuiInputTextFlags_EnterReturnsTrue) && name[0])
        input.send("rename", std::to_string(s) + " " + name);
      if (ImGui::SmallButton("x")) input.send("forget", std::to_string(s));
      ImGui::EndGroup();
      ImGui::PopID();
    }
    ImGui::End();
  }

  // The second view, top right, a third of the main view: what was erased, or the selections.
  if (second && second->id) {
    const float w = float(width) / 3.0f, h = float(height) / 3.0f;
    const ImVec2 at(float(width) - w - 6.0f, float(kToolbarHeight) + 6.0f);
    ImDrawList* draw = ImGui::GetForegroundDrawList();
    draw->AddRectFilled(at, ImVec2(at.x + w, at.y + h), IM_COL32(0, 0, 0, 255));
    draw->AddImage(second->handle(), at, ImVec2(at.x + w, at.y + h));
    draw->AddRect(at, ImVec2(at.x + w, at.y + h), IM_COL32(200, 200, 200, 255));
    draw->AddText(ImVec2(at.x + 4, at.y + 2), IM_COL32(220, 220, 220, 255), session.secondView().c_str());
  }

  // Temporal instances: before and after the last automatic transition; click one to jump
  // there, drag the slider to move between them.
  if (instants.first && instants.first->id && instants.second->id && session.panelShown("before-after")) {
    const ImVec2 thumb(float(width) / 8.0f, float(height) / 8.0f);
    ImGui::SetNextWindowPos(ImVec2(float(width) / 2.0f - thumb.x - 12.0f, float(kToolbarHeight + height) - thumb.y - 44.0f));
    ImGui::Begin("before / after", nullptr, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings |
                                                ImGuiWindowFlags_NoTitleBar);
    auto send = [&](double u) { input.send("instant", std::to_string(u)); };
    if (ImGui::ImageButton(instants.first->handle(), thumb)) send(0.0);
    ImGui::SameLine();
    if (ImGui::ImageButton(instants.second->handle(), thumb)) send(1.0);
    float between = float(session.instantPosition());
    ImGui::SetNextItemWidth(2.0f * thumb.x + 16.0f);
    if (ImGui::SliderFloat("##between", &between, 0.0f, 1.0f, "before %.2f after")) send(between);
    ImGui::End();
  }

  // The slice view, bottom left, half the main view's height: the plane through the lens' focus.
  if (slice && slice->id) {
    const float side = float(height) / 2.0f;
    const ImVec2 at(6.0f, float(kToolbarHeight + height) - side - 6.0f);
    ImDrawList* draw = ImGui::GetForegroundDrawList();
    draw->AddImage(slice->handle(), at, ImVec2(at.x + side, at.y + side));
    draw->AddRect(at, ImVec2(at.x + side, at.y + side), IM_COL32(200, 200, 200, 255));
    draw->AddLine(ImVec2(at.x + side / 2 - 6, at.y + side / 2), ImVec2(at.x + side / 2 + 6, at.y + side / 2), IM_COL32(255, 60, 60, 255));
    draw->AddLine(ImVec2(at.x + side / 2, at.y + side / 2 - 6), ImVec2(at.x + side / 2, at.y + side / 2 + 6), IM_COL32(255, 60, 60, 255));
    draw->AddText(ImVec2(at.x + 4, at.y + 2), IM_COL32(220, 220, 220, 255), "slice");
  }

  // The object the camera is locked on, framed in red even where other items hide it.
  if (const auto& box = session.locked()) {
    ImVec2 lo(1e9f, 1e9f), hi(-1e9f, -1e9f);
    for (int corner = 0; corner < 8; ++corner) {
      const openvdb::Vec3d p((corner & 1) ? box->max().x() : box->min().x(), (corner & 2) ? box->max().y() : box->min().y(),
                             (corner & 4) ? box->max().z() : box->min().z());
      const openvdb::Vec2d at = session.camera().project(p, width, height);
      lo = ImVec2(std::min(lo.x, float(at.x())), std::min(lo.y, float(at.y()) + kToolbarHeight));
      hi = ImVec2(std::max(hi.x, float(at.x())), std::max(hi.y, float(at.y()) + kToolbarHeight));
    }
    ImGui::GetForegroundDrawList()->AddRect(lo, hi, IM_COL32(230, 30, 30, 255), 0.0f, 0, 2.0f);
  }

  // The overview: the whole volume from the opening view, one-eighth of the main view, bottom right.
  if (const FrameTexture* overview = panels.overview;
      overview && overview->id && session.panelShown("overview") && !session.helpShown()) {
    const float w = float(width) / 8.0f, h = float(height) / 8.0f;
    const ImVec2 at(float(width) - w - 6.0f, float(kToolbarHeight + height) - h - 6.0f);
    ImDrawList* draw = ImGui::GetForegroundDrawList();
    draw->AddImage(overview->handle(), at, ImVec2(at.x + w, at.y + h));
    draw->AddRect(at, ImVec2(at.x + w, at.y + h), IM_COL32(200, 200, 200, 255));
  }

  if (session.helpShown()) drawHelp(width, height);  // over every panel

  ImGui::SetNextWindowPos(ImVec2(0, float(kToolbarHeight + height)));
  ImGui::SetNextWindowSize(ImVec2(float(width), float(kStatusHeight)));
  ImGui::Begin("status", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  ImGui::Text("%s  |  %s  |  %s", session.status().c_str(), session.message().c_str(), frameInfo.c_str());
  ImGui::End();
}

}  // namespace

int runViewer(const ViewerOptions& options) {
  // Below 640x360 the toolbar and the panels no longer fit.
  if (options.width < 640 || options.height < 360 || options.width > 8192 || options.height > 8192)
    throw Error("view size " + std::to_string(options.width) + "x" + std::to_string(options.height) +
                " is out of range (640x360 to 8192x8192)");
  std::vector<InputEvent> script;
  if (!options.replay.empty()) script = loadEvents(options.replay);
  fs::path scan = scanOf(options.file);
  Volume volume = openVolume(scan);
  const bool sessions = options.sessions && script.empty();

  if (!glfwInit()) throw Error("voxlens view: no display (set DISPLAY, or run under xvfb-run)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 0);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
  const int windowHeight = options.height + kToolbarHeight + kStatusHeight;
  GLFWwindow* window = glfwCreateWindow(options.width, windowHeight, ("voxlens - " + options.file.filename().string()).c_str(),
                                        nullptr, nullptr);
  if (!window) {
    glfwTerminate();
    throw Error("voxlens view: cannot open an OpenGL 3.0 window");
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(1);
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(window, false);
  ImGui_ImplOpenGL3_Init("#version 130");

  int result = 0;
  bool replayPending = !script.empty();
  // One pass per file: a file dropped on the window (or an "open" event) that opens starts the
  // next pass with it; one that does not is said in the status line.
  for (std::optional<std::pair<fs::path, Volume>> next;; next.reset()) {
    // The pass's session and render threads end before its volume is replaced.
    {
      ViewerSession session(volume, options.width, options.height);
      if (sessions) session.restoreSession(scan);
      std::string savedState = session.viewKey(), saveProblem;
      // Autosave once the user rests, and at exit; a folder we cannot write to is said once.
      auto save = [&] {
        if (!sessions || !saveProblem.empty()) return;
        try {
          session.saveSession(scan);
          savedState = session.viewKey();
        } catch (const std::exception& e) {
          saveProblem = e.what();
          std::fprintf(stderr, "voxlens view: the session is not saved: %s\n", saveProblem.c_str());
        }
      };
      FrameRenderer renderer(volume);
      std::vector<InputEvent> recorded;
      WindowInput input;
      input.session = &session;
      input.recorded = options.record.empty() ? nullptr : &recorded;
      input.start = std::chrono::steady_clock::now();
      input.replaying = !script.empty();
      glfwSetWindowUserPointer(window, &input);
      installCallbacks(window);

      FrameRenderer secondRenderer(volume);
      FrameTexture frame, overview, second, slice, beforeThumb, afterThumb;
      int thumbsSerial = 0, snapshotsSerial = 0;
      std::vector<std::unique_ptr<FrameTexture>> snapshotThumbs;
      Raycaster thumbCaster(volume);
      auto thumbnail = [&](const ViewInstance& view, FrameTexture& texture) {
        RenderSettings small = session.settings();
        small.width = std::max(8, options.width / 8);
        small.height = std::max(8, options.height / 8);
        small.lens.reset();
        thumbCaster.setTransferFunction(session.transferFunctionAt(view.preset));
        texture.upload(thumbCaster.render(view.camera, small));
      };
      std::string sliceKey;
      std::uint64_t secondRequested = 0, secondShown = 0;
      std::uint64_t requested = 0, shown = 0;
      std::string requestedKey, frameInfo = "rendering...";
      double lastMs = 0.0, lastScale = 1.0, msPerPixel = 0.0;
      bool shotTaken = options.screenshot.empty();
      // Opens another file for the next pass; false (and the reason in the status line) if it cannot.
      auto openNext = [&](const fs::path& path) {
        try {
          const fs::path nextScan = scanOf(path);
          next.emplace(nextScan, openVolume(nextScan));
          return true;
        } catch (const Error& error) {
          session.say(error.what());
          return false;
        }
      };
      int framesSettled = 0;
      Image image, secondImage;  // the frames shown, their memory traded with the render threads

      auto frameKey = [&](double scale) {
        return session.viewKey() + std::to_string(scale);
      };
      auto requestFrame = [&](double scale) {
        const std::string key = frameKey(scale);
        if (key == requestedKey) return;
        requestedKey = key;
        FrameRequest r = mainViewRequest(session, scale);
        r.serial = ++requested;
        renderer.request(std::move(r));
        if (const auto secondSettings = session.secondSettings()) {
          FrameRequest q;
          q.camera = session.secondCamera();
          q.settings = *secondSettings;
          q.tf = session.transferFunction();
          q.removed = session.secondMask();
          q.serial = ++secondRequested;
          secondRenderer.request(std::move(q));
        }
      };
      {
        // The overview, once: the whole volume from the opening view.
        RenderSettings small = session.settings();
        small.width = std::max(8, options.width / 8);
        small.height = std::max(8, options.height / 8);
        small.lens.reset();
        Raycaster overviewCaster(volume);
        overviewCaster.setTransferFunction(session.transferFunction());
        overview.upload(overviewCaster.render(session.camera(), small));
      }

      while (!glfwWindowShouldClose(window)) {
        glfwPollEvents();
        if (!input.dropped.empty()) {
          const fs::path dropped = input.dropped;
          input.dropped.clear();
          if (openNext(dropped)) break;
        }
        if (replayPending) {
          // Replay: every event in order at its recorded time, then the animations run to their end;
          // the frame is rendered in full and waited for, so the result does not depend on timing.
          // An "open" that succeeds ends the script: the next file shows in the next pass.
          replayPending = false;
          for (const InputEvent& e : script) {
            if (input.recorded) recorded.push_back(e);
            if (e.type == "open" ? openNext(e.value) : (session.handle(e), false)) break;
          }
          if (next) break;
          session.advance(script.back().time + 5.0);
          requestFrame(1.0);
          renderer.wait(requested);
          if (secondRequested) secondRenderer.wait(secondRequested);
        } else {
          session.advance(input.now());
          const bool interactive = session.dragging() || session.animating() || input.now() < input.restsAt;
          // Progressive: while the view moves, as many pixels as the last frames say fit in a tenth
          // of a second; all of them once it rests.
          requestFrame(interactive ? interactiveScale(msPerPixel, options.width, options.height) : 1.0);
          if (!interactive && input.now() - input.lastInput > 2.0 && session.viewKey() != savedState) save();
        }
        {
          double ms = 0.0, scale = 1.0;
          if (secondRenderer.take(secondShown, secondImage, ms, scale)) second.upload(secondImage);
        }
        if (renderer.take(shown, image, lastMs, lastScale)) {
          msPerPixel = lastMs / std::max(1.0, double(image.width) * double(image.height));
          frame.upload(image);
          char info[96];
          std::snprintf(info, sizeof info, "frame %.0f ms at %.0f%% resolution", lastMs, lastScale * 100.0);
          frameInfo = info;
        }
        if (session.takeExportRequest()) {
          // The main view at full resolution (waited for), beside the data, under a new name.
          requestFrame(1.0);
          renderer.wait(requested);
          renderer.take(shown, image, lastMs, lastScale);
          frame.upload(image);
          try {
            const fs::path out = freshExportPath(scan);
            writePng(image, out);
            session.say("saved the view as " + out.string());
          } catch (const Error& error) {
            session.say(error.what());
          }
        }

        if (session.sliceView()) {
          const auto [point, normal] = session.slicePlane();
          const std::string key = std::to_string(point.x()) + std::to_string(point.y()) + std::to_string(point.z()) +
                                  std::to_string(normal.x()) + std::to_string(normal.y()) + std::to_string(normal.z());
          if (key != sliceKey) {
            const VolumeInfo& info = session.info();
            WindowLevel wl;
            wl.window = std::max(1e-6f, info.valueMax - info.valueMin);
            wl.level = 0.5f * (info.valueMin + info.valueMax);
            slice.upload(obliqueSlice(volume, point, normal, wl, 256));
            sliceKey = key;
          }
        }
        if (session.snapshotsSerial() != snapshotsSerial) {
          snapshotThumbs.clear();
          for (const Snapshot& snap : session.snapshots()) {
            snapshotThumbs.push_back(std::make_unique<FrameTexture>());
            thumbnail({snap.camera, snap.preset}, *snapshotThumbs.back());
          }
          snapshotsSerial = session.snapshotsSerial();
        }
        if (session.instances() && session.instancesSerial() != thumbsSerial) {
          thumbnail(session.instances()->first, beforeThumb);
          thumbnail(session.instances()->second, afterThumb);
          thumbsSerial = session.instancesSerial();
        }
        ImGui_ImplOpenGL3_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        if (frame.id)
          ImGui::GetBackgroundDrawList()->AddImage(frame.handle(), ImVec2(0, float(kToolbarHeight)),
                                                   ImVec2(float(options.width), float(kToolbarHeight + options.height)));
        Panels panels;
        panels.overview = &overview;
        if (session.secondView() != "off") panels.second = &second;
        if (session.sliceView()) panels.slice = &slice;
        if (session.instances()) panels.instants = {&beforeThumb, &afterThumb};
        panels.snapshots = &snapshotThumbs;
        drawWidgets(session, input, options.width, options.height, frameInfo, panels);
        ImGui::Render();
        int fbWidth = 0, fbHeight = 0;
        glfwGetFramebufferSize(window, &fbWidth, &fbHeight);
        glViewport(0, 0, fbWidth, fbHeight);
        glClearColor(0.0f, 0.0f, 0.0f, 1.0f);
        glClear(GL_COLOR_BUFFER_BIT);
        ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());

        // Done once the replay (if any) has run and its last request is shown at full resolution,
        // three window frames later so that the panels have settled: then the screenshot, and the
        // exit that --exit-after asks for.
        const bool settled = !replayPending && requested > 0 && shown >= requested && lastScale >= 1.0;
        if (settled && ++framesSettled >= 3) {
          if (!shotTaken) {
            writePng(readFramebuffer(fbWidth, fbHeight), options.screenshot);
            shotTaken = true;
          }
          if (options.exitAfter) glfwSetWindowShouldClose(window, GLFW_TRUE);
        }
        glfwSwapBuffers(window);
      }
      if (session.viewKey() != savedState) save();
      if (!options.record.empty()) saveEvents(recorded, options.record);
      if (!options.stateOut.empty()) writeJsonFile(options.stateOut, session.state(), "session state");
    }
    if (!next) break;
    scan = next->first;
    volume = std::move(next->second);
    glfwSetWindowTitle(window, ("voxlens - " + scan.filename().string()).c_str());
  }
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(window);
  glfwTerminate();
  return result;
}

}  // namespace voxlens
