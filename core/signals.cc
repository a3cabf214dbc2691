#include "core/signals.h"

#include <atomic>
#include <csignal>

namespace lane {
namespace {
std::atomic<int> g_stop{0};
extern "C" void on_stop_signal(int sig) { g_stop.store(sig == 0 ? -1 : sig); }
}  // namespace

void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: blocking waits return so loops notice promptly
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

bool stop_requested() { return g_stop.load() != 0; }
void request_stop() { g_stop.store(-1); }
int stop_signal() {
  int s = g_stop.load();
  return s > 0 ? s : 0;
}

}  // namespace lane
