// The network side of `voxlens serve` (Boost.Beast over Asio): HTTP requests answered with the
// page, 401 or 404; the socket upgraded, its messages checked (size, rate, JSON) before they
// reach a ClientSession; what a session sends written one message at a time, the newest frame
// replacing any frame not yet started.
#include "Server.h"

#include "ClientSession.h"

#include <voxlens/sparse/Error.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <thread>

namespace voxlens::serve {

extern const char* const kPage;  // page/index.html, built in (ServePage.cpp.in)

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

constexpr std::size_t kRequestBytes = 8 * 1024;        // an HTTP request's header and body
constexpr std::size_t kHardMessageBytes = 1 << 24;     // past this Beast closes the socket (1009)
constexpr std::size_t kQueuedMessages = 64;            // welcomes and errors; a flooder loses its oldest
constexpr int kFramesInFlight = 2;                     // sent and not yet acknowledged: one drawn, one on its way
constexpr auto kHttpTimeout = std::chrono::seconds(30);

}  // namespace

struct Server::State {
  explicit State(ServeOptions o) : options(std::move(o)), shelf(options.files), acceptor(net::make_strand(ioc)) {
    token = options.token.empty() ? randomHex(16) : options.token;
  }
  ServeOptions options;
  FileShelf shelf;
  std::string token;
  std::atomic<int> clients{0};
  net::io_context ioc;
  tcp::acceptor acceptor;
  // Sessions' workers post their replies to the io_context only while it serves: stop() closes
  // this under the lock, so that nothing is posted once it stops.
  std::mutex postMutex;
  bool serving = true;
  // How to close each open connection, so that the server can end them all when it goes.
  std::mutex connectionsMutex;
  std::map<const void*, std::function<void()>> closers;

  void opened(const void* connection, std::function<void()> close) {
    std::lock_guard<std::mutex> lock(connectionsMutex);
    closers[connection] = std::move(close);
  }
  void closed(const void* connection) {
    std::lock_guard<std::mutex> lock(connectionsMutex);
    closers.erase(connection);
  }
};

