// lane-bus-fuzz: a hostile peer for tests (issue 24). Reads real messages from lcm-logger files
// and publishes mutated copies of them, on their own channels (bulk channels on the bulk bus),
// at --rate messages per second for --seconds. Every copy keeps the type fingerprint (the first
// 8 bytes), so it reaches the type's decoder, and is broken after it: truncated at a random
// length, or overwritten from a random offset on with a hostile length / NaN word followed by
// random bytes, or with random bytes alone. Most copies no longer decode (a length field meets
// random bytes); where the broken part is a fixed run of numbers (an episode's tail, embedder
// status, stats values) the copy decodes to random values: forged content that receivers must
// survive, and that only MACs can stop. No mutation forges an id of a variable-length message in
// practice (its lengths would have to fit exactly). Prints one JSON line: messages sent, per
// mutation kind.
#include <lcm/eventlog.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <map>
#include <random>
#include <thread>

#include "core/cli.h"
#include "core/clock.h"
#include "core/log.h"
#include "core/signals.h"
#include "core/transport.h"

namespace lane {
namespace {

struct Message {
  std::string channel;
  std::vector<uint8_t> data;
};

// Up to per_channel messages of each channel, spread over the log (every k-th).
std::vector<Message> read_log(const std::string& path, size_t per_channel) {
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (!log) throw std::runtime_error("cannot open LCM log '" + path + "'");
  std::map<std::string, std::vector<Message>> by_channel;
  std::map<std::string, size_t> seen;
  std::mt19937_64 rng(1);
  while (lcm_eventlog_event_t* e = lcm_eventlog_read_next_event(log)) {
    std::string ch(e->channel, static_cast<size_t>(e->channellen));
    auto* p = static_cast<const uint8_t*>(e->data);
    Message m{ch, std::vector<uint8_t>(p, p + e->datalen)};
    size_t k = ++seen[ch];
    auto& v = by_channel[ch];
    if (v.size() < per_channel) v.push_back(std::move(m));
    else if (rng() % k < per_channel) v[rng() % per_channel] = std::move(m);  // reservoir sample
    lcm_eventlog_free_event(e);
  }
  lcm_eventlog_destroy(log);
  std::vector<Message> out;
  for (auto& [ch, v] : by_channel)
    for (auto& m : v)
      if (m.data.size() > 8) out.push_back(std::move(m));
  return out;
}

enum Kind { kTruncate, kHostileWord, kRandomTail, kKinds };
const char* kKindNames[kKinds] = {"truncated", "hostile_word", "random_tail"};

std::vector<uint8_t> mutate(const std::vector<uint8_t>& in, Kind kind, std::mt19937_64& rng) {
  std::vector<uint8_t> b = in;
  const size_t n = b.size();
  const size_t at = 8 + rng() % (n - 8);
  if (kind == kTruncate) {
    b.resize(at);
    return b;
  }
  size_t from = at;
  if (kind == kHostileWord) {
    static const uint32_t words[] = {0xffffffffu, 0x00000000u, 0x7fffffffu, 0x40000000u, 0x80000000u, 0x7fc00000u};
    uint32_t w = words[rng() % 6];
    for (int k = 0; k < 4 && from < n; ++k, ++from) b[from] = uint8_t(w >> (24 - 8 * k));
  }
  for (size_t k = from; k < n; ++k) b[k] = uint8_t(rng());
  return b;
}

int run(Transport& t, const std::vector<std::string>& logs, double rate, double seconds, uint64_t seed) {
  std::vector<Message> msgs;
  std::map<std::string, int> channels;
  for (auto& path : logs)
    for (auto& m : read_log(path, 50)) {
      ++channels[m.channel];
      msgs.push_back(std::move(m));
    }
  if (msgs.empty()) throw std::runtime_error("no messages in the given logs");
  std::string list;
  for (auto& [ch, k] : channels) list += (list.empty() ? "" : ", ") + ch + " x" + std::to_string(k);
  spdlog::info("{} real messages of {} channels: {}", msgs.size(), channels.size(), list);
  std::mt19937_64 rng(seed);
  int64_t sent[kKinds] = {0, 0, 0};
  const double t0 = mono_s();
  int64_t k = 0;
  while (!stop_requested() && mono_s() - t0 < seconds) {
    const double due = t0 + double(k) / rate;
    const double wait = due - mono_s();
    if (wait > 0) std::this_thread::sleep_for(std::chrono::duration<double>(wait));
    const Message& m = msgs[rng() % msgs.size()];
    Kind kind = static_cast<Kind>(rng() % kKinds);
    std::vector<uint8_t> b = mutate(m.data, kind, rng);
    t.publish(m.channel, b.data(), b.size());
    ++sent[kind];
    ++k;
  }
  std::printf("{\"bench\": \"bus_fuzz\", \"name\": \"sent\", \"value\": %lld, \"channels\": %zu", (long long)k,
              channels.size());
  for (int i = 0; i < kKinds; ++i) std::printf(", \"%s\": %lld", kKindNames[i], (long long)sent[i]);
  std::printf("}\n");
  return 0;
}

}  // namespace
}  // namespace lane

int main(int argc, char** argv) {
  CLI::App app{"Publish mutated copies of real recorded LCM messages (a hostile peer for tests)", "lane-bus-fuzz"};
  lane::CommonOptions common;
  lane::add_transport_options(app, common);
  std::vector<std::string> logs;
  double rate = 200, seconds = 10;
  uint64_t seed = 1;
  app.add_option("--log", logs, "lcm-logger file(s) to take real messages from")->required()->check(CLI::ExistingFile);
  app.add_option("--rate", rate, "mutated messages per second")->check(CLI::Range(1.0, 100000.0));
  app.add_option("--seconds", seconds, "how long to send")->check(CLI::Range(0.1, 36000.0));
  app.add_option("--seed", seed, "seed of the mutations");
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("lane-bus-fuzz", common.log_level);
    lane::install_stop_handlers();
    auto t = lane::make_lcm_transport(lane::lcm_url(common));
    return lane::run(*t, logs, rate, seconds, seed);
  });
}
