#include "ServeClient.h"

#include <algorithm>
#include <deque>
#include <optional>
#include <stdexcept>

namespace voxlens::serve {

namespace beast = boost::beast;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using Clock = std::chrono::steady_clock;

namespace {

constexpr auto kMoveEvery = std::chrono::milliseconds(20);

}  // namespace

bool isMainView(const ServerMessage& m) { return !m.text && m.json.at("view") == "main"; }

std::uint32_t frameHeaderLength(const std::string& frame) {
  std::uint32_t length = 0;
  for (int i = 3; i >= 0; --i) length = length << 8 | std::uint8_t(frame[std::size_t(i)]);
  return length;
}

ServeClient::ServeClient(std::uint16_t port, const std::string& token, std::chrono::seconds longestWait)
    : ws_(ioc_), longestWait_(longestWait) {
  ws_.next_layer().connect({net::ip::make_address("127.0.0.1"), port});
  ws_.next_layer().set_option(tcp::no_delay(true));  // acknowledgements go at once, as a browser's do
  ws_.handshake("127.0.0.1", "/socket?token=" + token);
}

void ServeClient::sendText(const std::string& text) {
  ws_.text(true);
  ws_.write(net::buffer(text));
}

void ServeClient::sendBinary(const std::string& bytes) {
  ws_.binary(true);
  ws_.write(net::buffer(bytes));
}

nlohmann::json ServeClient::hello(int width, int height, nlohmann::json more) {
  more["type"] = "hello";
  more["width"] = width;
  more["height"] = height;
  send(more);
  return until("welcome");
}

ServerMessage ServeClient::read() {
  beast::flat_buffer buffer;
  beast::error_code ec;
  bool done = false;
  ws_.async_read(buffer, [&](beast::error_code e, std::size_t) {
    ec = e;
    done = true;
  });
  ioc_.restart();
  ioc_.run_for(longestWait_);
  if (!done) {  // end the read before its buffer goes
    beast::get_lowest_layer(ws_).close();
    ioc_.restart();
    ioc_.run();
    throw std::runtime_error("no message from voxlens serve within " + std::to_string(longestWait_.count()) + " s");
  }
  if (ec) throw beast::system_error(ec);
  const std::string bytes = beast::buffers_to_string(buffer.data());
  ServerMessage m;
  m.text = ws_.got_text();
  if (m.text) {
    m.json = nlohmann::json::parse(bytes);
    if (m.json.at("type") == "state") {
      lastState_ = m.json.at("state");
      lastStateFrame_ = m.json.at("frame").get<std::uint64_t>();
    }
    return m;
  }
  const std::uint32_t length = frameHeaderLength(bytes);
  m.json = nlohmann::json::parse(bytes.substr(4, length));
  m.image = bytes.substr(4 + length);
  send({{"type", "frame-ack"}});
  if (isMainView(m)) lastFrame_ = m;
  return m;
}

nlohmann::json ServeClient::until(const std::string& type) {
  for (;;) {
    const ServerMessage m = read();
    if (m.text && m.json.at("type") == type) return m.json;
  }
}

ServerMessage ServeClient::untilFullFrame(nlohmann::json* state) {
  // The frame last read may be it already (the view at rest sends no more).
  for (ServerMessage m = lastFrame_;; m = read()) {
    if (isMainView(m) && m.json.at("full").get<bool>() && m.json.at("serial").get<std::uint64_t>() >= lastStateFrame_) {
      if (state) *state = lastState_;
      return m;
    }
  }
}

nlohmann::json ServeClient::untilState(const std::function<bool(const nlohmann::json&)>& done) {
  for (;;) {
    const ServerMessage m = read();
    if (m.text && m.json.at("type") == "state" && done(m.json.at("state"))) return m.json.at("state");
  }
}

std::pair<double, double> ServeClient::latencyOf(const nlohmann::json& event) {
  const std::uint64_t before = untilFullFrame().json.at("serial").get<std::uint64_t>();
  const auto sent = Clock::now();
  send(event);
  for (;;) {
    const ServerMessage m = read();
    if (isMainView(m) && m.json.at("serial").get<std::uint64_t>() > before)
      return {std::chrono::duration<double>(Clock::now() - sent).count(), m.json.at("ms").get<double>()};
  }
}

bool ServeClient::closedWithin(double seconds) {
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  try {
    while (Clock::now() < end) read();
  } catch (const beast::system_error&) {
    return Clock::now() < end;
  }
  return false;
}

ServeClient::Drag ServeClient::drag(double seconds, std::chrono::milliseconds readPause, int width, int height) {
  Drag d;
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  auto lastFrame = Clock::now();
  std::optional<Clock::time_point> firstUnshownInput;  // the first move since the last frame
  net::steady_timer tick(ioc_), pause(ioc_);
  beast::flat_buffer buffer;
  // One write at a time: the moves, and the acknowledgement of each frame read.
  std::deque<std::string> outgoing;
  std::string out;
  bool writing = false;
  std::function<void()> flush = [&] {
    if (writing || outgoing.empty()) return;
    out = std::move(outgoing.front());
    outgoing.pop_front();
    writing = true;
    ws_.text(true);
    ws_.async_write(net::buffer(out), [&](beast::error_code ec, std::size_t) {
      writing = false;
      if (!ec) flush();
    });
  };
  // Back and forth across the middle half of the view, a pixel and a half a move.
  int step = 0;
  const int span = std::max(2, width / 2);
  std::function<void()> sendNext = [&] {
    tick.expires_after(kMoveEvery);
    tick.async_wait([&](beast::error_code ec) {
      if (ec || Clock::now() > end) return;
      const int along = (step * 3 / 2) % (2 * span);
      const double x = width / 4.0 + (along < span ? along : 2 * span - along), y = height / 2.0 + step % 7;
      outgoing.push_back(nlohmann::json{{"type", step == 0 ? "press" : "move"}, {"x", x}, {"y", y}}.dump());
      ++step;
      if (!firstUnshownInput) firstUnshownInput = Clock::now();
      flush();
      sendNext();
    });
  };
  std::function<void()> readNext = [&] {
    ws_.async_read(buffer, [&](beast::error_code ec, std::size_t) {
      if (ec) {  // the socket closed under it at the end is no error
        if (ec != net::error::operation_aborted) ++d.errors;
        return;
      }
      const std::string bytes = beast::buffers_to_string(buffer.data());
      buffer.consume(buffer.size());
      if (!ws_.got_text()) {
        const std::uint32_t length = frameHeaderLength(bytes);
        const nlohmann::json header = nlohmann::json::parse(bytes.substr(4, length));
        const auto serial = header.at("serial").get<std::uint64_t>();
        outgoing.push_back(R"({"type": "frame-ack"})");
        flush();
        if (header.at("view") != "main") return readNext();
        const auto now = Clock::now();
        d.increasing = d.increasing && serial > d.lastSerial;
        if (d.lastSerial && serial > d.lastSerial + 1) d.skipped += serial - d.lastSerial - 1;
        d.lastSerial = serial;
        ++d.frames;
        d.bytes += double(bytes.size() - 4 - length);
        d.renderMs.push_back(header.at("ms").get<double>());
        d.scales.push_back(header.at("scale").get<double>());
        if (firstUnshownInput) d.latencies.push_back(std::chrono::duration<double>(now - *firstUnshownInput).count());
        firstUnshownInput.reset();
        d.longestGapSeconds = std::max(d.longestGapSeconds, std::chrono::duration<double>(now - lastFrame).count());
        lastFrame = now;
      } else if (nlohmann::json::parse(bytes).at("type") == "error") {
        ++d.errors;
      }
      if (Clock::now() > end) return;
      if (readPause.count() == 0) return readNext();
      pause.expires_after(readPause);
      pause.async_wait([&](beast::error_code) { readNext(); });
    });
  };
  sendNext();
  readNext();
  ioc_.restart();
  ioc_.run_until(end + std::chrono::seconds(2));
  tick.cancel();
  pause.cancel();
  beast::get_lowest_layer(ws_).close();
  ioc_.restart();
  ioc_.run();
  return d;
}

}  // namespace voxlens::serve
