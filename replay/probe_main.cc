// lane-replay-probe: a BatchClient that fetches batches and scans the whole store over LCM and
// checks them against the synthetic records of lane-replay-testactor (o is step-1 of o', pixel
// patterns, r_dense = r + bonus, demo count >= ceil(B p_d); with --seq-len L, B windows of L
// consecutive steps of one episode, an episode end only last). Prints one JSON line; exit 0 = ok.
#include <cmath>
#include <cstdio>
#include <set>

#include "core/bus/batch_client.h"
#include "core/cli.h"
#include "core/log.h"
#include "core/bus/transport.h"
#include "replay/per_math.h"
#include "replay/synthetic.h"

int main(int argc, char** argv) {
  CLI::App app{"lane-replay-probe: fetch and verify batches from lane-replay", "lane-replay-probe"};
  lane::CommonOptions common;
  lane::add_transport_options(app, common);
  int batches = 20, size = 32, prefetch = 2, seq_len = 1;
  float demo_fraction = 0.25f;
  int64_t expect_tuples = -1;
  bool prioritized = false;
  double timeout_s = 30;
  app.add_option("--batches", batches);
  app.add_option("--size", size);
  app.add_option("--prefetch", prefetch);
  app.add_option("--demo-fraction", demo_fraction);
  app.add_flag("--prioritized", prioritized);
  app.add_option("--seq-len", seq_len, "windows of this many tuples (1: single tuples)")->check(CLI::Range(1, 64));
  app.add_option("--expect-tuples", expect_tuples, "scan must find exactly this many tuples");
  app.add_option("--timeout-s", timeout_s);
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("probe", common.log_level);
    auto t = lane::make_lcm_transport(lane::lcm_url(common.lcm_url));
    lane::Node node(*t, "probe", lane::MacKey::load(""));
    lane::BatchClientOptions bo;
    bo.client = "probe";
    bo.batch_size = size;
    bo.prefetch = prefetch;
    bo.demo_fraction = demo_fraction;
    bo.mode = prioritized ? lane::batch_request_t::MODE_PRIORITIZED : lane::batch_request_t::MODE_UNIFORM;
    bo.seq_len = seq_len;
    lane::BatchClient client(node, bo);
    int bad = 0, got = 0;
    auto check_tuple = [&](const lane::Batch& b, size_t i) {
      const size_t ib = b.image_bytes();
      bool ok = lane::replay::check_synthetic_images(&b.next_obs[i * ib], ib, b.actor_id[i], b.episode_id[i], b.step[i]) &&
                lane::replay::check_synthetic_images(&b.obs[i * ib], ib, b.actor_id[i], b.episode_id[i], b.step[i] - 1) &&
                std::fabs(b.reward_dense[i] - (b.reward[i] + b.bonus[i])) < 1e-5f &&
                (b.action_dim == 0 || std::fabs(b.actions[i * b.action_dim] - lane::replay::synthetic_action(b.step[i], 0)) < 1e-6f);
      if (!ok) ++bad;
    };
    for (int k = 0; k < batches; ++k) {
      auto b = client.take(timeout_s);
      if (!b) break;
      ++got;
      if (static_cast<int>(b->size()) != size * seq_len || b->seq_len != seq_len) ++bad;
      int want = lane::demo_count(size, demo_fraction);
      if (b->demo_count() < want) ++bad;  // demo windows when seq_len > 1
      for (size_t i = 0; i < b->size(); ++i) {
        check_tuple(*b, i);
        if (i % size_t(seq_len) == 0) continue;
        if (b->actor_id[i] != b->actor_id[i - 1] || b->episode_id[i] != b->episode_id[i - 1] ||
            b->step[i] != b->step[i - 1] + 1 || b->terminal[i - 1] || b->truncated[i - 1])
          ++bad;
      }
    }
    int64_t scanned = 0, after = 0;
    std::set<int64_t> seen;
    bool scan_ok = true;
    for (;;) {
      auto page = client.scan(after, 256, timeout_s);
      if (!page) {
        scan_ok = false;
        break;
      }
      for (size_t i = 0; i < page->size(); ++i) {
        if (page->ids[i] <= after || !seen.insert(page->ids[i]).second) scan_ok = false;
        check_tuple(*page, i);
      }
      scanned += static_cast<int64_t>(page->size());
      if (page->size()) after = page->ids.back();
      if (page->scan_end) break;
    }
    const auto& s = client.stats();
    bool ok = got == batches && bad == 0 && scan_ok && (expect_tuples < 0 || scanned == expect_tuples);
    std::printf(
        "{\"batches\": %d, \"bad\": %d, \"scanned\": %lld, \"scan_ok\": %s, \"rerequests\": %llu, "
        "\"request_resends\": %llu, \"abandoned\": %llu, \"ok\": %s}\n",
        got, bad, (long long)scanned, scan_ok ? "true" : "false", (unsigned long long)s.rerequests,
        (unsigned long long)s.request_resends, (unsigned long long)s.abandoned, ok ? "true" : "false");
    return ok ? 0 : 1;
  });
}
