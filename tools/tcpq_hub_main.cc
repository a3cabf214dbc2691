// lane-tcpq-hub: the hub of the tcpq transport (tools/tcpq_hub.h). Listens on --bind:--port
// (port 0: a free one), writes the port it listens on to --port-file once it listens (lane train
// starts nothing before), and serves until SIGINT/SIGTERM; then prints one JSON line of counts.
#include <cstdio>
#include <fstream>

#include <spdlog/spdlog.h>

#include "core/cli.h"
#include "core/log.h"
#include "core/signals.h"
#include "core/bus/transport.h"
#include "tools/tcpq_hub.h"

int main(int argc, char** argv) {
  CLI::App app{"The tcpq hub: relays LCM messages between TCP clients, dropping any client that does not read",
               "lane-tcpq-hub"};
  lane::TcpqHubOptions o;
  o.max_message = lane::kMainMaxMessage;
  o.max_client_queue = lane::kMaxQueueBytes;
  std::string port_file, log_level = "info";
  app.add_option("--bind", o.bind, "IPv4 address to listen on (loopback by default; 0.0.0.0 for remote hosts)");
  app.add_option("--port", o.port, "port (0: a free one, see --port-file)")->check(CLI::Range(0, 65535));
  app.add_option("--port-file", port_file, "write the port listened on here, once listening");
  app.add_option("--max-message-size", o.max_message, "largest payload relayed, bytes (a larger one closes its sender)")
      ->check(CLI::Range(size_t(1), size_t(1) << 28));
  app.add_option("--max-queue-bytes", o.max_client_queue, "bytes one client may leave unread before it is dropped")
      ->check(CLI::Range(size_t(1) << 16, size_t(1) << 34));
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("lane-tcpq-hub", log_level);
    lane::install_stop_handlers();
    lane::TcpqHub hub(o);
    if (!port_file.empty()) {
      const std::string tmp = port_file + ".tmp";
      std::ofstream(tmp) << hub.port() << "\n";
      if (std::rename(tmp.c_str(), port_file.c_str()) != 0)
        throw lane::TcpqHubError("tcpq hub: cannot write " + port_file);
    }
    spdlog::info("listening on {}:{}", o.bind, hub.port());
    hub.run([] { return lane::stop_requested(); });
    const auto& s = hub.stats();
    std::printf("{\"tcpq_hub\": {\"clients\": %llu, \"messages\": %llu, \"dropped_slow\": %llu, \"dropped_bad_frame\": %llu}}\n",
                (unsigned long long)s.clients, (unsigned long long)s.messages, (unsigned long long)s.dropped_slow,
                (unsigned long long)s.dropped_bad_frame);
    return 0;
  });
}