namespace {

using Request = http::request<http::string_body>;

/// What a client session sends: messages in turn; only the newest state, and the newest frame
/// of each view.
enum class Outgoing { Message, State };
using Response = http::response<http::string_body>;

Response answer(unsigned version, bool keepAlive, http::status status, std::string body, const char* type) {
  Response res{status, version};
  res.set(http::field::server, "voxlens");
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.set("X-Content-Type-Options", "nosniff");
  res.set("X-Frame-Options", "DENY");
  res.keep_alive(keepAlive);
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

/// The path of a request target and the value of its token parameter.
std::pair<std::string, std::string> pathAndToken(const std::string& target) {
  const auto query = target.find('?');
  const std::string path = target.substr(0, query);
  std::string token;
  if (query != std::string::npos) {
    const std::string params = target.substr(query + 1);
    for (std::size_t at = 0; at <= params.size();) {
      const auto end = std::min(params.find('&', at), params.size());
      const std::string param = params.substr(at, end - at);
      if (param.rfind("token=", 0) == 0) token = param.substr(6);
      at = end + 1;
    }
  }
  return {path, token};
}

/// A frame's acknowledgement: a small {"type":"frame-ack"}, told apart before the rate limit.
bool isAcknowledgement(const std::string& text) {
  if (text.size() > 64) return false;
  const nlohmann::json message = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  return message.is_object() && message.value("type", std::string()) == "frame-ack";
}

/// Compares in time that does not depend on where the strings differ.
bool sameToken(const std::string& given, const std::string& token) {
  if (given.size() != token.size()) return false;
  unsigned char differ = 0;
  for (std::size_t i = 0; i < token.size(); ++i) differ |= static_cast<unsigned char>(given[i] ^ token[i]);
  return differ == 0;
}

/// One client's socket: what it receives goes, checked, to its ClientSession; what the session
/// replies is written in order, texts first, and only the newest frame.
class SocketSession : public std::enable_shared_from_this<SocketSession> {
 public:
  SocketSession(tcp::socket&& socket, std::shared_ptr<Server::State> state) : ws_(std::move(socket)), state_(std::move(state)) {
    ++state_->clients;
  }
  ~SocketSession() {
    client_.reset();  // its worker stops (and saves) before the count goes down
    --state_->clients;
    state_->closed(this);
  }

  void run(Request request) {
    const auto idle = std::chrono::milliseconds(std::int64_t(state_->options.limits.idleSeconds * 1000.0));
    ws_.set_option(websocket::stream_base::timeout{std::chrono::seconds(30), idle, false});
    ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& res) { res.set(http::field::server, "voxlens"); }));
    ws_.read_message_max(kHardMessageBytes);
    state_->opened(this, [weak = weak_from_this(), executor = ws_.get_executor()] {
      net::post(executor, [weak] {
        if (const auto self = weak.lock()) beast::get_lowest_layer(self->ws_).close();
      });
    });
    ws_.async_accept(request, beast::bind_front_handler(&SocketSession::onAccept, shared_from_this()));
  }

 private:
  void onAccept(beast::error_code ec) {
    if (ec) return;
    const std::weak_ptr<SocketSession> weak = shared_from_this();
    const auto executor = ws_.get_executor();
    const std::shared_ptr<Server::State> state = state_;
    // From the session's worker: posted to this socket's strand, while the server serves.
    const auto poster = [weak, executor, state](Outgoing kind) {
      return [weak, executor, state, kind](std::string message) {
        std::lock_guard<std::mutex> lock(state->postMutex);
        if (!state->serving) return;
        net::post(executor, [weak, kind, message = std::move(message)]() mutable {
          if (const auto self = weak.lock()) self->queue(std::move(message), kind);
        });
      };
    };
    const auto framePoster = [weak, executor, state](std::string view, std::string frame) {
      std::lock_guard<std::mutex> lock(state->postMutex);
      if (!state->serving) return;
      net::post(executor, [weak, view = std::move(view), frame = std::move(frame)]() mutable {
        if (const auto self = weak.lock()) self->queueFrame(std::move(view), std::move(frame));
      });
    };
    client_ = std::make_unique<ClientSession>(state_->shelf, state_->options.limits,
                                              Replies{poster(Outgoing::Message), poster(Outgoing::State), framePoster});
    read();
  }

  void read() { ws_.async_read(buffer_, beast::bind_front_handler(&SocketSession::onRead, shared_from_this())); }

  void onRead(beast::error_code ec, std::size_t bytes) {
    if (ec) return;  // closed, idle past the limit, or a message past the hard limit (Beast closes with 1009)
    std::string text = beast::buffers_to_string(buffer_.data());
    buffer_.consume(buffer_.size());
    const ServeLimits& limits = state_->options.limits;
    if (!ws_.got_text()) {
      refuse("a binary message: the protocol's messages are JSON text");
    } else if (isAcknowledgement(text)) {
      acknowledged();  // never dropped, whatever the rate: a dropped one would stall the frames
    } else if (bytes > limits.messageBytes) {
      refuse("a message of " + std::to_string(bytes) + " bytes, over the limit of " + std::to_string(limits.messageBytes) + ": dropped");
    } else if (!withinRate()) {
      if (!warnedThisSecond_) refuse("more than " + std::to_string(int(limits.eventsPerSecond)) + " messages a second: dropped");
      warnedThisSecond_ = true;
    } else {
      nlohmann::json message = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
      if (!message.is_object() || !message.contains("type") || !message["type"].is_string())
        refuse(message.is_discarded() ? "a message that is not JSON: dropped" : "a message that is not a JSON object with a \"type\": dropped");
      else
        client_->receive(std::move(message));
    }
    read();
  }

  /// The client has drawn a frame: the next may go. Frames wait for this, so that a client on a
  /// slow link is sent the newest frame when it can take one, not a backlog in the sockets' buffers.
  void acknowledged() {
    if (framesInFlight_ > 0) --framesInFlight_;
    if (!writing_) writeNext();
  }

  bool withinRate() {
    const auto now = std::chrono::steady_clock::now();
    if (now - windowStart_ >= std::chrono::seconds(1)) {
      windowStart_ = now;
      inWindow_ = 0;
      warnedThisSecond_ = false;
    }
    return ++inWindow_ <= state_->options.limits.eventsPerSecond;
  }

  void refuse(const std::string& why) {
    queue(nlohmann::json{{"type", "error"}, {"message", why}, {"request", ""}}.dump(), Outgoing::Message);
  }

  /// The newest frame of a view: one of it not yet started is dropped.
  void queueFrame(std::string view, std::string frame) {
    pendingFrames_[std::move(view)] = std::move(frame);
    if (!writing_) writeNext();
  }

  void queue(std::string message, Outgoing kind) {
    if (kind == Outgoing::State) {
      pendingState_ = std::move(message);
    } else {
      messages_.push_back(std::move(message));
      if (messages_.size() > kQueuedMessages) messages_.pop_front();
    }
    if (!writing_) writeNext();
  }

  /// Messages first, then the newest state, then the newest frames, the main view's first; states
  /// and frames only while the client has drawn all but one of the frames sent before (states
  /// change with every step of a drag: unchecked, they too would fill the sockets' buffers of a
  /// slow client).
  void writeNext() {
    auto out = std::make_shared<std::string>();
    const bool clientKeepsUp = framesInFlight_ < kFramesInFlight;
    if (!messages_.empty()) {
      *out = std::move(messages_.front());
      messages_.pop_front();
      ws_.text(true);
    } else if (pendingState_ && clientKeepsUp) {
      *out = std::move(*pendingState_);
      pendingState_.reset();
      ws_.text(true);
    } else if (!pendingFrames_.empty() && clientKeepsUp) {
      const auto main = pendingFrames_.find("main");
      const auto next = main != pendingFrames_.end() ? main : pendingFrames_.begin();
      *out = std::move(next->second);
      pendingFrames_.erase(next);
      ++framesInFlight_;
      ws_.binary(true);
    } else {
      writing_ = false;
      return;
    }
    writing_ = true;
    ws_.async_write(net::buffer(*out), [self = shared_from_this(), out](beast::error_code ec, std::size_t) {
      if (ec) return;
      self->writeNext();
    });
  }

  websocket::stream<beast::tcp_stream> ws_;
  std::shared_ptr<Server::State> state_;
  beast::flat_buffer buffer_;
  std::unique_ptr<ClientSession> client_;
  std::deque<std::string> messages_;
  std::optional<std::string> pendingState_;
  std::map<std::string, std::string> pendingFrames_;  // by view
  bool writing_ = false;
  int framesInFlight_ = 0;
  std::chrono::steady_clock::time_point windowStart_{};
  int inWindow_ = 0;
  bool warnedThisSecond_ = false;
};

