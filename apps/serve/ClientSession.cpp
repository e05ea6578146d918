#include "ClientSession.h"

#include "FrameCodec.h"

#include <voxlens/sparse/Error.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <set>

namespace voxlens::serve {

namespace fs = std::filesystem;

namespace {

constexpr double kIdleSeconds = 0.15;        // after the last input, as in the window
constexpr double kSaveAfterSeconds = 2.0;    // at rest this long, a changed session is saved
constexpr int kMovingJpegQuality = 80;
constexpr int kTransferSamples = 64;  // the transfer function as the page plots it
constexpr auto kTick = std::chrono::milliseconds(10);
constexpr double kTickSeconds = std::chrono::duration<double>(kTick).count();

/// A session's name in the files beside the data: web-ID, where ID is 32 hex digits this server
/// made. A client's id is used only when it has that form, so it never makes a path of its own.
bool isSessionId(const std::string& id) {
  return id.size() == 32 && std::all_of(id.begin(), id.end(), [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

}  // namespace

std::string randomHex(int bytes) {
  std::random_device device;
  std::string hex;
  for (int i = 0; i < bytes; ++i) {
    char digits[3];
    std::snprintf(digits, sizeof digits, "%02x", unsigned(device() & 0xff));
    hex += digits;
  }
  return hex;
}

FileShelf::FileShelf(std::vector<fs::path> files) : files_(std::move(files)) {
  if (files_.empty()) throw Error("voxlens serve needs at least one file to serve");
  std::set<std::string> seen;
  for (const fs::path& file : files_) {
    std::error_code ec;
    if (!fs::exists(file, ec)) throw errorAbout(file.string(), "does not exist");
    const std::string name = file.filename().string();
    if (!seen.insert(name).second) throw errorAbout(file.string(), "has the name of another file served ('" + name + "'); clients open files by name");
    names_.push_back(name);
  }
  for (const fs::path& file : files_) volumes_.push_back(openForViewing(file));
}

std::optional<std::size_t> FileShelf::find(const nlohmann::json& file) const {
  if (file.is_number_unsigned() && file.get<std::uint64_t>() < files_.size()) return std::size_t(file.get<std::uint64_t>());
  if (file.is_string()) {
    const auto named = std::find(names_.begin(), names_.end(), file.get<std::string>());
    if (named != names_.end()) return std::size_t(named - names_.begin());
  }
  return std::nullopt;
}

ClientSession::ClientSession(FileShelf& shelf, ServeLimits limits, Replies replies)
    : shelf_(shelf), limits_(limits), replies_(std::move(replies)), worker_([this] { work(); }) {}

ClientSession::~ClientSession() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

void ClientSession::receive(nlohmann::json message) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    inbox_.push_back(std::move(message));
  }
  wake_.notify_all();
}

double ClientSession::now() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }

void ClientSession::work() {
  for (;;) {
    std::deque<nlohmann::json> batch;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait_for(lock, kTick, [&] { return stop_ || !inbox_.empty() || frameReady_; });
      if (stop_) break;
      batch.swap(inbox_);
      frameReady_ = false;
    }
    inputArrived_ = inputArrived_ || !batch.empty();
    for (const nlohmann::json& message : batch) {
      try {
        handle(message);
      } catch (const std::exception& e) {  // a message the session cannot use: said, and dropped
        refuse(message, e.what());
      }
    }
    try {
      step();
    } catch (const std::exception& e) {
      replies_.message(nlohmann::json{{"type", "error"}, {"message", e.what()}, {"request", ""}}.dump());
    }
  }
  save();
}

void ClientSession::refuse(const nlohmann::json& message, const std::string& why) {
  const std::string type = message.is_object() && message.contains("type") && message["type"].is_string() ? message["type"].get<std::string>() : "";
  replies_.message(nlohmann::json{{"type", "error"}, {"message", why}, {"request", type}}.dump());
}

void ClientSession::handle(const nlohmann::json& message) {
  const std::string type = message.at("type").get<std::string>();
  if (type == "hello") {
    if (greeted_) return refuse(message, "hello was sent already");
    return hello(message);
  }
  if (!greeted_) return refuse(message, "the first message must be a hello");
  if (type == "open") {
    const auto file = shelf_.find(message.value("file", nlohmann::json()));
    if (!file) {
      std::string names;
      for (const auto& name : shelf_.names()) names += (names.empty() ? "" : ", ") + name;
      return refuse(message, "no file " + message.value("file", nlohmann::json()).dump() + " is served here; the files are " + names);
    }
    open(*file, "");
    return announce();
  }
  if (!session_) return refuse(message, "no file is open");
  InputEvent event = InputEvent::fromJson(message, "message");
  event.time = now();
  session_->handle(event);
  lastInput_ = event.time;
  restsAt_ = std::holds_alternative<input::Release>(event.action) ? event.time : event.time + kIdleSeconds;
}

