// The viewer's window: input becomes InputEvents for the session (or comes from a replay), the
// frame is rendered on a background thread at reduced resolution while the user drags and at
// full resolution once idle, and ImGui draws the few widgets around the main view.
#include "ViewerWindow.h"

#include "FrameRenderer.h"
#include "ViewPanels.h"
#include "ViewerWidgets.h"
#include "ViewerSession.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/render/Image.h>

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

constexpr double kDoubleClickSeconds = 0.3, kIdleSeconds = 0.15;

}  // namespace

bool isSessionFile(const fs::path& path) {
  const std::string name = path.filename().string(), suffix = ".voxlens.json";
  return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

namespace {

/// The scan a path names: itself, or for a session file the scan it was saved for.
fs::path scanOf(const fs::path& file) {
  if (!isSessionFile(file)) return file;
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
  int toolbarHeight = 0;  // the main view starts below it

  bool secondDrag = false;  // a drag that started in an unlinked second view: it turns that view's camera
  bool replaying = false;  // a replay's result must not depend on where the pointer happens to be
  fs::path dropped;        // a file dropped on the window, to open next

  double now() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  void send(InputAction action) {
    if (replaying) return;
    InputEvent e{now(), std::move(action)};
    lastInput = e.time;
    restsAt = std::holds_alternative<input::Release>(e.action) ? e.time : e.time + kIdleSeconds;
    try {
      session->handle(e);
    } catch (const Error&) {
      // A refused action (an unknown snapshot) leaves the session as it was.
    }
    if (recorded) recorded->push_back(e);
  }
};

int modsOf(int glfwMods) {
  return (glfwMods & GLFW_MOD_SHIFT ? input::kShift : 0) | (glfwMods & GLFW_MOD_CONTROL ? input::kCtrl : 0) |
         (glfwMods & GLFW_MOD_ALT ? input::kAlt : 0);
}

WindowInput& inputOf(GLFWwindow* window) { return *static_cast<WindowInput*>(glfwGetWindowUserPointer(window)); }

/// Whether the pointer is over the second view (top right, a third of the main view), and the
/// pointer in its pixels.
bool secondViewPixel(const WindowInput& in, double& x, double& y) {
  const int width = in.session->settings().width, height = in.session->settings().height;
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
    {"s", GLFW_KEY_S},       {"3", GLFW_KEY_3},         {"home", GLFW_KEY_HOME},     {"delete", GLFW_KEY_DELETE}};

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
    in.x = x, in.y = y - in.toolbarHeight;
    if (ImGui::GetIO().WantCaptureMouse && !in.session->dragging()) return;
    input::Move e;
    e.x = in.x, e.y = in.y, e.mods = in.mods;
    if (in.secondDrag) {
      secondViewPixel(in, e.x, e.y);
      e.inSecondView = true;
    }
    in.send(e);
  });
  glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int mods) {
    ImGui_ImplGlfw_MouseButtonCallback(w, button, action, mods);
    WindowInput& in = inputOf(w);
    if (ImGui::GetIO().WantCaptureMouse && action == GLFW_PRESS) return;
    input::Pointer e;
    e.button = button == GLFW_MOUSE_BUTTON_RIGHT ? 1 : button == GLFW_MOUSE_BUTTON_MIDDLE ? 2 : 0;
    e.x = in.x, e.y = in.y, e.mods = in.mods = modsOf(mods);
    double secondX = 0.0, secondY = 0.0;
    const bool overSecond = secondViewPixel(in, secondX, secondY);
    if (action == GLFW_PRESS) in.secondDrag = overSecond && !in.session->secondLinked();
    if (in.secondDrag) {
      e.x = secondX, e.y = secondY;
      e.inSecondView = true;
    }
    if (action == GLFW_PRESS) in.send(input::Press{e});
    else in.send(input::Release{e});
    if (action == GLFW_RELEASE) in.secondDrag = false;
    if (action == GLFW_PRESS && e.button == 0) {
      const double t = in.now();
      if (t - in.lastPressTime < kDoubleClickSeconds && std::abs(in.x - in.lastPressX) < 4 && std::abs(in.y - in.lastPressY) < 4) {
        // Inside the second view: in its own pixels.
        input::DoubleClick twice{e};
        twice.x = overSecond ? secondX : in.x, twice.y = overSecond ? secondY : in.y;
        twice.inSecondView = overSecond;
        in.send(twice);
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
    in.send(input::Wheel{in.x, in.y, dy, in.mods});
  });
  glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int scancode, int action, int mods) {
    ImGui_ImplGlfw_KeyCallback(w, key, scancode, action, mods);
    WindowInput& in = inputOf(w);
    in.mods = modsOf(mods);
    if (action != GLFW_PRESS || ImGui::GetIO().WantCaptureKeyboard) return;
    const auto& keys = glfwKeys();
    const auto it = keys.find(key);
    if (it == keys.end()) return;
    in.send(input::Key{it->second, in.mods});
  });
  // Keys named by the character they type ("?", whatever the layout), and text for ImGui's fields.
  glfwSetCharCallback(window, [](GLFWwindow* w, unsigned int codepoint) {
    ImGui_ImplGlfw_CharCallback(w, codepoint);
    if (ImGui::GetIO().WantCaptureKeyboard || codepoint >= 128) return;
    const std::string typed(1, char(codepoint));
    for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings())
      if (b.key == typed && kGlfwKeyOfName.count(typed) == 0) {
        inputOf(w).send(input::Key{typed});
      }
  });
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
  Volume volume = openForViewing(scan);
  const bool sessions = options.sessions && script.empty();

  if (!glfwInit()) throw Error("voxlens view: no display (set DISPLAY, or run under xvfb-run)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 0);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
  // The widgets' layout is measured in ImGui's font before the window is made to hold it.
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui::StyleColorsDark();
  ImGui::GetIO().Fonts->Build();
  const WindowLayout layout = windowLayout(options.width, options.height);
  GLFWwindow* window = glfwCreateWindow(options.width, layout.windowHeight(), ("voxlens - " + options.file.filename().string()).c_str(),
                                        nullptr, nullptr);
  if (!window) {
    ImGui::DestroyContext();
    glfwTerminate();
    throw Error("voxlens view: cannot open an OpenGL 3.0 window");
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(1);
  ImGui_ImplGlfw_InitForOpenGL(window, false);
  ImGui_ImplOpenGL3_Init("#version 130");

  int result = 0;
  bool replayPending = !script.empty();
  // One pass per file: a file dropped on the window (or an "open" event) that opens starts the
  // next pass with it; one that does not is said in the status line.
  for (std::optional<std::pair<fs::path, Volume>> next;; next.reset()) {
    // The pass's session and render threads end before its volume is replaced.
    {
      ViewerSession session(volume, options.width, options.height, options.view);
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
      input.toolbarHeight = layout.toolbarHeight;
      input.recorded = options.record.empty() ? nullptr : &recorded;
      input.start = std::chrono::steady_clock::now();
      input.replaying = !script.empty();
      glfwSetWindowUserPointer(window, &input);
      installCallbacks(window);

      ViewPanels pictures(volume, session);
      FrameTexture frame, overview, second, slice, beforeThumb, afterThumb;
      std::vector<std::unique_ptr<FrameTexture>> snapshotThumbs;
      overview.upload(pictures.overview());
      std::uint64_t requested = 0, shown = 0;
      std::string requestedKey, frameInfo = "rendering...";
      double lastMs = 0.0, lastScale = 1.0, msPerPixel = 0.0;
      bool shotTaken = options.screenshot.empty();
      // Opens another file for the next pass; false (and the reason in the status line) if it cannot.
      auto openNext = [&](const fs::path& path) {
        try {
          const fs::path nextScan = scanOf(path);
          next.emplace(nextScan, openForViewing(nextScan));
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
        pictures.requestSecond(session);
      };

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
            const auto* open = std::get_if<input::Open>(&e.action);
            if (open ? openNext(open->file) : (session.handle(e), false)) break;
          }
          if (next) break;
          session.advance(script.back().time + 5.0);
          requestFrame(1.0);
          renderer.wait(requested);
          pictures.waitSecond();
        } else {
          session.advance(input.now());
          const bool interactive = session.dragging() || session.animating() || input.now() < input.restsAt;
          // Progressive: while the view moves, as many pixels as the last frames say fit in a tenth
          // of a second; all of them once it rests.
          requestFrame(interactive ? interactiveScale(msPerPixel, options.width, options.height) : 1.0);
          if (!interactive && input.now() - input.lastInput > 2.0 && session.viewKey() != savedState) save();
        }
        if (pictures.takeSecond(secondImage)) second.upload(secondImage);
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

        const ViewPanels::Changes changed = pictures.update(session);
        if (changed.slice && session.sliceView()) slice.upload(pictures.slice());
        if (changed.snapshots) {
          snapshotThumbs.clear();
          for (const Image& thumbnail : pictures.snapshots()) {
            snapshotThumbs.push_back(std::make_unique<FrameTexture>());
            snapshotThumbs.back()->upload(thumbnail);
          }
        }
        if (changed.instants) {
          beforeThumb.upload(pictures.instants().first);
          afterThumb.upload(pictures.instants().second);
        }
        ImGui_ImplOpenGL3_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        if (frame.id)
          ImGui::GetBackgroundDrawList()->AddImage(frame.handle(), ImVec2(0, float(layout.toolbarHeight)),
                                                   ImVec2(float(options.width), float(layout.toolbarHeight + options.height)));
        Panels panels;
        panels.overview = &overview;
        if (session.secondView() != "off") panels.second = &second;
        if (session.sliceView()) panels.slice = &slice;
        if (session.instances()) panels.instants = {&beforeThumb, &afterThumb};
        panels.snapshots = &snapshotThumbs;
        drawWidgets(session, [&](InputAction action) { input.send(std::move(action)); },
                    layout, frameInfo, panels);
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