/// One HTTP connection: requests answered in turn until one upgrades to the socket.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& socket, std::shared_ptr<Server::State> state) : stream_(std::move(socket)), state_(std::move(state)) {
    // Frames follow small state messages: Nagle's algorithm would hold them for the client's
    // delayed acknowledgement (40 ms).
    beast::error_code ignored;
    stream_.socket().set_option(tcp::no_delay(true), ignored);
  }
  ~HttpSession() { state_->closed(this); }

  void run() {
    state_->opened(this, [weak = weak_from_this(), executor = stream_.get_executor()] {
      net::post(executor, [weak] {
        if (const auto self = weak.lock()) self->stream_.close();
      });
    });
    net::dispatch(stream_.get_executor(), beast::bind_front_handler(&HttpSession::read, shared_from_this())); }

 private:
  void read() {
    parser_.emplace();
    parser_->header_limit(kRequestBytes);
    parser_->body_limit(kRequestBytes);
    stream_.expires_after(kHttpTimeout);
    http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::onRead, shared_from_this()));
  }

  void onRead(beast::error_code ec, std::size_t) {
    if (ec == http::error::end_of_stream) return close();
    if (ec && ec.category() == http::make_error_code(http::error::bad_target).category())
      return send(answer(11, false, http::status::bad_request, "voxlens serve: a malformed HTTP request\n", "text/plain"));
    if (ec) return;
    Request request = parser_->release();
    const auto [path, token] = pathAndToken(std::string(request.target()));
    const unsigned version = request.version();
    const bool keepAlive = request.keep_alive();
    if (!sameToken(token, state_->token))
      return send(answer(version, false, http::status::unauthorized,
                         "voxlens serve: this address needs its access token: open the URL voxlens serve printed\n", "text/plain"));
    if (request.method() != http::verb::get)
      return send(answer(version, false, http::status::method_not_allowed, "voxlens serve: only GET\n", "text/plain"));
    if (path == "/socket" && websocket::is_upgrade(request)) {
      if (state_->clients >= state_->options.limits.clients)
        return send(answer(version, false, http::status::service_unavailable,
                           "voxlens serve: " + std::to_string(state_->options.limits.clients) + " clients are connected, the most it takes\n",
                           "text/plain"));
      stream_.expires_never();
      std::make_shared<SocketSession>(stream_.release_socket(), state_)->run(std::move(request));
      return;
    }
    if (path == "/" || path == "/index.html") return send(answer(version, keepAlive, http::status::ok, kPage, "text/html; charset=utf-8"));
    send(answer(version, keepAlive, http::status::not_found, "voxlens serve: no such page\n", "text/plain"));
  }

  void send(Response response) {
    auto out = std::make_shared<Response>(std::move(response));
    http::async_write(stream_, *out, [self = shared_from_this(), out](beast::error_code ec, std::size_t) {
      if (ec) return;
      if (out->need_eof()) return self->close();
      self->read();
    });
  }

  void close() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
  }

  beast::tcp_stream stream_;
  std::shared_ptr<Server::State> state_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
};

