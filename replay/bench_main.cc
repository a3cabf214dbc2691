// lane-bench-replay: ingest of 2x64x64 step records over LCM (records/s, acked records lost)
// and batch service (128-tuple batches/s and MB/s through BatchClient), each with an
// in-process baseline of the same work without LCM (ratio = over LCM / in-process); and the
// replay's CPU per batch of windows (seq_len L, batch_size / L windows) against single-tuple
// batches of as many tuples, in-process. Run inside scripts/netns (`--no-lcm`: only the
// in-process batch figures, on a store filled directly; publishes nothing).
// One JSON object per figure per line (CONVENTIONS.md).
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "core/bus/batch_client.h"
#include "core/bus/channels.h"
#include "core/cli.h"
#include "core/clock.h"
#include "core/bus/node.h"
#include "core/bus/outbox.h"
#include "core/bus/transport.h"
#include "lane/ack_t.hpp"
#include "replay/replay_store.h"
#include "replay/service.h"
#include "replay/synthetic.h"

namespace {

void figure(const char* name, double value, const char* unit, double baseline, long n, const std::string& config) {
  std::printf("{\"bench\": \"replay\", \"name\": \"%s\", \"value\": %.4g, \"unit\": \"%s\"", name, value, unit);
  if (baseline > 0) std::printf(", \"baseline\": %.4g, \"ratio\": %.3f", baseline, value / baseline);
  std::printf(", \"n\": %ld, \"config\": \"%s\"}\n", n, config.c_str());
  std::fflush(stdout);
}

double cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// CPU ms per built + encoded batch of `size` x seq_len tuples (this thread: the replay's loop).
double batch_cpu_ms(lane::replay::ReplayStore& store, int size, int seq_len, int n, double* tuples_per_batch) {
  lane::batch_request_t r{};
  r.size = size;
  r.seq_len = seq_len;
  r.demo_fraction = 0.15f;
  r.mode = lane::batch_request_t::MODE_PRIORITIZED;
  std::string err;
  lane::Batch b;
  std::vector<uint8_t> payload;
  size_t tuples = 0;
  const double t0 = cpu_s();
  for (int i = 0; i < n; ++i) {
    r.request_id = i;
    if (!store.build_batch(r, &b, &err)) throw std::runtime_error(err);
    lane::encode_batch(b, payload);
    tuples += b.size();
  }
  *tuples_per_batch = double(tuples) / n;
  return (cpu_s() - t0) * 1e3 / n;
}

// Windows of seq_len against single tuples, the same number of tuples per batch, same store.
void window_figures(lane::replay::ReplayStore& store, int batch_size, int seq_len, int n, const std::string& cfg) {
  const int windows = std::max(1, batch_size / seq_len);
  double t_single = 0, t_window = 0;
  const double single = batch_cpu_ms(store, windows * seq_len, 1, n, &t_single);
  const double window = batch_cpu_ms(store, windows, seq_len, n, &t_window);
  const std::string c = cfg + ", PER, " + std::to_string(windows) + " windows of " + std::to_string(seq_len) +
                        " vs " + std::to_string(windows * seq_len) + " single tuples";
  figure("window_batch_cpu_ms", window, "ms", single, n, c);
  figure("window_batch_tuples", t_window, "tuples", t_single, n, c);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-replay: replay ingest and batch-service benchmark (run in scripts/netns)",
               "lane-bench-replay"};
  lane::CommonOptions common;
  lane::add_transport_options(app, common);
  int records = 20000, batches = 60, window = 128, batch_size = 128, prefetch = 2, steps = 50;
  std::string dir;
  int wal_pages = 1000, page_size = 32768;
  app.add_option("--page-size", page_size, "replay.page_size for both stores");
  app.add_option("--wal-autocheckpoint", wal_pages, "replay.wal_autocheckpoint for both stores");
  app.add_option("--records", records);
  app.add_option("--batches", batches);
  app.add_option("--window", window, "Outbox records in flight");
  app.add_option("--batch-size", batch_size);
  app.add_option("--prefetch", prefetch);
  app.add_option("--dir", dir, "directory for the benchmark DB (default: a fresh temp dir)");
  int seq_len = 4, cpu_batches = 30;
  bool no_lcm = false;
  app.add_option("--seq-len", seq_len, "tuples per window for the window figures")->check(CLI::Range(2, 64));
  app.add_option("--cpu-batches", cpu_batches, "batches timed for each CPU figure")->check(CLI::Range(1, 100000));
  app.add_flag("--no-lcm", no_lcm, "only the in-process batch figures (store filled directly; no LCM)");
  return lane::run_cli(app, argc, argv, [&] {
    if (no_lcm) {
      if (dir.empty()) {
        char tmpl[] = "/tmp/lane-bench-replay-XXXXXX";
        dir = mkdtemp(tmpl);
      }
      lane::replay::RecordShape shape;  // 2 x 64 x 64 RGB, action 7
      shape.proprio_dim = 0;
      lane::replay::ReplayOptions o;
      o.db_path = dir + "/lane.db";
      o.page_size = page_size;
      o.wal_autocheckpoint_pages = wal_pages;
      {
        lane::replay::ReplayStore store(o);
        for (int64_t i = 0; i < records; ++i) {
          lane::replay::SyntheticEpisode ep{steps, false, i < 5 * steps};
          lane::transition_t r = lane::replay::make_record(1, i / steps, static_cast<int32_t>(i % steps), ep, shape);
          r.actor_epoch = 1;
          r.record_seq = i;
          store.submit(std::move(r));
          if (store.queued() >= static_cast<size_t>(o.commit_records)) store.commit();
        }
        store.commit();
        double unused = 0;
        batch_cpu_ms(store, batch_size, 1, 3, &unused);  // warm the page cache
        window_figures(store, batch_size, seq_len, cpu_batches,
                       "2x64x64 RGB, " + std::to_string(records) + " records, episodes of " + std::to_string(steps) +
                           ", page_size " + std::to_string(page_size));
      }
      std::filesystem::remove_all(dir);
      return 0;
    }
    if (std::getenv("LANE_IN_NETNS") == nullptr)
      throw CLI::ValidationError("refusing to publish LCM outside a private namespace: run it via scripts/netns");
    if (dir.empty()) {
      char tmpl[] = "/tmp/lane-bench-replay-XXXXXX";
      dir = mkdtemp(tmpl);
    }
    const std::string url = lane::lcm_url(common.lcm_url);
    lane::replay::RecordShape shape;  // 2 x 64 x 64 RGB, action 7
    shape.proprio_dim = 0;
    const std::string cfg = "2x64x64 RGB, window " + std::to_string(window) + ", B " + std::to_string(batch_size) +
                            ", prefetch " + std::to_string(prefetch) +
                            ", wal_autocheckpoint " + std::to_string(wal_pages) +
                            ", page_size " + std::to_string(page_size);
    auto make = [&](int64_t i, int32_t actor) {
      lane::replay::SyntheticEpisode ep{steps, false, i < 5 * steps};
      return lane::replay::make_record(actor, i / steps, static_cast<int32_t>(i % steps), ep, shape);
    };

    // Baseline: the same ingest straight into a ReplayStore (no LCM, same commit size).
    double base_ingest = 0;
    {
      lane::replay::ReplayOptions o;
      o.db_path = dir + "/baseline.db";
      o.wal_autocheckpoint_pages = wal_pages;
      o.page_size = page_size;
      lane::replay::ReplayStore store(o);
      const int n = std::min(records, 10000);
      double t0 = lane::mono_s();
      for (int64_t i = 0; i < n; ++i) {
        lane::transition_t r = make(i, 1);
        r.actor_epoch = 1;
        r.record_seq = i;
        store.submit(std::move(r));
        if (store.queued() >= static_cast<size_t>(o.commit_records)) store.commit();
      }
      store.commit();
      base_ingest = n / (lane::mono_s() - t0);
    }

    lane::replay::ReplayOptions o;
    o.db_path = dir + "/lane.db";
    o.wal_autocheckpoint_pages = wal_pages;
    o.page_size = page_size;
    auto store = std::make_unique<lane::replay::ReplayStore>(o);
    std::atomic<bool> stop{false};
    std::thread replay_thread([&] {
      auto t = lane::make_lcm_transport(url);
      lane::Node node(*t, "replay", lane::MacKey::load(""));
      lane::replay::ReplayService service(node, *store);
      service.run([&] { return stop.load(); });
    });
    usleep(200000);

    // Ingest over LCM through an Outbox.
    uint64_t resends = 0;
    double ingest_s = 0;
    const int64_t epoch = lane::now_us();
    {
      auto t = lane::make_lcm_transport(url);
      lane::Node node(*t, "bench-actor", lane::MacKey::load(""));
      lane::OutboxOptions oo;
      oo.actor_id = 2;
      oo.actor_epoch = epoch;
      oo.max_in_flight = static_cast<size_t>(window);
      oo.resend_timeout_s = 0.3;
      lane::Outbox box(oo);
      node.subscribe<lane::ack_t>(lane::channel::kAck, [&](const lane::ack_t& a) { box.on_ack(a); },
                                  lane::channel::kSmallQueue);
      int64_t made = 0;
      const double t0 = lane::mono_s();
      while (made < records || !box.empty()) {
        while (made < records && !box.full()) box.add(make(made++, 2));
        for (const lane::transition_t* r : box.due(lane::mono_s(), 32)) {
          lane::transition_t c = *r;
          node.publish(lane::channel::kTransition, c);
        }
        node.spin_once(1);
        while (node.spin_once(0) > 0) {
        }
        if (lane::mono_s() - t0 > 300) break;
      }
      ingest_s = lane::mono_s() - t0;
      resends = box.resends();
    }

    // Batch service over LCM: the learner's view (prefetching BatchClient).
    double batch_s = 0;
    size_t bytes = 0;
    int got = 0;
    {
      auto t = lane::make_lcm_transport(url);
      lane::Node node(*t, "bench-learner", lane::MacKey::load(""));
      lane::BatchClientOptions bo;
      bo.client = "bench";
      bo.batch_size = batch_size;
      bo.prefetch = prefetch;
      bo.demo_fraction = 0.15f;
      lane::BatchClient client(node, bo);
      if (client.take(30)) {  // warm-up
        const double t0 = lane::mono_s();
        for (; got < batches; ++got) {
          auto b = client.take(30);
          if (!b) break;
          bytes += b->obs.size() + b->next_obs.size() + b->actions.size() * 4 + b->size() * 40;
        }
        batch_s = lane::mono_s() - t0;
      }
    }
    stop = true;
    replay_thread.join();

    // Acked records lost: the outbox emptied only on acks, so every record must be stored.
    lane::Stmt q = store->records().db().prepare("SELECT COUNT(*) FROM records WHERE actor_id=2 AND actor_epoch=?");
    q.bind(1, epoch);
    q.step();
    const int64_t stored = q.col_int(0);
    const double ingest_rate = stored / ingest_s;

    // Baseline for batches: build + encode in-process (no LCM).
    double base_batches = 0;
    {
      lane::batch_request_t r{};
      r.size = batch_size;
      r.demo_fraction = 0.15f;
      std::string err;
      lane::Batch b;
      const int n = 30;
      const double t0 = lane::mono_s();
      for (int i = 0; i < n; ++i) {
        r.request_id = i;
        store->build_batch(r, &b, &err);
        auto payload = lane::encode_batch(b);
        (void)payload;
      }
      base_batches = n / (lane::mono_s() - t0);
    }
    figure("ingest_records_per_s", ingest_rate, "1/s", base_ingest, records, cfg);
    figure("ingest_lost", double(records - stored), "records", 0, records, cfg);
    figure("ingest_resends", double(resends), "records", 0, records, cfg);
    const double bps = got > 0 ? got / batch_s : 0;
    figure("batch_per_s", bps, "1/s", base_batches, got, cfg);
    figure("batch_mb_per_s", got > 0 ? bytes / batch_s / 1e6 : 0, "MB/s", 0, got, cfg);
    window_figures(*store, batch_size, seq_len, cpu_batches, cfg);
    store.reset();
    std::filesystem::remove_all(dir);
    return stored == records && got == batches ? 0 : 1;
  });
}
