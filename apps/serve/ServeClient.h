/// @file ServeClient.h
/// @brief A client of `voxlens serve`'s protocol (ClientSession.h) over a WebSocket (Boost.Beast),
/// as the page speaks it: the tests and the benchmark drive the server with it. Single-threaded;
/// every wait is bounded, so that a server that stops answering fails the caller, not hangs it.
#pragma once

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace voxlens::serve {

/// A message from the server: JSON text, or a frame (its JSON header and its image file's bytes).
struct ServerMessage {
  bool text = true;
  nlohmann::json json;
  std::string image;
};

/// Whether a message is a frame of the main view (not of a panel beside it).
bool isMainView(const ServerMessage& m);

/// A frame message's first 4 bytes: the length of its JSON header, little-endian.
std::uint32_t frameHeaderLength(const std::string& frame);

class ServeClient {
 public:
  /// Connects to 127.0.0.1:port and opens the socket with the token. A read waits at most
  /// `longestWait` for a message (a server making its first frames of a large volume, for several
  /// clients at once, on few cores, may need more than the default).
  /// @throw boost::system::system_error when the server refuses it.
  ServeClient(std::uint16_t port, const std::string& token, std::chrono::seconds longestWait = std::chrono::seconds(15));

  void send(const nlohmann::json& message) { sendText(message.dump()); }
  void sendText(const std::string& text);
  void sendBinary(const std::string& bytes);
  /// hello (with `more`'s fields) for a view of width x height; returns the welcome.
  nlohmann::json hello(int width, int height, nlohmann::json more = nlohmann::json::object());

  /// The next message; a frame is acknowledged, as the page does once it drew it.
  /// @throw std::runtime_error when nothing comes within the longest wait; boost::system::system_error when
  /// the socket closes.
  ServerMessage read();
  /// Reads until a text message of this type (frames and other texts pass by).
  nlohmann::json until(const std::string& type);
  /// Reads until a full frame of the last state read (or a newer one); `state` gets that state.
  ServerMessage untilFullFrame(nlohmann::json* state = nullptr);
  /// Reads until a state for which `done` holds; returns it.
  nlohmann::json untilState(const std::function<bool(const nlohmann::json&)>& done);
  /// From the view at rest: the seconds from sending `event` to the first frame after it, and
  /// that frame's render time on the server (ms).
  std::pair<double, double> latencyOf(const nlohmann::json& event);
  /// Whether the server closes the socket within `seconds` (messages before that pass by).
  bool closedWithin(double seconds);

  /// What a client saw while it dragged.
  struct Drag {
    int frames = 0, errors = 0;
    std::uint64_t lastSerial = 0, skipped = 0;  ///< frames the server dropped for this client
    bool increasing = true;                     ///< every frame newer than the one before
    double longestGapSeconds = 0.0;             ///< between two frames
    double bytes = 0.0;                         ///< of all frames
    /// Per frame, from the first input it was the first frame after, to its arrival (seconds).
    std::vector<double> latencies;
    std::vector<double> renderMs;               ///< the server's render time of each frame
    std::vector<double> scales;                 ///< each frame's resolution scale
  };
  /// Drags across a width x height view for `seconds` (a move every 20 ms, as a mouse sends
  /// them) while it reads what comes, pausing `readPause` before each read (a slow client).
  /// Closes the socket at the end.
  Drag drag(double seconds, std::chrono::milliseconds readPause, int width, int height);

 private:
  boost::asio::io_context ioc_;
  boost::beast::websocket::stream<boost::asio::ip::tcp::socket> ws_;
  std::chrono::seconds longestWait_;
  nlohmann::json lastState_;          // the last state read
  std::uint64_t lastStateFrame_ = 0;  // the serial of the frame that shows it
  ServerMessage lastFrame_{true, {}, {}};  // the last frame read (none yet: a text)
};

}  // namespace voxlens::serve
