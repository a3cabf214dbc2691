#include "replay/service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "core/bus/channels.h"
#include "core/clock.h"
#include "lane/ack_t.hpp"
#include "lane/batch_chunk_t.hpp"
#include "lane/bonus_t.hpp"
#include "lane/priority_update_t.hpp"
#include "lane/transition_t.hpp"

namespace lane::replay {

namespace {

// A client name from the bus, safe for one log line (bounded, no control characters).
std::string printable(const std::string& s) {
  std::string out;
  for (char c : s.substr(0, 64)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out;
}

}  // namespace

ReplayService::ReplayService(Node& node, ReplayStore& store)
    : node_(node), store_(store), hb_(node, "replay"), start_s_(mono_s()) {
  subscriptions_ = {
      node_.subscribe<transition_t>(
          channel::kTransition, [this](const transition_t& r) { store_.submit(r); }, channel::kStreamQueue),
      node_.subscribe<batch_request_t>(
          channel::kBatchRequest, [this](const batch_request_t& q) { requests_.push_back(q); },
          channel::kChunkQueue),
      node_.subscribe<bonus_t>(
          channel::kBonus, [this](const bonus_t& m) { store_.apply_bonus(m); }, channel::kStreamQueue),
      node_.subscribe<priority_update_t>(
          channel::kPriority, [this](const priority_update_t& m) { store_.apply_priorities(m); },
          channel::kChunkQueue)};
  hb_.set_state("running");
}

ReplayService::~ReplayService() {
  for (int id : subscriptions_) node_.unsubscribe(id);
}

void ReplayService::publish_acks() {
  auto acks = store_.acks();
  last_ack_s_ = mono_s();
  ack_t m;  // sent when empty too: a starting actor learns its epoch from it (actor_claim.h)
  m.n = static_cast<int32_t>(acks.size());
  for (auto& a : acks) {
    m.actor_id.push_back(a.actor_id);
    m.actor_epoch.push_back(a.actor_epoch);
    m.acked_seq.push_back(a.acked_seq);
  }
  node_.publish(channel::kAck, m);
  ++c_.acks_sent;
}

void ReplayService::step(int timeout_ms) {
  const auto& o = store_.options();
  int wait = timeout_ms;
  if (store_.queued() > 0 || !requests_.empty()) wait = std::min(wait, static_cast<int>(std::ceil(o.commit_ms)));
  if (!requests_.empty()) wait = 0;
  if (node_.spin_once(wait) > 0) {
    // Drain what is waiting, bounded so commits and batches are not starved.
    for (int i = 0; i < 2048 && node_.spin_once(0) > 0; ++i) {
      if (store_.should_commit(mono_s())) break;
    }
  }
  double now = mono_s();
  if (store_.should_commit(now)) {
    store_.commit();
    publish_acks();
  } else if ((now - last_ack_s_) * 1e3 >= o.ack_period_ms) {
    publish_acks();
  }
  if (!requests_.empty()) {
    batch_request_t q = std::move(requests_.front());
    requests_.pop_front();
    serve(q);
  }
  now = mono_s();
  if (now - last_stats_s_ >= o.stats_period_s) {
    last_stats_s_ = now;
    publish_stats(node_, "replay", stats());
    const auto& c = store_.counters();
    hb_.set_detail("records " + std::to_string(c.committed) + " tuples " + std::to_string(store_.index().tuples()) +
                   " rejected " + std::to_string(c.rejected()) + " batches " + std::to_string(c_.batches_served));
  }
  hb_.tick();
}

void ReplayService::run(const std::function<bool()>& stop) {
  while (!stop()) step(20);
  store_.commit();
  publish_acks();
  hb_.set_state("stopping");
  hb_.tick(true);
}

void ReplayService::send_chunks(const std::string& client, int64_t id, const std::vector<uint8_t>& payload,
                                const std::vector<int>& which) {
  auto ranges = chunk_ranges(payload.size(), static_cast<size_t>(store_.options().chunk_size));
  batch_chunk_t m;
  m.client = client;
  m.request_id = id;
  m.count = static_cast<int32_t>(ranges.size());
  m.total_size = static_cast<int64_t>(payload.size());
  m.in_shm = 0;
  auto send = [&](size_t i) {
    m.index = static_cast<int32_t>(i);
    m.data.assign(payload.begin() + ranges[i].first, payload.begin() + ranges[i].second);
    m.size = static_cast<int32_t>(m.data.size());
    node_.publish(channel::kBatch, m);
    ++c_.chunks_sent;
  };
  if (which.empty()) {
    for (size_t i = 0; i < ranges.size(); ++i) send(i);
  } else {
    for (int i : which)
      if (i >= 0 && static_cast<size_t>(i) < ranges.size()) {
        send(static_cast<size_t>(i));
        ++c_.chunks_resent;
      }
  }
}

ShmSlots* ReplayService::segment_for(const batch_request_t& q) {
  if (q.shm_name.empty()) return nullptr;
  auto it = shm_.find(q.client);
  if (it != shm_.end() && it->second.name() == q.shm_name) return &it->second;
  auto r = shm_refused_.find(q.client);
  if (r != shm_refused_.end() && r->second == q.shm_name) return nullptr;
  std::string err;
  std::optional<ShmSlots> s = ShmSlots::open(q.shm_name, &err);
  if (!s) {
    ++c_.shm_refused;
    if (shm_refused_.size() >= 64) shm_refused_.clear();  // bounded: client names come from the bus
    shm_refused_[q.client] = q.shm_name;
    const double now = mono_s();
    if (now - last_shm_log_s_ < 1.0) return nullptr;  // names come from the bus: a bounded log
    last_shm_log_s_ = now;
    spdlog::info("client '{}' named shared-memory segment '{}': {}; its batches go over the bus", printable(q.client),
                 printable(q.shm_name), err);
    return nullptr;
  }
  if (it != shm_.end()) shm_.erase(it);  // the client's earlier segment (it was restarted)
  if (shm_.size() >= 16) shm_.erase(shm_.begin());
  spdlog::info("client '{}': batches through shared memory ({} slots of {} bytes)", printable(q.client), s->slots(),
               s->capacity());
  return &shm_.emplace(q.client, std::move(*s)).first->second;
}

void ReplayService::send_shm_notice(const batch_request_t& q, size_t size) {
  batch_chunk_t m;
  m.client = q.client;
  m.request_id = q.request_id;
  m.index = 0;
  m.count = 1;
  m.total_size = static_cast<int64_t>(size);
  m.in_shm = 1;
  m.size = 0;
  node_.publish(channel::kBatch, m);
  ++c_.chunks_sent;
}

void ReplayService::serve(const batch_request_t& q) {
  auto sit = sent_.find(q.client);
  if (sit == sent_.end())
    sit = sent_.emplace(q.client, SentPayloads(static_cast<size_t>(store_.options().sent_cache))).first;
  SentPayloads& cache = sit->second;
  if (const std::vector<uint8_t>* old = cache.get(q.request_id)) {
    // A re-request: the chunks it lists, or all of them when it lists none.
    std::vector<int> which(q.missing.begin(), q.missing.begin() + std::min<size_t>(q.missing.size(), std::max(0, q.n_missing)));
    if (which.empty()) {
      auto n = chunk_ranges(old->size(), static_cast<size_t>(store_.options().chunk_size)).size();
      for (size_t i = 0; i < n; ++i) which.push_back(static_cast<int>(i));
    }
    send_chunks(q.client, q.request_id, *old, which);
    return;
  }
  if (q.n_missing > 0) return;  // chunks of a payload we no longer hold: the client gives up
  ShmSlots* seg = segment_for(q);
  if (seg && seg->holds(q.shm_slot, q.request_id)) {  // a re-request whose batch is in place
    send_shm_notice(q, 0);
    return;
  }
  std::string err;
  if (!store_.build_batch(q, &batch_, &err)) {
    ++c_.bad_requests;
    // One line when the reason changes (else once a minute), at most one a second: a broken or
    // hostile client re-sending its request cannot flood the log. The count is in LANE_STATS.
    const double now = mono_s();
    if (now - last_bad_log_s_ >= 1.0 && (err != last_bad_request_ || now - last_bad_log_s_ >= 60.0)) {
      spdlog::warn("bad batch request {} from '{}': {} ({} bad requests so far)", q.request_id, printable(q.client),
                   err, c_.bad_requests);
      last_bad_request_ = err;
      last_bad_log_s_ = now;
    }
    return;
  }
  if (seg) {
    const size_t n = encoded_batch_size(batch_);
    if (seg->write(q.shm_slot, q.request_id, n, [&](uint8_t* dst) { encode_batch(batch_, dst); })) {
      send_shm_notice(q, n);
      ++c_.batches_served;
      ++c_.batches_shm;
      return;
    }
  }
  std::vector<uint8_t> payload = std::move(spare_);
  encode_batch(batch_, payload);
  send_chunks(q.client, q.request_id, payload, {});
  spare_ = cache.put(q.request_id, std::move(payload));
  ++c_.batches_served;
}

std::vector<std::pair<std::string, double>> ReplayService::stats() const {
  const StoreCounters& c = store_.counters();
  const TupleIndex& ix = store_.index();
  return {
      {"records", double(ix.records())},
      {"tuples", double(ix.tuples())},
      {"demo_tuples", double(ix.demo_set().size())},
      {"online_tuples", double(ix.online_set().size())},
      {"received", double(c.received)},
      {"committed", double(c.committed)},
      {"duplicates", double(c.duplicates)},
      {"gaps_missing", double(store_.tracker().missing())},
      {"gap_seqs_total", double(store_.tracker().gap_seqs())},
      {"rejected", double(c.rejected() + node_.rejected(channel::kTransition))},
      {"rejected_image", double(c.rejected_image)},
      {"rejected_non_finite", double(c.rejected_non_finite)},
      {"rejected_action", double(c.rejected_action)},
      {"rejected_proprio", double(c.rejected_proprio)},
      {"rejected_key", double(c.rejected_key)},
      {"rejected_stale_epoch", double(c.rejected_stale_epoch)},
      {"commits", double(c.commits)},
      {"evicted_tuples", double(c.evicted_tuples)},
      {"bonuses_applied", double(c.bonuses_applied)},
      {"bonuses_stale", double(c.bonuses_stale)},
      {"priority_updates", double(c.priority_updates)},
      {"demos_imported", double(c.demos_imported)},
      {"demo_fraction", store_.current_demo_fraction()},
      {"batches_served", double(c_.batches_served)},
      {"window_batches", double(c.window_batches_built)},
      {"window_redraws", double(c.window_redraws)},
      {"windows_missing", double(c.windows_missing)},
      {"chunks_sent", double(c_.chunks_sent)},
      {"chunks_resent", double(c_.chunks_resent)},
      {"bad_requests", double(c_.bad_requests)},
      {"batches_shm", double(c_.batches_shm)},
      {"shm_refused", double(c_.shm_refused)},
  };
}

}  // namespace lane::replay
