/// @file ViewerWidgets.h
/// @brief The viewer's widgets around and over the main view (Dear ImGui): the toolbar, the
/// transfer-function panel, snapshots, the second, slice and overview views, the help and the
/// status line. What a widget does goes out as a typed session action through `send`.
#pragma once

#include "ViewerSession.h"

#include <GLFW/glfw3.h>
#include <imgui.h>

#include <voxlens/render/Image.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace voxlens {

/// Where the widgets go around a main view of width x height pixels: the toolbar above it, its
/// items in rows that fit the width, and the status lines below it.
struct WindowLayout {
  int width = 0, height = 0;  // the main view
  int toolbarHeight = 0, statusHeight = 0;
  std::vector<size_t> toolbarRowStarts;  // the index of each row's first toolbar item
  int windowHeight() const { return toolbarHeight + height + statusHeight; }
};

/// The layout for a main view of width x height. It measures the toolbar's labels in ImGui's
/// default font, so it needs an ImGui context whose font atlas is built (not a window).
WindowLayout windowLayout(int width, int height);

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

/// The pictures around the main view; null where a panel is hidden.
struct Panels {
  const FrameTexture* overview = nullptr;
  const FrameTexture* second = nullptr;
  const FrameTexture* slice = nullptr;
  std::pair<const FrameTexture*, const FrameTexture*> instants{nullptr, nullptr};
  const std::vector<std::unique_ptr<FrameTexture>>* snapshots = nullptr;
};

/// Sends an action to the session (the window stamps, records and hands it on).
using WidgetSend = std::function<void(InputAction)>;

/// Draws every widget of a frame, placed as `layout` says.
void drawWidgets(ViewerSession& session, const WidgetSend& send, const WindowLayout& layout, const std::string& frameInfo,
                 const Panels& panels);

}  // namespace voxlens
