// lane-bus-fuzz: a hostile peer for tests (issue 24). Reads real messages from lcm-logger files
// and publishes altered copies of them, on their own channels (bulk channels on the bulk bus),
// at --rate messages per second for --seconds. A copy's LCM body (the bytes before the envelope
// trailer, core/bus/envelope.h) keeps the type fingerprint (the first 8 bytes), so it reaches the
// type's decoder, and is broken after it: truncated at a random length, or overwritten from a
// random offset on with a hostile length / NaN word followed by random bytes, or with random
// bytes alone. Two more kinds: `forged`, a decodable copy with the field that matters changed
// (acks far ahead, a transition under a newer epoch marked as a demo, a policy chunk of version
// INT64_MAX, a bonus of a newer model, stats of a million learner updates), and `replayed`, a
// real message re-sent as it was recorded.
//
// With --key-file (the run's key: a peer that is, or owns, a process of the run), a broken copy
// that the hardened decoders refuse is sealed with a valid MAC, so it reaches the decoders of
// every receiver (kind `signed_undecodable`); every copy that decodes, forged or not, keeps its
// recorded trailer and must be refused by the MAC; replays by the sequence check. Without it,
// every copy keeps its recorded trailer. Prints one JSON line: messages sent, per kind.
#include <lcm/eventlog.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <map>
#include <random>
#include <thread>

#include "core/bus/bus_security.h"
#include "core/cli.h"
#include "core/clock.h"
#include "core/bus/envelope.h"
#include "core/log.h"
#include "core/bus/node.h"
#include "core/signals.h"
#include "core/bus/transport.h"
#include "lane/ack_t.hpp"
#include "lane/batch_chunk_t.hpp"
#include "lane/batch_request_t.hpp"
#include "lane/bonus_t.hpp"
#include "lane/control_t.hpp"
#include "lane/embedder_status_t.hpp"
#include "lane/episode_t.hpp"
#include "lane/heartbeat_t.hpp"
#include "lane/policy_chunk_t.hpp"
#include "lane/priority_update_t.hpp"
#include "lane/stats_t.hpp"
#include "lane/transition_t.hpp"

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

enum Kind { kTruncate, kHostileWord, kRandomTail, kForged, kReplayed, kKinds };
const char* kKindNames[kKinds] = {"truncated", "hostile_word", "random_tail", "forged", "replayed"};

// Whether `body` decodes as the lane type its fingerprint names (unknown fingerprint: no).
template <class T>
bool decodes_as(const std::vector<uint8_t>& body, bool* known) {
  T m;
  int64_t hash = 0;
  for (int i = 0; i < 8; ++i) hash = (hash << 8) | body[size_t(i)];
  if (hash != T::getHash()) return false;
  *known = true;
  return m.decode(body.data(), 0, int(body.size())) >= 0;
}
bool decodes(const std::vector<uint8_t>& body) {
  if (body.size() < 8) return false;
  bool known = false;
  bool ok = decodes_as<transition_t>(body, &known) || decodes_as<ack_t>(body, &known) ||
            decodes_as<batch_request_t>(body, &known) || decodes_as<batch_chunk_t>(body, &known) ||
            decodes_as<policy_chunk_t>(body, &known) || decodes_as<bonus_t>(body, &known) ||
            decodes_as<embedder_status_t>(body, &known) || decodes_as<episode_t>(body, &known) ||
            decodes_as<stats_t>(body, &known) || decodes_as<heartbeat_t>(body, &known) ||
            decodes_as<control_t>(body, &known) || decodes_as<priority_update_t>(body, &known);
  return known && ok;
}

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

template <class T, class F>
bool forge_as(const std::vector<uint8_t>& body, F&& change, std::vector<uint8_t>* out) {
  T m;
  if (m.decode(body.data(), 0, int(body.size())) < 0) return false;
  change(m);
  out->resize(size_t(m.getEncodedSize()));
  return m.encode(out->data(), 0, int(out->size())) == int(out->size());
}

