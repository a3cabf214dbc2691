#include "core/bus/batch_client.h"

#include <algorithm>

#include "core/bus/channels.h"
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
  p.slot = scan ? -1 : take_slot(now_s);
  p.req.shm_name = p.slot >= 0 ? shm_->name() : std::string();
  p.req.shm_slot = p.slot;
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
  if (c.in_shm) return on_shm_notice(c, it->second);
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
  const int slot = it->second.slot;
  if (!complete(c.request_id, it->second, decode_checked(it->second, bytes.data(), bytes.size()), bytes.size(), now))
    return;
  if (slot >= 0 && shm_) {
    // The replay could not use the slot: another host, a segment it refused or lost (it was
    // restarted after the name was removed), or a batch larger than a slot.
    ++stats_.shm_fallbacks;
    drop_shm(shm_->linked() ? o_.shm_retry_s : 0);
  }
}

void BatchClient::on_shm_notice(const batch_chunk_t& c, Pending& p) {
  if (p.slot < 0 || !shm_ || p.req.shm_name != shm_->name()) return;  // not ours (any more): re-sent on timeout
  const double now = mono_s();
  p.last_chunk_s = now;
  std::optional<Batch> b;
  size_t bytes = 0;
  const bool whole = shm_->read(p.slot, c.request_id, [&](const uint8_t* data, size_t size) {
    bytes = size;
    b = decode_checked(p, data, size);
  });
  if (!whole) {
    ++stats_.shm_torn;  // the timeout re-sends the request
    p.last_chunk_s = -1;
    return;
  }
  ++stats_.chunks;
  shm_->unlink();  // the replay has it mapped: no name left behind if this process is killed
  if (complete(c.request_id, p, std::move(b), bytes, now)) ++stats_.shm_batches;
}

std::optional<Batch> BatchClient::decode_checked(const Pending& p, const uint8_t* data, size_t size) {
  try {
    Batch b = decode_batch(data, size);
    if (b.seq_len == p.seq_len) return b;
  } catch (const BatchFormatError&) {
  }
  return std::nullopt;
}

bool BatchClient::complete(int64_t id, Pending& p, std::optional<Batch> b, size_t size, double now_s) {
  if (!b) {
    ++stats_.bad_payloads;  // left pending: the request timeout re-sends it
    p.last_chunk_s = -1;
    p.sent_s = now_s;
    return false;
  }
  if (!p.scan) largest_payload_ = std::max(largest_payload_, size);
  (p.scan ? scan_done_ : done_).emplace(id, std::move(*b));
  ++stats_.completed;
  pending_.erase(id);
  return true;
}

int BatchClient::take_slot(double now_s) {
  if (!o_.shared_memory || largest_payload_ == 0) return -1;  // sized by the first batch over the bus
  if (!shm_) {
    if (now_s < shm_retry_at_s_) return -1;
    try {
      shm_ = ShmSlots::create(std::max(1, o_.prefetch), largest_payload_ + largest_payload_ / 8 + 4096);
    } catch (const ShmError&) {
      shm_retry_at_s_ = now_s + o_.shm_retry_s;  // e.g. /dev/shm full: the bus meanwhile
      return -1;
    }
  }
  std::vector<bool> used(size_t(shm_->slots()), false);
  for (auto& [id, p] : pending_)
    if (p.slot >= 0) used[size_t(p.slot)] = true;
  for (int i = 0; i < shm_->slots(); ++i)
    if (!used[size_t(i)]) return i;
  return -1;
}

void BatchClient::drop_shm(double retry_in_s) {
  // Pending requests that named the segment are not re-sent: a notice for one is ignored and its
  // timeout re-sends it over the bus.
  for (auto& [id, p] : pending_)
    if (p.slot >= 0) {
      p.slot = -1;
      p.req.shm_name.clear();
      p.req.shm_slot = -1;
    }
  shm_.reset();
  shm_retry_at_s_ = mono_s() + retry_in_s;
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
