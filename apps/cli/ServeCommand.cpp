// voxlens serve: the lens viewer in a web browser.
#include "Command.h"
#include "Server.h"

#include <CLI/CLI.hpp>

#include <boost/asio/ip/address.hpp>

#include <chrono>
#include <iostream>
#include <thread>

namespace voxlens::cli {

namespace {

/// The options and the job of `voxlens serve`.
class ServeCommand final : public Command {
 public:
  explicit ServeCommand(CLI::App& cli) {
    app = cli.add_subcommand("serve", "The lens viewer in a web browser: an HTTP and WebSocket server (Ctrl+C ends it)");
    app->add_option("files", options.files, "what clients may open: .vdb volumes or scans ingest reads")->required();
    app->add_option("--port", options.port, "TCP port (0: any free one)")->capture_default_str();
    app->add_option("--bind", options.bind, "address to listen on; anything but loopback is reachable from the network")
        ->capture_default_str();
    app->add_option("--clients", options.limits.clients, "clients at once")->capture_default_str()->check(CLI::Range(1, 256));
    app->add_option("--idle", options.limits.idleSeconds, "seconds a client may send nothing before it is disconnected")
        ->capture_default_str()
        ->check(CLI::Range(1.0, 86400.0));
  }

  int run() override {
    boost::system::error_code ec;
    const auto address = boost::asio::ip::make_address(options.bind, ec);
    if (!ec && !address.is_loopback())
      std::cerr << "warning: listening on " << options.bind
                << ", reachable from the network; anyone with the URL's token can view and edit these files\n";
    serve::Server server(options);
    std::cout << "voxlens serve: open " << server.url() << "\n" << std::flush;
    std::thread watcher([&] {
      while (!interrupted) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      server.stop();
    });
    server.run();
    interrupted = 1;  // the server stopped of itself: let the watcher go
    watcher.join();
    std::cout << "voxlens serve: stopped\n";
    return 0;
  }

 private:
  serve::ServeOptions options;
};

}  // namespace

std::unique_ptr<Command> serveCommand(CLI::App& cli) { return std::make_unique<ServeCommand>(cli); }

}  // namespace voxlens::cli
