// The hub of LCM's tcpq provider (the protocol of LCM 1.3's lcm_tcpq.c and Java TCPService),
// written for a hostile network (issue 48, docs/DECISIONS.md): one thread, non-blocking sockets
// and poll(). A client that does not read is never waited for: each client has a bounded output
// queue, and a client whose queue would pass it is dropped (LCM's client reconnects and
// resubscribes). A frame with a bad type, channel length, regex or payload length closes that
// client only. The hub listens on the address it is given (loopback by default) and on a port
// it either names or gets from the kernel (port 0), and says which one once it listens.
//
// Protocol (big-endian u32s): the client sends MAGIC_CLIENT and a version, the hub MAGIC_SERVER
// and its version. Then the client sends PUBLISH (1) channel_len channel data_len data,
// SUBSCRIBE (2) / UNSUBSCRIBE (3) regex_len regex; the hub sends PUBLISH frames of every message
// whose channel fully matches one of the client's patterns (the publisher included, as on udpm).
// LCM's patterns are regexes; this hub takes the subset the system uses, literal channel names
// and ".*" wildcards (e.g. "LANE_.*", ".*"), and closes a client that sends any other: a general
// regex matcher is a way to freeze the hub (nested repetition takes exponential time).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace lane {

struct TcpqHubOptions {
  std::string bind = "127.0.0.1";
  int port = 7700;                          // 0: a free port chosen by the kernel
  size_t max_message = size_t(2) << 20;     // payload bytes (core/bus/transport.h kMainMaxMessage)
  size_t max_client_queue = size_t(64) << 20;  // bytes waiting for one client to read
  size_t max_subscriptions = 256;           // regexes per client
};

struct TcpqHubStats {
  uint64_t clients = 0;            // accepted in all
  uint64_t messages = 0;           // relayed PUBLISH frames received
  uint64_t dropped_slow = 0;       // clients dropped: output queue over max_client_queue
  uint64_t dropped_bad_frame = 0;  // clients closed: bad magic, type, length or regex
};

struct TcpqHubError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class TcpqHub {
 public:
  // Binds and listens; throws TcpqHubError with one line when it cannot (e.g. the port is taken).
  explicit TcpqHub(TcpqHubOptions o);
  ~TcpqHub();
  TcpqHub(const TcpqHub&) = delete;
  TcpqHub& operator=(const TcpqHub&) = delete;

  int port() const { return port_; }
  // Serves until stop() returns true (checked at least every 100 ms).
  void run(const std::function<bool()>& stop);
  const TcpqHubStats& stats() const { return stats_; }

 private:
  struct Client;
  void accept_clients();
  bool read_from(Client& c);    // false: close it
  bool parse(Client& c);        // false: a bad frame
  bool flush(Client& c);        // false: the socket failed
  void relay(const std::string& channel, const uint8_t* data, size_t size);
  void close_client(size_t i);

  TcpqHubOptions o_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::vector<std::unique_ptr<Client>> clients_;
  TcpqHubStats stats_;
};

}  // namespace lane