void accept(const std::shared_ptr<Server::State>& state) {
  state->acceptor.async_accept(net::make_strand(state->ioc), [state](beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted) return;
    if (!ec) std::make_shared<HttpSession>(std::move(socket), state)->run();
    accept(state);
  });
}

}  // namespace

Server::Server(ServeOptions options) : state_(std::make_shared<State>(std::move(options))) {
  const ServeOptions& o = state_->options;
  beast::error_code ec;
  const net::ip::address address = net::ip::make_address(o.bind, ec);
  if (ec) throw Error("--bind " + o.bind + ": not an IP address");
  const tcp::endpoint endpoint(address, o.port);
  const std::string where = o.bind + ":" + std::to_string(o.port);
  tcp::acceptor& acceptor = state_->acceptor;
  if (acceptor.open(endpoint.protocol(), ec) || acceptor.set_option(net::socket_base::reuse_address(true), ec) ||
      acceptor.bind(endpoint, ec) || acceptor.listen(net::socket_base::max_listen_connections, ec))
    throw Error("cannot listen on " + where + ": " + ec.message());
  accept(state_);
}

Server::~Server() {
  stop();
  // Every connection is closed and its handlers run to their end, so that each client's session
  // stops its worker and is saved, and nothing is left holding the server's state.
  beast::error_code ignored;
  state_->acceptor.close(ignored);
  {
    std::lock_guard<std::mutex> lock(state_->connectionsMutex);
    for (const auto& [connection, close] : state_->closers) close();
  }
  state_->ioc.restart();
  state_->ioc.run();
}

std::uint16_t Server::port() const { return state_->acceptor.local_endpoint().port(); }

const std::string& Server::token() const { return state_->token; }

std::string Server::url() const {
  const std::string host = state_->options.bind == "0.0.0.0" ? "127.0.0.1" : state_->options.bind;
  return "http://" + host + ":" + std::to_string(port()) + "/?token=" + state_->token;
}

void Server::run(int threads) {
  std::vector<std::thread> others;
  for (int i = 1; i < threads; ++i) others.emplace_back([this] { state_->ioc.run(); });
  state_->ioc.run();
  for (std::thread& t : others) t.join();
}

void Server::stop() {
  {
    std::lock_guard<std::mutex> lock(state_->postMutex);
    state_->serving = false;
  }
  state_->ioc.stop();
}

}  // namespace voxlens::serve
