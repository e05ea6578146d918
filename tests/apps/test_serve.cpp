// voxlens serve over loopback, driven by a WebSocket client written here with Boost.Beast: the
// token on every request, a client's own session, its frames against `voxlens render`, and every
// kind of bad message refused on the socket and dropped.
#include "TestUtil.h"

#include "Server.h"
#include "ServeClient.h"

#include <voxlens/ingest/Synth.h>
#include <voxlens/sparse/Volume.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <iomanip>
#include <optional>
#include <sstream>
#include <thread>

namespace voxlens {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using test::TempDir;
namespace fs = std::filesystem;

constexpr int kWidth = 160, kHeight = 90;

/// A server on a free loopback port, serving on its own thread for the test's length.
class RunningServer {
 public:
  explicit RunningServer(serve::ServeOptions options) : server_(prepared(std::move(options))), thread_([this] { server_.run(); }) {}
  ~RunningServer() {
    server_.stop();
    thread_.join();
  }
  std::uint16_t port() const { return server_.port(); }
  const std::string& token() const { return server_.token(); }

 private:
  static serve::ServeOptions prepared(serve::ServeOptions options) {
    options.port = 0;
    return options;
  }
  serve::Server server_;
  std::thread thread_;
};

/// One request over its own connection: the status and the body. With `upgrade`, a WebSocket
/// handshake's request (Beast's client does not keep the response of a declined one).
std::pair<unsigned, std::string> get(std::uint16_t port, const std::string& target, http::verb verb = http::verb::get,
                                     bool upgrade = false) {
  net::io_context ioc;
  tcp::socket socket(ioc);
  socket.connect({net::ip::make_address("127.0.0.1"), port});
  http::request<http::string_body> request{verb, target, 11};
  request.set(http::field::host, "127.0.0.1");
  if (upgrade) {
    request.set(http::field::connection, "Upgrade");
    request.set(http::field::upgrade, "websocket");
    request.set(http::field::sec_websocket_version, "13");
    request.set(http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
  }
  http::write(socket, request);
  beast::flat_buffer buffer;
  http::response<http::string_body> response;
  http::read(socket, buffer, response);
  return {response.result_int(), response.body()};
}


using Client = serve::ServeClient;
using Message = serve::ServerMessage;

serve::ServeOptions serving(const fs::path& file) {
  serve::ServeOptions options;
  options.files = {file};
  return options;
}

fs::path writeBag(const TempDir& dir) {
  const fs::path file = dir / "bag.vdb";
  writeVolume(synthBaggage(128), file);
  return file;
}

TEST(Serve, EveryRequestNeedsTheToken) {
  TempDir dir;
  RunningServer server(serving(writeBag(dir)));
  const std::string token = server.token();
  EXPECT_EQ(token.size(), 32u);
  const auto [pageStatus, page] = get(server.port(), "/?token=" + token);
  EXPECT_EQ(pageStatus, 200u);
  EXPECT_NE(page.find("<title>voxlens</title>"), std::string::npos);
  for (const std::string& target : std::vector<std::string>{"/", "/?token=", "/?token=" + token.substr(1), "/?token=" + token + "0", "/socket"}) {
    const auto [status, body] = get(server.port(), target);
    EXPECT_EQ(status, 401u) << target;
    EXPECT_EQ(body, "voxlens serve: this address needs its access token: open the URL voxlens serve printed\n") << target;
  }
  EXPECT_EQ(get(server.port(), "/../etc/passwd?token=" + token).first, 404u);
  EXPECT_EQ(get(server.port(), "/?token=" + token, http::verb::post).first, 405u);
  // The socket's handshake without the token is refused the same way.
  EXPECT_EQ(get(server.port(), "/socket", http::verb::get, true).first, 401u);
  EXPECT_EQ(get(server.port(), "/socket?token=" + token.substr(2), http::verb::get, true).first, 401u);
}

// The command refuses what it cannot serve in one line, before it listens.
TEST(Serve, TheCommandRefusesMissingFilesBadAddressesAndBusyPorts) {
  TempDir dir;
  const fs::path bag = writeBag(dir);
  std::string err;
  EXPECT_EQ(test::runVoxlens("serve " + (dir / "missing.vdb").string(), nullptr, &err), 1);
  EXPECT_EQ(err, "voxlens: " + (dir / "missing.vdb").string() + ": does not exist\n");
  fs::create_directories(dir / "other");
  fs::copy_file(bag, dir / "other" / "bag.vdb");
  EXPECT_EQ(test::runVoxlens("serve " + bag.string() + " " + (dir / "other" / "bag.vdb").string(), nullptr, &err), 1);
  EXPECT_NE(err.find("has the name of another file served ('bag.vdb'); clients open files by name"), std::string::npos) << err;
  EXPECT_EQ(test::runVoxlens("serve " + bag.string() + " --bind 999.1.1.1", nullptr, &err), 1);
  EXPECT_EQ(err, "voxlens: --bind 999.1.1.1: not an IP address\n");
  RunningServer busy(serving(bag));
  const std::string port = std::to_string(busy.port());
  EXPECT_EQ(test::runVoxlens("serve " + bag.string() + " --port " + port, nullptr, &err), 1);
  EXPECT_EQ(err, "voxlens: cannot listen on 127.0.0.1:" + port + ": Address already in use\n");
}

TEST(Serve, AClientDrivesItsOwnSessionAndItsFramesAreVoxlensRenders) {
  TempDir dir;
  const fs::path bag = writeBag(dir);
  RunningServer server(serving(bag));
  Client client(server.port(), server.token());
  const nlohmann::json welcome = client.hello(kWidth, kHeight);
  EXPECT_EQ(welcome.at("files"), nlohmann::json({"bag.vdb"}));
  EXPECT_EQ(welcome.at("presets").size(), 6u);
  EXPECT_EQ(welcome.at("tools").size(), 9u);
  EXPECT_EQ(welcome.at("session").get<std::string>().size(), 32u);
  // The view at rest is a PNG of exactly what voxlens render draws from its camera.
  nlohmann::json state;
  Message frame = client.untilFullFrame(&state);
  EXPECT_EQ(frame.json.at("format"), "png");
  EXPECT_EQ(frame.json.at("width"), kWidth);
  EXPECT_EQ(frame.json.at("height"), kHeight);
  const auto matchesRender = [&](const Message& f, const nlohmann::json& s, const std::string& more) {
    const fs::path camera = dir / "camera.json", png = dir / "render.png";
    test::writeText(camera, s.at("camera").dump());
    const std::string args = "render " + bag.string() + " --camera " + camera.string() + " --preset " +
                             std::to_string(int(s.at("preset").get<double>())) + " --size " + std::to_string(kWidth) + "x" +
                             std::to_string(kHeight) + more + " -o " + png.string();
    EXPECT_EQ(test::runVoxlens(args), 0) << args;
    const auto rendered = test::readBytes(png);
    return std::string(rendered.begin(), rendered.end()) == f.image;
  };
  EXPECT_TRUE(matchesRender(frame, state, ""));
  const nlohmann::json opening = state.at("camera");
  // The lens, opened by a double-click with the lens tool, renders as voxlens render's lens.
  client.send({{"type", "tool"}, {"value", "lens"}});
  client.send({{"type", "double"}, {"x", 60}, {"y", 50}});  // on the blue box
  state = client.untilState([](const nlohmann::json& s) { return s.contains("lens") || !s.at("message").get<std::string>().empty(); });
  ASSERT_TRUE(state.contains("lens")) << state.at("message");
  frame = client.untilFullFrame(&state);
  const nlohmann::json& lens = state.at("lens");
  std::ostringstream options;
  options << std::setprecision(17) << " --lens " << lens.at("center").at(0).get<double>() << " " << lens.at("center").at(1).get<double>()
          << " --radius " << lens.at("radius").get<double>() << " --alpha " << lens.at("alpha").get<double>() << " --beta "
          << lens.at("beta").get<double>() << " --tmin " << lens.at("t_min").get<double>() << " --lens-blend "
          << lens.at("blend_power").get<double>() << " --lens-rotation";
  for (const auto& c : lens.at("axis_rotation")) options << " " << c.get<double>();
  if (lens.contains("gap")) options << " --lens-gap " << lens.at("gap").at(0).get<double>() << " " << lens.at("gap").at(1).get<double>();
  if (lens.contains("pulse"))
    options << " --lens-pulse " << lens.at("pulse").at("mean").get<double>() << " " << lens.at("pulse").at("sigma").get<double>();
  EXPECT_TRUE(matchesRender(frame, state, options.str())) << options.str();
  client.send({{"type", "key"}, {"value", "escape"}});
  client.send({{"type", "tool"}, {"value", "navigate"}});
  state = client.untilState([](const nlohmann::json& s) { return !s.contains("lens") && s.at("tool") == "navigate"; });
  // A drag turns the camera: frames while it moves are reduced JPEGs, then a full PNG at rest.
  client.send({{"type", "press"}, {"x", 40}, {"y", 45}});
  bool sawMoving = false;
  for (int x = 50; x <= 120; x += 10) {
    client.send({{"type", "move"}, {"x", x}, {"y", 45}});
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }
  client.send({{"type", "release"}, {"x", 120}, {"y", 45}});
  std::uint64_t shows = 0;
  for (;;) {
    Message m = client.read();
    if (m.text && m.json.at("type") == "state") {
      state = m.json.at("state");
      shows = m.json.at("frame").get<std::uint64_t>();
    }
    if (!serve::isMainView(m)) continue;
    if (!m.json.at("full").get<bool>()) {
      sawMoving = true;
      EXPECT_EQ(m.json.at("format"), "jpeg");
      EXPECT_LE(m.json.at("scale").get<double>(), 1.0);
      EXPECT_EQ(m.image.substr(0, 3), std::string("\xff\xd8\xff", 3));
      continue;
    }
    if (state.at("camera") != opening && m.json.at("serial").get<std::uint64_t>() >= shows) {
      frame = m;
      break;
    }
  }
  EXPECT_TRUE(sawMoving) << "no reduced frame while the view moved";
  EXPECT_TRUE(matchesRender(frame, state, "")) << "the full frame after the drag";
}

// The pictures beside the main view come as frames of views of their own, each made again when
// what it shows changes: the overview at once, the slice as voxlens slice draws it, snapshot
// thumbnails, and the second view of the erased voxels as voxlens render --only draws them. The
// histogram, the transfer function, the help, the brush range and an export request reach the
// page in messages.
TEST(Serve, ThePanelsBesideTheMainViewComeAsViewsOfTheirOwn) {
  TempDir dir;
  const fs::path bag = writeBag(dir);
  RunningServer server(serving(bag));
  auto client = std::make_unique<Client>(server.port(), server.token());
  const nlohmann::json welcome = client->hello(kWidth, kHeight);
  EXPECT_FALSE(welcome.at("help").at("keys").empty());
  EXPECT_FALSE(welcome.at("help").at("mouse").empty());
  const nlohmann::json volume = client->until("volume");
  EXPECT_EQ(volume.at("histogram").at("counts").get<std::vector<std::uint64_t>>(), readVolume(bag).info.histogram.counts);
  const auto frameOf = [&](const std::string& view, bool full = true) {
    for (;;) {
      Message m = client->read();
      if (!m.text && m.json.at("view") == view && (!full || m.json.at("full").get<bool>())) return m;
    }
  };
  const auto stateWhere = [&](const std::function<bool(const nlohmann::json&)>& done) {
    for (;;) {
      const Message m = client->read();
      if (m.text && m.json.at("type") == "state" && done(m.json)) return m.json;
    }
  };
  // The first state and the overview, in either order.
  nlohmann::json first;
  std::optional<Message> overview;
  while (first.is_null() || !overview) {
    Message m = client->read();
    if (m.text && m.json.at("type") == "state") first = m.json;
    if (!m.text && m.json.at("view") == "overview") overview = m;
  }
  EXPECT_EQ(overview->json.at("width"), kWidth / 8);
  EXPECT_EQ(overview->json.at("height"), kHeight / 8);
  ASSERT_EQ(first.at("transfer").size(), 64u);
  for (const auto& sample : first.at("transfer"))
    for (const auto& channel : sample) EXPECT_TRUE(channel.get<double>() >= 0.0 && channel.get<double>() <= 1.0) << sample;
  const auto renders = [&](const std::string& args, const std::string& image) {
    const fs::path png = dir / "reference.png";
    EXPECT_EQ(test::runVoxlens(args + " -o " + png.string()), 0) << args;
    const auto bytes = test::readBytes(png);
    return std::string(bytes.begin(), bytes.end()) == image;
  };
  // The slice view (s): through the camera's target across the view direction.
  client->send({{"type", "key"}, {"value", "s"}});
  const nlohmann::json sliced = stateWhere([](const nlohmann::json& m) { return !m.at("slice_plane").is_null(); });
  const Message slice = frameOf("slice");
  EXPECT_EQ(slice.json.at("width"), 256);
  std::ostringstream plane;
  plane << std::setprecision(17);
  for (const char* part : {"point", "normal"}) {
    plane << " --" << part;
    for (const auto& v : sliced.at("slice_plane").at(part)) plane << " " << v.get<double>();
  }
  EXPECT_TRUE(renders("slice " + bag.string() + plane.str() + " --size 256", slice.image)) << plane.str();
  // A snapshot (space) comes with its thumbnail; the help (F1), the brush range and Ctrl+S.
  client->send({{"type", "key"}, {"value", "space"}});
  EXPECT_EQ(stateWhere([](const nlohmann::json& m) { return !m.at("snapshots").empty(); }).at("snapshots").size(), 1u);
  EXPECT_EQ(frameOf("snapshot-0").json.at("width"), kWidth / 8);
  client->send({{"type", "key"}, {"value", "f1"}});
  stateWhere([](const nlohmann::json& m) { return m.at("help").get<bool>(); });
  client->send({{"type", "range"}, {"value", "100 200"}});
  stateWhere([](const nlohmann::json& m) { return m.at("state").at("brush_range") == nlohmann::json({100.0, 200.0}); });
  client->send({{"type", "key"}, {"value", "s"}, {"mods", 2}});
  client->until("export");
  // Erase the blue box, then show the erased voxels in the second view, linked to the main camera.
  client->send({{"type", "tool"}, {"value", "eraser"}});
  client->send({{"type", "double"}, {"x", 60}, {"y", 50}});
  stateWhere([](const nlohmann::json& m) { return m.at("state").at("erased_voxels").get<std::uint64_t>() > 0; });
  client->send({{"type", "second"}, {"value", "erased"}});
  const nlohmann::json shown = stateWhere([](const nlohmann::json& m) { return m.at("state").at("second_view") == "erased"; });
  const Message second = frameOf("second");
  EXPECT_EQ(second.json.at("width"), kWidth / 3);
  EXPECT_EQ(second.json.at("height"), kHeight / 3);
  // The session is saved when the client goes: its masks file holds the erased voxels.
  const std::string id = welcome.at("session").get<std::string>();
  client.reset();
  const fs::path saved = dir / ("bag.vdb.voxlens-web-" + id + ".json"), masks = dir / ("bag.vdb.voxlens-web-" + id + "-masks.vdb");
  for (int i = 0; i < 100 && !fs::exists(saved); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(fs::exists(saved));  // written after the masks
  const fs::path camera = dir / "camera.json";
  test::writeText(camera, shown.at("state").at("camera").dump());
  EXPECT_TRUE(renders("render " + bag.string() + " --camera " + camera.string() + " --preset " +
                          std::to_string(int(shown.at("state").at("preset").get<double>())) + " --size " +
                          std::to_string(kWidth / 3) + "x" + std::to_string(kHeight / 3) + " --only " + masks.string(),
                      second.image));
}

TEST(Serve, IllFormedMessagesAreRefusedOnTheSocketAndDropped) {
  TempDir dir;
  serve::ServeOptions options = serving(writeBag(dir));
  options.limits.eventsPerSecond = 100;
  RunningServer server(options);
  Client client(server.port(), server.token());
  const auto errorFor = [&](const auto& send) {
    send();
    return client.until("error").at("message").template get<std::string>();
  };
  EXPECT_EQ(errorFor([&] { client.send({{"type", "tool"}, {"value", "lens"}}); }), "the first message must be a hello");
  EXPECT_NE(errorFor([&] { client.send({{"type", "hello"}, {"width", 1 << 30}, {"height", 90}}); }).find("from 16 to 4096"),
            std::string::npos);
  client.hello(kWidth, kHeight);
  EXPECT_EQ(errorFor([&] { client.send({{"type", "hello"}, {"width", kWidth}, {"height", kHeight}}); }), "hello was sent already");
  EXPECT_EQ(errorFor([&] { client.sendText("{\"type\": \"key\", "); }), "a message that is not JSON: dropped");
  EXPECT_EQ(errorFor([&] { client.sendText("[1, 2]"); }), "a message that is not a JSON object with a \"type\": dropped");
  EXPECT_EQ(errorFor([&] { client.sendBinary("\x01\x02"); }), "a binary message: the protocol's messages are JSON text");
  EXPECT_EQ(errorFor([&] { client.sendText(std::string(100000, ' ')); }),
            "a message of 100000 bytes, over the limit of 65536: dropped");
  for (const std::string path : {"../../etc/passwd", "/etc/passwd", "bag.vdb/../../etc/passwd"})
    EXPECT_EQ(errorFor([&] { client.send({{"type", "open"}, {"file", path}}); }),
              "no file \"" + path + "\" is served here; the files are bag.vdb");
  EXPECT_NE(errorFor([&] { client.send({{"type", "open"}, {"file", 1}}); }).find("no file 1 is served here"), std::string::npos);
  EXPECT_NE(errorFor([&] { client.send({{"type", "tool"}, {"value", "scissors"}}); }).find("message"), std::string::npos);
  EXPECT_NE(errorFor([&] { client.send({{"type", "teleport"}}); }).find("unknown event type 'teleport'"), std::string::npos);
  EXPECT_NE(errorFor([&] { client.send({{"type", "range"}, {"value", "5 1"}}); }).find("message"), std::string::npos);
  // Every event type the viewer takes is taken (none gets an error), except "open" with a path.
  for (const nlohmann::json& e : nlohmann::json::parse(R"([
      {"type": "move", "x": 10, "y": 10}, {"type": "press", "x": 10, "y": 10, "button": 2},
      {"type": "release", "x": 12, "y": 10, "button": 2}, {"type": "wheel", "x": 80, "y": 45, "wheel": 1},
      {"type": "key", "value": "home"}, {"type": "tool", "value": "select"}, {"type": "double", "x": 80, "y": 45},
      {"type": "preset", "value": "3"}, {"type": "blend", "value": "2.5"}, {"type": "instant", "value": "0.5"},
      {"type": "range", "value": "100 2000"}, {"type": "separate", "value": "off"}, {"type": "probe-radius", "value": "7"},
      {"type": "second", "value": "erased"}, {"type": "link", "value": "off"}, {"type": "panel", "value": "snapshots off"},
      {"type": "key", "value": "space"}, {"type": "rename", "value": "0 first"}, {"type": "restore", "value": "0"},
      {"type": "forget", "value": "0"}])"))
    client.send(e);
  const nlohmann::json after = client.untilState([](const nlohmann::json& s) { return s.at("probe_radius_mm") == 7.0 && s.at("snapshots") == 0; });
  EXPECT_EQ(after.at("second_view"), "erased");
  EXPECT_EQ(after.at("separate"), false);
  // A flood: what passes the rate is taken, the rest dropped with one error a second.
  for (int i = 0; i < 300; ++i) client.send({{"type", "move"}, {"x", 20 + i % 50}, {"y", 30}});
  EXPECT_EQ(client.until("error").at("message"), "more than 100 messages a second: dropped");
  // The session goes on after all of it.
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  client.send({{"type", "tool"}, {"value", "ruler"}});
  EXPECT_EQ(client.untilState([](const nlohmann::json& s) { return s.at("tool") == "ruler"; }).at("tool"), "ruler");
}

TEST(Serve, ClientsAreBoundedIdleOnesClosedAndASessionComesBackToItsId) {
  TempDir dir;
  const fs::path bag = writeBag(dir);
  serve::ServeOptions options = serving(bag);
  options.limits.clients = 2;
  options.limits.idleSeconds = 2.0;
  RunningServer server(options);
  std::string id;
  nlohmann::json turned;
  {
    Client a(server.port(), server.token());
    id = a.hello(kWidth, kHeight).at("session").get<std::string>();
    Client b(server.port(), server.token());
    b.hello(kWidth, kHeight);
    // A third client gets 503 while two are connected; the other sessions are untouched.
    const auto [status, body] = get(server.port(), "/socket?token=" + server.token(), http::verb::get, true);
    EXPECT_EQ(status, 503u);
    EXPECT_EQ(body, "voxlens serve: 2 clients are connected, the most it takes\n");
    a.send({{"type", "key"}, {"value", "space"}});  // a snapshot, which a's session keeps
    turned = a.untilState([](const nlohmann::json& s) { return s.at("snapshots") == 1; });
    // b sends nothing: it is closed once idle past 2 s.
    EXPECT_TRUE(b.closedWithin(6.0));
  }
  // a left: its session was saved beside the scan under its id, and comes back to it.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_TRUE(fs::exists(dir / ("bag.vdb.voxlens-web-" + id + ".json")));
  Client again(server.port(), server.token());
  EXPECT_EQ(again.hello(kWidth, kHeight, {{"session", id}}).at("session"), id);
  const nlohmann::json back = again.untilState([](const nlohmann::json&) { return true; });
  EXPECT_EQ(back.at("snapshots"), 1);
  EXPECT_EQ(back.at("camera"), turned.at("camera"));
  // An id this server never gave out is a fresh session, and never a path.
  Client other(server.port(), server.token());
  const std::string fresh = other.hello(kWidth, kHeight, {{"session", "../../../etc/passwd"}}).at("session");
  EXPECT_NE(fresh, "../../../etc/passwd");
  EXPECT_EQ(fresh.size(), 32u);
}

/// Seconds the load test drags for: VOXLENS_SERVE_LOAD_SECONDS, 60 unless set.
double loadSeconds() {
  const char* set = std::getenv("VOXLENS_SERVE_LOAD_SECONDS");
  return set ? std::atof(set) : 60.0;
}

/// The largest resident set this process has had, in MiB.
double peakRssMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;
}

// Eight clients drag at once for a minute: each keeps getting frames, newest first; a client that
// reads slowly is sent only the newest frame (the server drops the rest for it) and slows no
// other; memory stays bounded.
TEST(Serve, EightClientsDraggingAtOnceEachKeepGettingTheNewestFrame) {
  TempDir dir;
  RunningServer server(serving(writeBag(dir)));
  const double seconds = loadSeconds();
  const double rssBefore = peakRssMib();
  constexpr int kClients = 8;
  std::vector<Client::Drag> drags(kClients);
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c)
    threads.emplace_back([&, c] {
      try {
        Client client(server.port(), server.token());
        client.hello(kWidth, kHeight);
        // The last client reads one message every 150 ms: a slow link.
        drags[std::size_t(c)] = client.drag(seconds, std::chrono::milliseconds(c == kClients - 1 ? 150 : 0), kWidth, kHeight);
      } catch (const std::exception& e) {  // a test failure, not an end of the process
        ADD_FAILURE() << "client " << c << ": " << e.what();
      }
    });
  for (std::thread& t : threads) t.join();
  const double rssAfter = peakRssMib();
  for (int c = 0; c < kClients; ++c) {
    const Client::Drag& d = drags[std::size_t(c)];
    std::printf("client %d: %d frames (%.1f a second), %llu dropped for it, longest gap %.2f s, %d errors\n", c, d.frames,
                d.frames / seconds, static_cast<unsigned long long>(d.skipped), d.longestGapSeconds, d.errors);
    EXPECT_TRUE(d.increasing) << "client " << c << " got a frame older than one before it";
    EXPECT_EQ(d.errors, 0) << "client " << c;
    EXPECT_LT(d.longestGapSeconds, 3.0) << "client " << c << " went without frames";
    if (c < kClients - 1) {
      EXPECT_GT(d.frames / seconds, 3.0) << "client " << c;
    }
  }
  EXPECT_GT(drags.back().skipped, 0u) << "the slow client was sent every frame: stale frames queued for it";
  std::printf("peak RSS: %.0f MiB before the clients, %.0f MiB after\n", rssBefore, rssAfter);
  EXPECT_LT(rssAfter - rssBefore, 1024.0);
}

}  // namespace
}  // namespace voxlens
