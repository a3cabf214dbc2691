// One filled-in sample of every lane LCM type, as encoded bytes keyed by type name: used by the
// C++ round-trip test and by the Java jar check (lane-lcm-samples writes them to files).
#pragma once

#include <map>
#include <string>
#include <vector>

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

namespace lane::testing {

template <class T>
std::vector<uint8_t> encode(const T& m) {
  std::vector<uint8_t> b(m.getEncodedSize());
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

inline header_t sample_header(int64_t seq) {
  header_t h;
  h.utime = 1700000000000000 + seq;
  h.sender = "sample-" + std::to_string(seq);
  h.seq = seq;
  return h;
}

inline transition_t sample_transition() {
  transition_t t;
  t.header = sample_header(1);
  t.actor_id = 3;
  t.actor_epoch = 123456789;
  t.record_seq = 42;
  t.episode_id = 7;
  t.step = 5;
  t.policy_version = 2;
  t.is_demo = true;
  t.terminal = false;
  t.truncated = true;
  t.reward = -1.0f;
  t.task = "lift";
  t.action = {0.1f, -0.2f, 0.3f, 0.f, 0.f, 0.5f, 1.f};
  t.action_dim = 7;
  t.n_cameras = 2;
  t.height = 4;
  t.width = 4;
  for (int i = 0; i < 2 * 4 * 4 * 3; ++i) t.images.push_back(static_cast<uint8_t>(i * 5));
  t.image_bytes = static_cast<int32_t>(t.images.size());
  t.proprio = {0.5f, 0.25f};
  t.proprio_dim = 2;
  return t;
}

// type name -> encoded bytes
inline std::map<std::string, std::vector<uint8_t>> all_samples() {
  std::map<std::string, std::vector<uint8_t>> s;
  s["transition_t"] = encode(sample_transition());
  ack_t a;
  a.header = sample_header(2);
  a.n = 2;
  a.actor_id = {0, 1};
  a.actor_epoch = {10, 11};
  a.acked_seq = {99, -1};
  s["ack_t"] = encode(a);
  batch_request_t r;
  r.header = sample_header(3);
  r.client = "learner";
  r.request_id = 17;
  r.size = 128;
  r.demo_fraction = 0.25f;
  r.mode = batch_request_t::MODE_PRIORITIZED;
  r.scan_after_id = 0;
  r.bonus_below = 0;
  r.seq_len = 0;
  r.n_missing = 2;
  r.missing = {3, 9};
  r.shm_name = "";
  r.shm_slot = -1;
  s["batch_request_t"] = encode(r);
  batch_chunk_t c;
  c.header = sample_header(4);
  c.client = "learner";
  c.request_id = 17;
  c.index = 1;
  c.count = 3;
  c.total_size = 10;
  c.in_shm = 0;
  c.data = {1, 2, 3, 4};
  c.size = 4;
  s["batch_chunk_t"] = encode(c);
  policy_chunk_t p;
  p.header = sample_header(5);
  p.version = 8;
  p.payload_id = 80;
  p.index = 0;
  p.count = 1;
  p.total_size = 3;
  p.data = {9, 8, 7};
  p.size = 3;
  s["policy_chunk_t"] = encode(p);
  bonus_t b;
  b.header = sample_header(6);
  b.model_version = 4;
  b.n = 2;
  b.actor_id = {0, 1};
  b.episode_id = {5, 6};
  b.step = {3, 4};
  b.bonus = {-0.5f, 0.f};
  b.part = 0;
  b.parts = 1;
  s["bonus_t"] = encode(b);
  embedder_status_t e;
  e.header = sample_header(7);
  e.model_version = 4;
  e.epsilon = 0.75f;
  e.recon_loss = 1.5f;
  e.kl_loss = 0.25f;
  e.dynamics_loss = 0.125f;
  e.near_fraction = 0.5f;
  e.n_transitions = 1000;
  e.n_demos = 5;
  e.train_iters = 300;
  e.latent_spread = 0.875f;
  e.rejected_models = 2;
  e.pace_steps = 900;
  s["embedder_status_t"] = encode(e);
  episode_t ep;
  ep.header = sample_header(8);
  ep.actor_id = 1;
  ep.episode_id = 6;
  ep.task = "reach";
  ep.episode_return = -12.f;
  ep.length = 13;
  ep.success = true;
  ep.eval = false;
  ep.policy_version = 3;
  ep.env_steps = 500;
  s["episode_t"] = encode(ep);
  stats_t st;
  st.header = sample_header(9);
  st.role = "replay";
  st.n = 2;
  st.names = {"records", "gaps"};
  st.values = {1000.0, 0.0};
  s["stats_t"] = encode(st);
  heartbeat_t hb;
  hb.header = sample_header(10);
  hb.role = "learner";
  hb.pid = 1234;
  hb.state = "running";
  hb.uptime_s = 12.5;
  hb.detail = "updates 100";
  s["heartbeat_t"] = encode(hb);
  control_t ct;
  ct.header = sample_header(11);
  ct.command = "checkpoint";
  ct.target = "*";
  s["control_t"] = encode(ct);
  priority_update_t pu;
  pu.header = sample_header(13);
  pu.client = "learner";
  pu.n = 2;
  pu.tuple_id = {5, 9};
  pu.priority = {0.5f, 2.f};
  s["priority_update_t"] = encode(pu);
  header_t h = sample_header(12);
  s["header_t"] = encode(h);
  return s;
}

}  // namespace lane::testing