// The copy that would hurt if it were believed; false for types with nothing to forge.
bool forge(const std::vector<uint8_t>& body, std::vector<uint8_t>* out) {
  return forge_as<ack_t>(body, [](ack_t& a) { for (auto& s : a.acked_seq) s += 100000; }, out) ||
         forge_as<transition_t>(body, [](transition_t& r) { r.actor_epoch += 1; r.is_demo = true; }, out) ||
         forge_as<policy_chunk_t>(body, [](policy_chunk_t& c) { c.version = INT64_MAX; }, out) ||
         forge_as<bonus_t>(body, [](bonus_t& b) { b.model_version += 1000; }, out) ||
         forge_as<stats_t>(body, [](stats_t& s) { for (auto& v : s.values) v = 1e6; }, out) ||
         forge_as<control_t>(body, [](control_t& c) { c.command = "shutdown"; c.target = "*"; }, out);
}

int run(Transport& t, const std::vector<std::string>& logs, double rate, double seconds, uint64_t seed,
        const std::optional<MacKey>& key) {
  std::vector<Message> msgs;
  std::map<std::string, int> channels;
  for (auto& path : logs)
    for (auto& m : read_log(path, 50)) {
      if (m.data.size() <= kTrailerBytes + 8) continue;  // not a lane message
      ++channels[m.channel];
      msgs.push_back(std::move(m));
    }
  if (msgs.empty()) throw std::runtime_error("no messages in the given logs");
  std::string list;
  for (auto& [ch, k] : channels) list += (list.empty() ? "" : ", ") + ch + " x" + std::to_string(k);
  spdlog::info("{} real messages of {} channels: {}", msgs.size(), channels.size(), list);
  std::mt19937_64 rng(seed);
  const uint64_t epoch = random_epoch();
  int64_t sent[kKinds] = {}, signed_undecodable = 0;
  const double t0 = mono_s();
  int64_t k = 0;
  while (!stop_requested() && mono_s() - t0 < seconds) {
    const double due = t0 + double(k) / rate;
    const double wait = due - mono_s();
    if (wait > 0) std::this_thread::sleep_for(std::chrono::duration<double>(wait));
    const Message& m = msgs[rng() % msgs.size()];
    const std::vector<uint8_t> body(m.data.begin(), m.data.end() - kTrailerBytes);
    const std::vector<uint8_t> trailer(m.data.end() - kTrailerBytes, m.data.end());
    Kind kind = static_cast<Kind>(rng() % kKinds);
    std::vector<uint8_t> b;
    if (kind == kReplayed) {
      b = m.data;
    } else {
      if (kind != kForged || !forge(body, &b)) {
        if (kind == kForged) kind = kRandomTail;
        b = mutate(body, kind, rng);
      }
      if (key && !decodes(b)) {
        seal_envelope(m.channel, b, epoch, &*key);
        ++signed_undecodable;
      } else {
        b.insert(b.end(), trailer.begin(), trailer.end());
      }
    }
    t.publish(m.channel, b.data(), b.size());
    ++sent[kind];
    ++k;
  }
  std::printf("{\"bench\": \"bus_fuzz\", \"name\": \"sent\", \"value\": %lld, \"channels\": %zu", (long long)k,
              channels.size());
  for (int i = 0; i < kKinds; ++i) std::printf(", \"%s\": %lld", kKindNames[i], (long long)sent[i]);
  std::printf(", \"signed_undecodable\": %lld}\n", (long long)signed_undecodable);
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
  std::string key_file;
  app.add_option("--key-file", key_file, "the run's key: seal copies that do not decode with a valid MAC");
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("lane-bus-fuzz", common.log_level);
    lane::install_stop_handlers();
    auto t = lane::make_lcm_transport(lane::lcm_url(common.lcm_url));
    std::optional<lane::MacKey> key;
    if (!key_file.empty()) {  // the run's key: the key file's, bound to $LANE_RUN_ID when set
      lane::BusSecurity security;
      security.key_file = key_file;
      key = lane::bus_key(security, "lane-bus-fuzz");
    }
    return lane::run(*t, logs, rate, seconds, seed, key);
  });
}
