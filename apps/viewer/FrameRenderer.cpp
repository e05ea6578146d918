#include "FrameRenderer.h"

#include "ViewerSession.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace voxlens {

namespace {

constexpr double kInteractiveFrameMs = 66.0;  // 15 frames/s while the view moves

}  // namespace

double interactiveScale(double msPerPixel, int width, int height) {
  if (!(msPerPixel > 0.0)) return 0.5;
  const double fullMs = msPerPixel * double(width) * double(height);
  return std::clamp(std::sqrt(kInteractiveFrameMs / fullMs), 0.1, 1.0);
}

FrameRequest mainViewRequest(const ViewerSession& session, double scale) {
  FrameRequest r;
  r.camera = session.camera();
  r.settings = session.settings(scale);
  r.tf = session.transferFunction();
  r.removed = session.edits().state().removed;
  r.grey = session.selectedVoxels();
  if (session.stereo()) r.stereo = StereoPair{};
  return r;
}

FrameRenderer::FrameRenderer(const Volume& volume, std::function<void()> onFrame)
    : raycaster_(volume), onFrame_(std::move(onFrame)), thread_([this] { loop(); }) {}

FrameRenderer::~FrameRenderer() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void FrameRenderer::request(FrameRequest r) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (renderingScale_ < 1.0 && r.settings.resolutionScale >= 1.0) cancel_ = true;
    pending_ = std::move(r);
  }
  wake_.notify_all();
}

bool FrameRenderer::take(std::uint64_t& serial, Image& image, double& milliseconds, double& scale) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (doneSerial_ <= serial) return false;  // request serials start at 1
  serial = doneSerial_;
  std::swap(image, done_);  // done_ is not taken again: the next frame replaces it
  milliseconds = doneMs_;
  scale = doneScale_;
  return true;
}

void FrameRenderer::wait(std::uint64_t serial) {
  std::unique_lock<std::mutex> lock(mutex_);
  finished_.wait(lock, [&] { return doneSerial_ >= serial; });
}

void FrameRenderer::loop() {
  for (;;) {
    FrameRequest r;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || pending_; });
      if (stop_) return;
      r = std::move(*pending_);
      pending_.reset();
      cancel_ = false;
      renderingScale_ = r.settings.resolutionScale;
    }
    // A new transfer function drops every block's masks: only when it really changed.
    if (!tf_ || !(*tf_ == r.tf)) {
      raycaster_.setTransferFunction(r.tf);
      tf_ = r.tf;
      ++tfChanges_;
    }
    const auto start = std::chrono::steady_clock::now();
    RenderStats stats;
    renderFrame(raycaster_, r.camera, r.settings, FrameLayout{r.stereo}, back_, &cancel_, &stats);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      renderingScale_ = 1.0;
      if (stats.cancelled) continue;  // a newer request waits
      std::swap(done_, back_);
      doneSerial_ = r.serial;
      doneMs_ = ms;
      doneScale_ = r.settings.resolutionScale;
    }
    finished_.notify_all();
    if (onFrame_) onFrame_();
  }
}

}  // namespace voxlens
