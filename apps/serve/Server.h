/// @file Server.h
/// @brief `voxlens serve`: the lens viewer in a web browser. An HTTP and WebSocket server
/// (Boost.Beast) serves one page built into the binary; each client that connects gets its own
/// ViewerSession (the desktop viewer's model) and render thread, sends the viewer's typed events
/// and receives the newest frame, never a queue of stale ones. Every request must carry the
/// access token made at start; clients may open only the files named on the command line.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace voxlens::serve {

/// What one client may send and hold.
struct ServeLimits {
  std::size_t messageBytes = 64 * 1024;  ///< a larger message gets an error and is dropped
  double eventsPerSecond = 240.0;        ///< messages over this rate (in any one second) are dropped
  int clients = 8;                       ///< clients at once; more get HTTP 503
  double idleSeconds = 600.0;            ///< a socket that sends nothing this long is closed
  int maxSide = 4096;                    ///< the largest view a client may ask for, pixels a side
};

struct ServeOptions {
  std::vector<std::filesystem::path> files;  ///< what clients may open (.vdb or scans ingest reads)
  std::string bind = "127.0.0.1";
  std::uint16_t port = 8080;                 ///< 0: any free port (port() says which)
  std::string token;                         ///< empty: a random one
  ServeLimits limits;
};

/// A server listening on its address from construction until stop() or destruction.
class Server {
 public:
  /// Checks and reads the files (each must exist, be readable and be unique by name), binds and
  /// listens.
  /// @throw Error for a missing or unreadable file, a name given twice, or an address that cannot be bound.
  explicit Server(ServeOptions options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  std::uint16_t port() const;
  const std::string& token() const;
  /// The page's address with the token, as the user opens it.
  std::string url() const;
  /// Serves on `threads` threads until stop() (from any thread, or a signal handler's flag
  /// polled by the caller).
  void run(int threads = 2);
  void stop();

  struct State;

 private:
  std::shared_ptr<State> state_;
};

}  // namespace voxlens::serve