void ClientSession::hello(const nlohmann::json& message) {
  const auto side = [&](const char* name) {
    const nlohmann::json& value = message.value(name, nlohmann::json());
    if (!value.is_number_integer() || value.get<std::int64_t>() < 16 || value.get<std::int64_t>() > limits_.maxSide)
      throw Error(std::string("hello: \"") + name + "\" must be a whole number of pixels from 16 to " + std::to_string(limits_.maxSide));
    return int(value.get<std::int64_t>());
  };
  width_ = side("width");
  height_ = side("height");
  const auto file = shelf_.find(message.value("file", nlohmann::json(0u)));
  if (!file) throw Error("hello: no file " + message.value("file", nlohmann::json()).dump() + " is served here");
  const std::string asked = message.value("session", std::string());
  const bool returning = isSessionId(asked);
  id_ = returning ? asked : randomHex(16);
  greeted_ = true;
  open(*file, returning ? "web-" + id_ : "");
  nlohmann::json tools = nlohmann::json::array(), keys = nlohmann::json::array(), mouse = nlohmann::json::array();
  for (const auto& [name, does] : ViewerSession::toolHelp()) tools.push_back({{"name", name}, {"does", does}});
  for (const ViewerSession::KeyBinding& b : ViewerSession::keyBindings())
    keys.push_back({{"key", std::string(b.mods & input::kCtrl ? "ctrl+" : "") + b.key}, {"does", b.does}});
  for (const auto& [what, does] : ViewerSession::mouseHelp()) mouse.push_back({{"what", what}, {"does", does}});
  replies_.message(nlohmann::json{{"type", "welcome"},
                               {"session", id_},
                               {"files", shelf_.names()},
                               {"file", *file},
                               {"presets", session_->presetNames()},
                               {"tools", tools},
                               {"help", {{"keys", keys}, {"mouse", mouse}}},
                               {"width", width_},
                               {"height", height_}}
                    .dump());
  announce();
}

void ClientSession::open(std::size_t file, const std::string& restoreName) {
  save();
  const Volume& volume = shelf_.volume(file);
  renderer_.reset();
  panels_.reset();
  session_ = std::make_unique<ViewerSession>(volume, width_, height_);
  const auto frameDone = [this] {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      frameReady_ = true;
    }
    wake_.notify_all();
  };
  renderer_ = std::make_unique<FrameRenderer>(volume, frameDone);
  panels_ = std::make_unique<ViewPanels>(volume, *session_, frameDone);
  if (!restoreName.empty()) session_->restoreSession(shelf_.path(file), restoreName);
  file_ = file;
  requestedKey_.clear();
  sentState_.clear();
  savedKey_ = session_->viewKey();
  requested_ = shown_ = secondShown_ = 0;
}

void ClientSession::announce() {
  const Histogram& histogram = session_->info().histogram;
  replies_.message(nlohmann::json{{"type", "volume"},
                                  {"file", *file_},
                                  {"presets", session_->presetNames()},
                                  {"histogram", {{"lo", histogram.lo}, {"hi", histogram.hi}, {"counts", histogram.counts}}}}
                       .dump());
  sendFrame("overview", 0, panels_->overview(), 0.0, 1.0, true);
}

void ClientSession::step() {
  if (!session_) return;
  const double t = now();
  // The view moves on input and once a tick (animations); a finished frame, which also wakes the
  // worker, goes out at once without another frame being asked for.
  if (inputArrived_ || t - lastAdvance_ >= kTickSeconds) {
    inputArrived_ = false;
    lastAdvance_ = t;
    moveOn(t);
  }
  double ms = 0.0, frameScale = 1.0;
  if (renderer_->take(shown_, image_, ms, frameScale)) {
    msPerPixel_ = ms / std::max(1.0, double(image_.width) * double(image_.height));
    sendFrame("main", shown_, image_, ms, frameScale, requestedAtRest_ && shown_ == requested_);
  }
  sendPanels();
}

