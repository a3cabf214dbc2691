// lane-bench-bus-auth: what sealing (sender) and opening (receiver) a message costs with the
// bus key (core/bus/envelope.h), against the same without a key, for the sizes that travel: a
// heartbeat, a 24 KB transition of two 64x64 cameras, a 60 kB chunk, a 6.3 MB batch of one
// learner update (its chunks together). JSON lines (CONVENTIONS.md).
#include <chrono>
#include <cstdio>
#include <vector>

#include "core/cli.h"
#include "core/bus/envelope.h"
#include "core/bus/mac.h"

namespace {

double seconds_per_op(size_t bytes, const lane::MacKey* key, int reps) {
  std::vector<uint8_t> body(bytes, 7), buf;
  buf.reserve(bytes + lane::kTrailerBytes);
  volatile size_t sink = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < reps; ++i) {
    buf.assign(body.begin(), body.end());
    lane::seal_envelope("LANE_BATCH", buf, 1, key);
    sink = sink + lane::open_envelope("LANE_BATCH", buf.data(), buf.size(), key).body_size;
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / reps;
}

int run() {
  const lane::MacKey key = lane::MacKey::generate();
  struct Case {
    const char* name;
    size_t bytes;
    int reps;
  } cases[] = {{"heartbeat", 200, 200000}, {"transition", 24700, 20000}, {"chunk", 60000, 10000},
               {"batch_update", 6300000, 40}};
  for (const Case& c : cases) {
    const double plain = seconds_per_op(c.bytes, nullptr, c.reps);
    const double keyed = seconds_per_op(c.bytes, &key, c.reps);
    std::printf("{\"bench\": \"bus_auth\", \"name\": \"seal_open_%s_us\", \"value\": %.2f, \"baseline\": %.2f, "
                "\"bytes\": %zu, \"mb_per_s\": %.0f}\n",
                c.name, keyed * 1e6, plain * 1e6, c.bytes, double(c.bytes) / (keyed - plain) / 1e6);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-bus-auth: the cost of sealing and opening bus messages with the key", "lane-bench-bus-auth"};
  return lane::run_cli(app, argc, argv, run);
}

