/// @file ClientSession.h
/// @brief One browser client of `voxlens serve`: its own ViewerSession and render thread, fed the
/// client's messages and sending back its state and the newest frame. Window-free and
/// network-free: the server hands it parsed messages and gives it two ways to answer.
#pragma once

#include "FrameRenderer.h"
#include "Server.h"
#include "ViewPanels.h"
#include "ViewerSession.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

namespace voxlens::serve {

/// `bytes` random bytes (std::random_device) as lowercase hex: access tokens and session ids.
std::string randomHex(int bytes);

/// The files clients may open, each read once, when the server starts, and shared by every
/// client. Reading them before any client's threads exist keeps the readers' forked trial
/// parses (sparse/Sandbox.h) away from threads that hold locks.
class FileShelf {
 public:
  /// @throw Error for a missing file, a name given twice (clients name files by name) or a file
  /// that cannot be read.
  explicit FileShelf(std::vector<std::filesystem::path> files);
  const std::vector<std::string>& names() const { return names_; }
  const std::filesystem::path& path(std::size_t index) const { return files_.at(index); }
  /// The file a message names, by its index or its name in names(); nothing for anything else.
  /// Never a path: what a client sends never reaches the filesystem.
  std::optional<std::size_t> find(const nlohmann::json& file) const;
  const Volume& volume(std::size_t index) const { return volumes_.at(index); }

 private:
  std::vector<std::filesystem::path> files_;
  std::vector<std::string> names_;
  std::vector<Volume> volumes_;
};

/// How a client session answers. A message (JSON text: welcome, volume, error) is sent in turn;
/// a state (JSON text) and a frame (binary) of each view replace the one of their kind that the
/// connection has not started sending, so that a slow client gets the newest, and no queue
/// builds up.
struct Replies {
  std::function<void(std::string)> message;
  std::function<void(std::string)> state;
  std::function<void(std::string view, std::string frame)> frame;
};

/// @brief The protocol, client to server (text messages, JSON objects with a "type"):
/// - {"type":"hello","width":W,"height":H,"file":F,"session":ID}: first, once. F (index or
///   name) and ID (the session a welcome gave) are optional; with ID, the client's saved
///   session on F is restored. Answered by "welcome".
/// - {"type":"open","file":F}: another of the files, by index or name.
/// - any viewer event of an event script ("press", "move", "wheel", "key", "tool", "preset", ...;
///   InputEvent.h) but "open", timed by the server as it arrives.
/// - {"type":"frame-ack"} once a frame is drawn: at most two frames are on their way unacknowledged
///   (the connection keeps only the newest of the rest), so a slow client is never sent a backlog.
/// Server to client: "welcome" {session, files, file, presets, tools, help: {keys, mouse},
/// width, height}; "volume" {file, presets, histogram: {lo, hi, counts}} for each file opened; "state"
/// {state, status, message, frame: the serial of the main frame that shows it, snapshots: their
/// names, help: whether the help is shown, slice_plane: {point, normal} of the slice view (null
/// while it is off), transfer: the transfer function as 64 [r, g, b, a]
/// samples across the histogram's range} whenever they change; "export" when the user asks to
/// save the view (Ctrl+S: the browser saves it); "error" {message, request}; and binary frames:
/// a 4-byte little-endian length, that many bytes of JSON {view, serial, width, height, scale,
/// ms, format: "jpeg"|"png", full}, then the image file's bytes. The views: "main"; "second"
/// (the erased or selected voxels alone, a third of the main view's sides, in whose pixels
/// pointer events with the value "second" are given); "slice" (an empty image while the slice
/// view is off); "overview"; "snapshot-N" (thumbnails, N from 0); "before" and "after" (the last
/// automatic transition). Every binary frame is acknowledged.
class ClientSession {
 public:
  ClientSession(FileShelf& shelf, ServeLimits limits, Replies replies);
  ~ClientSession();  // stops the worker and saves the session
  ClientSession(const ClientSession&) = delete;
  ClientSession& operator=(const ClientSession&) = delete;

  /// A message from the client (any thread): it is handled in order on the session's worker.
  void receive(nlohmann::json message);

 private:
  void work();
  void handle(const nlohmann::json& message);
  void hello(const nlohmann::json& message);
  void open(std::size_t file, const std::string& restoreName);
  void announce();  // the open file's histogram and overview
  void refuse(const nlohmann::json& message, const std::string& why);
  void step();
  void moveOn(double now);  // animations advanced, the frame asked for, the state sent
  std::string stateMessage() const;
  /// The session's state, when it changed since the last one sent.
  void sendState();
  void sendFrame(const std::string& view, std::uint64_t serial, const Image& image, double ms, double scale, bool full);
  void sendPanels();  // the second view, slice and thumbnails that changed
  void save();
  double now() const;

  FileShelf& shelf_;
  ServeLimits limits_;
  Replies replies_;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<nlohmann::json> inbox_;
  bool frameReady_ = false;  // the render thread finished a frame
  bool stop_ = false;

  // The worker's own (only it touches them).
  bool greeted_ = false;
  std::string id_;
  int width_ = 0, height_ = 0;
  std::optional<std::size_t> file_;
  std::unique_ptr<ViewerSession> session_;
  std::unique_ptr<FrameRenderer> renderer_;
  std::unique_ptr<ViewPanels> panels_;
  std::uint64_t secondShown_ = 0;
  std::uint64_t requested_ = 0, shown_ = 0;
  bool requestedAtRest_ = false;  // the last request was made with the view at rest
  std::string requestedKey_, sentState_, savedKey_;
  double lastInput_ = 0.0, restsAt_ = 0.0, msPerPixel_ = 0.0, lastAdvance_ = -1.0;
  bool inputArrived_ = false;
  Image image_, secondImage_;

  std::thread worker_;  // last: it starts once everything above is made
};

}  // namespace voxlens::serve