void ClientSession::sendPanels() {
  if (panels_->takeSecond(secondImage_)) sendFrame("second", ++secondShown_, secondImage_, 0.0, 1.0, requestedAtRest_);
  const ViewPanels::Changes changed = panels_->update(*session_);
  if (changed.slice && panels_->slice().width > 0) sendFrame("slice", 0, panels_->slice(), 0.0, 1.0, true);
  if (changed.snapshots) {
    const auto& thumbnails = panels_->snapshots();
    for (std::size_t i = 0; i < thumbnails.size(); ++i) sendFrame("snapshot-" + std::to_string(i), 0, thumbnails[i], 0.0, 1.0, true);
  }
  if (changed.instants) {
    sendFrame("before", 0, panels_->instants().first, 0.0, 1.0, true);
    sendFrame("after", 0, panels_->instants().second, 0.0, 1.0, true);
  }
}

void ClientSession::moveOn(double t) {
  session_->advance(t);
  if (session_->takeExportRequest()) {
    replies_.message(nlohmann::json{{"type", "export"}}.dump());
    session_->say("the browser saves the view as a PNG");
  }
  const bool interactive = session_->dragging() || session_->animating() || t < restsAt_;
  const double scale = interactive ? interactiveScale(msPerPixel_, width_, height_) : 1.0;
  // At rest the view is rendered again even when its moving frames were already at full
  // resolution: the rest frame is the lossless one.
  const std::string key = session_->viewKey() + std::to_string(scale) + (interactive ? " moving" : " at rest");
  if (key != requestedKey_) {
    requestedKey_ = key;
    requestedAtRest_ = !interactive;
    FrameRequest request = mainViewRequest(*session_, scale);
    request.serial = ++requested_;
    renderer_->request(std::move(request));
    panels_->requestSecond(*session_);
  }
  // While a frame is in the works, the state goes out with it (sendFrame()). Sent on every move,
  // the states of a slow first frame filled the sockets' buffers, and a slow client read them
  // all before that frame (18 of them: 2.7 s on a link that reads a message every 150 ms).
  if (shown_ == requested_) sendState();
  if (!interactive && t - lastInput_ > kSaveAfterSeconds) save();
}

void ClientSession::sendState() {
  std::string state = stateMessage();
  if (state == sentState_) return;
  sentState_ = state;
  replies_.state(std::move(state));
}

std::string ClientSession::stateMessage() const {
  nlohmann::json snapshots = nlohmann::json::array(), transfer = nlohmann::json::array();
  for (const Snapshot& snapshot : session_->snapshots()) snapshots.push_back(snapshot.name);
  nlohmann::json slicePlane;  // null while the slice view is off
  if (session_->sliceView()) {
    const auto [point, normal] = session_->slicePlane();
    slicePlane = {{"point", {point.x(), point.y(), point.z()}}, {"normal", {normal.x(), normal.y(), normal.z()}}};
  }
  const Histogram& histogram = session_->info().histogram;
  const TransferFunction tf = session_->transferFunction();
  for (int i = 0; i < kTransferSamples; ++i) {
    const double value = histogram.lo + (histogram.hi - histogram.lo) * (i + 0.5) / kTransferSamples;
    const Rgba c = tf.evaluate(float(value));
    transfer.push_back({c.r, c.g, c.b, c.a});
  }
  // "frame": the serial of the frame that shows this state (or a newer one will).
  return nlohmann::json{{"type", "state"},
                        {"state", session_->state()},
                        {"status", session_->status()},
                        {"message", session_->message()},
                        {"frame", requested_},
                        {"snapshots", snapshots},
                        {"help", session_->helpShown()},
                        {"slice_plane", slicePlane},
                        {"transfer", transfer}}
      .dump();
}

void ClientSession::sendFrame(const std::string& view, std::uint64_t serial, const Image& image, double ms, double scale,
                              bool full) {
  sendState();  // the state a frame shows comes before it
  std::string encoded;
  if (full) {
    const std::vector<unsigned char> png = encodePng(image);
    encoded.assign(png.begin(), png.end());
  } else {
    encoded = encodeJpeg(image, kMovingJpegQuality);
  }
  const std::string header = nlohmann::json{{"view", view}, {"serial", serial}, {"width", image.width}, {"height", image.height},
                                            {"scale", scale}, {"ms", ms}, {"format", full ? "png" : "jpeg"}, {"full", full}}
                                 .dump();
  std::string message(4, '\0');
  const auto length = std::uint32_t(header.size());
  for (int i = 0; i < 4; ++i) message[std::size_t(i)] = char((length >> (8 * i)) & 0xff);
  message += header;
  message += encoded;
  replies_.frame(view, std::move(message));
}

void ClientSession::save() {
  if (!session_ || !file_ || session_->viewKey() == savedKey_) return;
  try {
    session_->saveSession(shelf_.path(*file_), "web-" + id_);
  } catch (const Error& e) {
    session_->say(e.what());
  }
  savedKey_ = session_->viewKey();
}

}  // namespace voxlens::serve
