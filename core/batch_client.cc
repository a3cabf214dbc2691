#include "core/batch_client.h"

#include <algorithm>

#include "core/channels.h"
#include "core/clock.h"
#include "lane/priority_update_t.hpp"

namespace lane {

BatchClient::BatchClient(Node& node, BatchClientOptions o, int64_t first_request_id)
    : node_(node), o_(std::move(o)), next_id_(first_request_id >= 0 ? first_request_id : now_us()) {
  subscription_ = node_.subscribe<batch_chunk_t>(
      channel::kBatch, [this](const batch_chunk_t& c) { on_chunk(c); }, channel::kStreamQueue);
}

BatchClient::~BatchClient() { node_.unsubscribe(subscription_); }

int64_t BatchClient::send_new(int8_t scan_mode, int64_t scan_after, int64_t bonus_below, int size, double now_s) {
  const bool scan = scan_mode >= 0;
  Pending p;
  p.scan = scan;
  p.sent_s = now_s;
  p.req.client = o_.client;
  p.req.request_id = next_id_++;
  p.req.size = size;
  p.req.demo_fraction = o_.demo_fraction;
  p.req.mode = scan ? scan_mode : o_.mode;
  p.req.seq_len = scan ? 0 : o_.seq_len;  // 0 and 1 both mean single tuples
  p.seq_len = std::max<int32_t>(1, p.req.seq_len);
  p.req.scan_after_id = scan_after;
  p.req.bonus_below = bonus_below;
  p.req.n_missing = 0;
  node_.publish(channel::kBatchRequest, p.req);
  ++stats_.requests;
  int64_t id = p.req.request_id;
  pending_.emplace(id, std::move(p));
  return id;
}

void BatchClient::poll() { poll(mono_s()); }

void BatchClient::poll(double now_s) {
  for (auto it = pending_.begin(); it != pending_.end();) {
    Pending& p = it->second;
    const int64_t id = it->first;
    bool silent_request = p.last_chunk_s < 0 && now_s - p.sent_s >= o_.request_timeout_s;
    bool silent_partial = p.last_chunk_s >= 0 && now_s - p.last_chunk_s >= o_.chunk_timeout_s;
    if (!silent_request && !silent_partial) {
      ++it;
      continue;
    }
    if (++p.retries > o_.max_retries) {
      ++stats_.abandoned;
      reasm_.drop(id);
      it = pending_.erase(it);
      continue;
    }
    batch_request_t r = p.req;
    if (silent_partial) {
      r.missing = reasm_.missing(id);
      r.n_missing = static_cast<int32_t>(r.missing.size());
      p.last_chunk_s = now_s;
      ++stats_.rerequests;
    } else {
      p.sent_s = now_s;
      ++stats_.request_resends;
    }
    // n_missing == 0 on a known request id: the replay re-sends the whole stored payload.
    node_.publish(channel::kBatchRequest, r);
    ++it;
  }
  size_t batch_pending = 0;
  for (auto& [id, p] : pending_) batch_pending += !p.scan;
  while (static_cast<int>(batch_pending + done_.size()) < o_.prefetch) {
    send_new(-1, 0, 0, o_.batch_size, now_s);
    ++batch_pending;
  }
}

void BatchClient::on_chunk(const batch_chunk_t& c) {
  if (c.client != o_.client) return;
  auto it = pending_.find(c.request_id);
  if (it == pending_.end()) return;  // late duplicate of a finished or abandoned request
  if (c.size != static_cast<int32_t>(c.data.size())) {
    ++stats_.bad_payloads;
    return;
  }
  double now = mono_s();
  auto r = reasm_.add(c.request_id, c.index, c.count, c.total_size, c.data.data(), c.data.size(), now);
  if (r == Reassembler::Result::kRejected) {
    ++stats_.bad_payloads;
    return;
  }
  it->second.last_chunk_s = now;
  if (r == Reassembler::Result::kIncomplete || r == Reassembler::Result::kDuplicate) {
    if (r == Reassembler::Result::kIncomplete) ++stats_.chunks;
    return;
  }
  ++stats_.chunks;
  std::vector<uint8_t> bytes = reasm_.take(c.request_id);
  bool scan = it->second.scan;
  try {
    Batch b = decode_batch(bytes);
    if (b.seq_len != it->second.seq_len) throw BatchFormatError("batch: not the requested seq_len");
    (scan ? scan_done_ : done_).emplace(c.request_id, std::move(b));
    ++stats_.completed;
    pending_.erase(it);
  } catch (const BatchFormatError&) {
    ++stats_.bad_payloads;  // left pending: the request timeout re-sends it
    it->second.last_chunk_s = -1;
    it->second.sent_s = now;
  }
}

std::optional<Batch> BatchClient::try_take() {
  if (done_.empty()) return std::nullopt;
  Batch b = std::move(done_.begin()->second);
  done_.erase(done_.begin());
  return b;
}

std::optional<Batch> BatchClient::take(double timeout_s) {
  const double deadline = mono_s() + timeout_s;
  for (;;) {
    poll(mono_s());
    if (auto b = try_take()) return b;
    if (mono_s() >= deadline) return std::nullopt;
    node_.spin_once(2);
  }
}

int64_t BatchClient::request_scan(int64_t after_id, int max_tuples) {
  return send_new(batch_request_t::MODE_SCAN, after_id, 0, max_tuples, mono_s());
}

std::optional<Batch> BatchClient::take_scan(int64_t id) {
  auto it = scan_done_.find(id);
  if (it == scan_done_.end()) return std::nullopt;
  Batch b = std::move(it->second);
  scan_done_.erase(it);
  return b;
}

std::optional<Batch> BatchClient::scan(int64_t after_id, int max_tuples, double timeout_s) {
  return wait_scan(request_scan(after_id, max_tuples), timeout_s);
}

std::optional<Batch> BatchClient::scan_stale(int64_t after_id, int max_tuples, int64_t bonus_below, double timeout_s) {
  return wait_scan(send_new(batch_request_t::MODE_SCAN_STALE, after_id, bonus_below, max_tuples, mono_s()), timeout_s);
}

std::optional<Batch> BatchClient::wait_scan(int64_t id, double timeout_s) {
  const double deadline = mono_s() + timeout_s;
  for (;;) {
    if (auto b = take_scan(id)) return b;
    if (mono_s() >= deadline || pending_.count(id) == 0) {
      pending_.erase(id);
      reasm_.drop(id);
      return std::nullopt;
    }
    poll(mono_s());
    node_.spin_once(2);
  }
}

void BatchClient::update_priorities(const std::vector<int64_t>& tuple_ids, const std::vector<float>& priorities) {
  priority_update_t m;
  m.client = o_.client;
  size_t n = std::min(tuple_ids.size(), priorities.size());
  m.n = static_cast<int32_t>(n);
  m.tuple_id.assign(tuple_ids.begin(), tuple_ids.begin() + n);
  m.priority.assign(priorities.begin(), priorities.begin() + n);
  node_.publish(channel::kPriority, m);
}

}  // namespace lane
