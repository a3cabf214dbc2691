// lane-lcm-probe: the two-process LCM check of the foundation. `serve` answers LANE_BATCH_REQ
// with a deterministic payload of --bytes bytes in chunks on LANE_BATCH and re-sends the chunks a
// request lists as missing; `fetch` asks for --requests payloads, reassembles them, re-requests
// missing chunks after a timeout, and verifies every byte. Prints a JSON summary line.
#include <spdlog/spdlog.h>

#include <random>

#include "core/bus/channels.h"
#include "core/bus/chunking.h"
#include "core/cli.h"
#include "core/bus/heartbeat.h"
#include "core/log.h"
#include "core/bus/node.h"
#include "core/signals.h"
#include "lane/batch_chunk_t.hpp"
#include "lane/batch_request_t.hpp"
#include "lane/heartbeat_t.hpp"

namespace lane {
namespace {

std::vector<uint8_t> make_payload(int64_t id, size_t n) {
  std::vector<uint8_t> p(n);
  std::mt19937_64 rng(static_cast<uint64_t>(id) * 7919u + 1);
  for (auto& b : p) b = static_cast<uint8_t>(rng());
  return p;
}

int serve(Node& node, size_t bytes, size_t chunk, double max_s) {
  Heartbeat hb(node, "probe-server", 0.2);
  hb.set_state("running");
  uint64_t resent = 0;
  node.subscribe<batch_request_t>(
      channel::kBatchRequest,
      [&](const batch_request_t& r) {
        auto p = make_payload(r.request_id, bytes);
        auto ranges = chunk_ranges(p.size(), chunk);
        std::vector<int> which;
        if (r.n_missing > 0) {
          which = r.missing;
          resent += which.size();
        } else {
          for (size_t i = 0; i < ranges.size(); ++i) which.push_back(static_cast<int>(i));
        }
        for (int i : which) {
          if (i < 0 || i >= static_cast<int>(ranges.size())) continue;
          batch_chunk_t c;
          c.client = r.client;
          c.request_id = r.request_id;
          c.index = i;
          c.count = static_cast<int32_t>(ranges.size());
          c.total_size = static_cast<int64_t>(p.size());
          c.in_shm = 0;
          c.data.assign(p.begin() + ranges[i].first, p.begin() + ranges[i].second);
          c.size = static_cast<int32_t>(c.data.size());
          node.publish(channel::kBatch, c);
        }
      },
      channel::kStreamQueue);
  double t0 = mono_s();
  while (!stop_requested() && mono_s() - t0 < max_s) {
    node.spin_once(50);
    hb.tick();
  }
  spdlog::info("serve: stopping, re-sent {} chunks", resent);
  return 0;
}

int fetch(Node& node, int requests, size_t bytes, double timeout_s) {
  bool server_seen = false;
  node.subscribe<heartbeat_t>(channel::kHeartbeat, [&](const heartbeat_t& h) {
    server_seen = server_seen || h.role == "probe-server";
  }, channel::kSmallQueue);
  Reassembler re;
  uint64_t rejected = 0, rerequests = 0;
  node.subscribe<batch_chunk_t>(
      channel::kBatch,
      [&](const batch_chunk_t& c) {
        if (c.client != node.sender()) return;
        if (re.add(c.request_id, c.index, c.count, c.total_size, c.data.data(), c.data.size(), mono_s()) ==
            Reassembler::Result::kRejected)
          ++rejected;
      },
      channel::kStreamQueue);
  double t0 = mono_s();
  while (!server_seen && mono_s() - t0 < timeout_s && !stop_requested()) node.spin_once(50);
  if (!server_seen) throw std::runtime_error("no probe-server heartbeat within the timeout");
  int ok = 0;
  for (int64_t id = 1; id <= requests && !stop_requested(); ++id) {
    batch_request_t r;
    r.client = node.sender();
    r.request_id = id;
    r.size = 0;
    r.demo_fraction = -1;
    r.mode = batch_request_t::MODE_UNIFORM;
    r.scan_after_id = 0;
    r.n_missing = 0;
    node.publish(channel::kBatchRequest, r);
    double start = mono_s(), last = start;
    while (!re.complete(id) && mono_s() - start < timeout_s && !stop_requested()) {
      node.spin_once(20);
      if (!re.complete(id) && mono_s() - last > 0.1) {  // re-request what is missing
        last = mono_s();
        auto m = re.missing(id);
        r.missing = m.empty() ? std::vector<int>{} : m;
        r.n_missing = static_cast<int32_t>(r.missing.size());
        ++rerequests;
        node.publish(channel::kBatchRequest, r);
      }
    }
    if (re.complete(id) && re.take(id) == make_payload(id, bytes)) ++ok;
  }
  std::printf("{\"bench\": \"probe\", \"name\": \"payloads_ok\", \"value\": %d, \"n\": %d, \"rerequests\": %llu, "
              "\"rejected\": %llu}\n", ok, requests, static_cast<unsigned long long>(rerequests),
              static_cast<unsigned long long>(rejected));
  return ok == requests ? 0 : 1;
}

}  // namespace
}  // namespace lane

int main(int argc, char** argv) {
  CLI::App app{"Two-process LCM check: chunked payloads with re-requested missing chunks", "lane-lcm-probe"};
  lane::CommonOptions common;
  lane::add_transport_options(app, common);
  std::string mode;
  size_t bytes = 1 << 20, chunk = lane::kDefaultChunkSize;
  int requests = 10;
  double timeout_s = 10, max_s = 60;
  app.add_option("mode", mode, "serve or fetch")->required()->check(CLI::IsMember({"serve", "fetch"}));
  app.add_option("--bytes", bytes, "payload size")->check(CLI::Range(size_t(1), size_t(1) << 28));
  app.add_option("--chunk", chunk, "chunk size")->check(CLI::Range(size_t(1000), size_t(60000)));
  app.add_option("--requests", requests, "payloads to fetch")->check(CLI::Range(1, 100000));
  app.add_option("--timeout", timeout_s, "seconds to wait for one payload");
  app.add_option("--max-seconds", max_s, "serve: exit after this long");
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("lane-lcm-probe", common.log_level);
    lane::install_stop_handlers();
    auto t = lane::make_lcm_transport(lane::lcm_url(common.lcm_url));
    lane::Node node(*t, mode == "serve" ? "probe-server" : "probe-client");
    return mode == "serve" ? lane::serve(node, bytes, chunk, max_s) : lane::fetch(node, requests, bytes, timeout_s);
  });
}
