#include "embedder/embedder.h"

#include <algorithm>
#include <cmath>

namespace lane::embedder {

ModelSpec model_spec_for(const EmbedderOptions& o, int feature_dim) {
  ModelSpec s = o.model;
  s.feature_dim = feature_dim;
  return s;
}

namespace {
std::unique_ptr<FeatureExtractor> checked_extractor(const FeatureSpec& s) { return make_feature_extractor(s); }
std::mt19937& seeded(std::mt19937& rng) { return rng; }
}  // namespace

Embedder::Embedder(const EmbedderOptions& o)
    : o_(o),
      extractor_(checked_extractor(o.features)),
      cache_(extractor_->dim(), o.aug_views, o.model.action_dim, extractor_->byte_exact()),
      rng_(o.seed),
      serving_(model_spec_for(o, extractor_->dim()), seeded(rng_)),
      training_(model_spec_for(o, extractor_->dim()), seeded(rng_)),
      trainer_(training_, o.train, o.seed * 7919u + 17u) {
  o_.model.feature_dim = extractor_->dim();
  next_round_at_ = o_.embed_every;
  nn::copy_params(training_.params(), serving_.params());
  views_.resize(size_t(cache_.views()) * size_t(cache_.feature_dim()));
}

void Embedder::check_action(const float* a, int n) const {
  if (n != o_.model.action_dim)
    throw FeatureError("action has " + std::to_string(n) + " dims, model expects " + std::to_string(o_.model.action_dim));
  check_finite(a, n, "action");
}

int64_t Embedder::add_record(const RecordKey& key, const ObservationView& obs, const float* action, int action_dim,
                             bool is_demo, bool terminal, bool from_stream) {
  if (cache_.contains(key)) return -1;
  if (key.step > 0) check_action(action, action_dim);
  const int d = cache_.feature_dim();
  extractor_->extract(obs, nullptr, views_.data());  // view 0: unaugmented
  for (int v = 1; v < cache_.views(); ++v) extractor_->extract(obs, &rng_, views_.data() + size_t(v) * d);
  check_finite(views_.data(), int(views_.size()), "features");
  const int64_t i = cache_.add(key, views_.data(), action, is_demo, terminal);
  if (i >= 0 && !is_demo && key.step > 0) {
    ++online_transitions_;
    if (from_stream) ++env_steps_;
  }
  return i;
}

int64_t Embedder::add_transition(const transition_t& t, bool from_stream) {
  if (t.image_bytes != int64_t(t.n_cameras) * t.height * t.width * 3 || int(t.images.size()) != t.image_bytes)
    throw FeatureError("transition image_bytes " + std::to_string(t.image_bytes) + " does not match " +
                       std::to_string(int(t.n_cameras)) + " x " + std::to_string(t.height) + " x " +
                       std::to_string(t.width) + " x 3");
  ObservationView v{t.n_cameras, t.height, t.width, t.images.data(), t.proprio.data(), t.proprio_dim};
  return add_record({t.actor_id, t.episode_id, t.step}, v, t.action.data(), t.action_dim, t.is_demo, t.terminal,
                    from_stream);
}

int Embedder::add_scan(const Batch& b, std::vector<int64_t>* reached, bool missed_from_stream) {
  int added = 0;
  const size_t ib = b.image_bytes();
  for (size_t i = 0; i < b.size(); ++i) {
    const RecordKey k{b.actor_id[i], b.episode_id[i], b.step[i]};
    const float* pp = b.proprio_dim ? b.proprio.data() + i * size_t(b.proprio_dim) : nullptr;
    const float* np = b.proprio_dim ? b.next_proprio.data() + i * size_t(b.proprio_dim) : nullptr;
    if (k.step == 1 && !cache_.contains({k.actor_id, k.episode_id, 0})) {
      ObservationView o{b.n_cameras, b.height, b.width, b.obs.data() + i * ib, pp, b.proprio_dim};
      added += add_record({k.actor_id, k.episode_id, 0}, o, nullptr, 0, b.is_demo[i], false,
                          missed_from_stream) >= 0;
    }
    ObservationView o2{b.n_cameras, b.height, b.width, b.next_obs.data() + i * ib, np, b.proprio_dim};
    const int64_t r = add_record(k, o2, b.actions.data() + i * size_t(b.action_dim), b.action_dim, b.is_demo[i],
                                 b.terminal[i], missed_from_stream);
    added += r >= 0;
    if (reached) reached->push_back(r >= 0 ? r : cache_.find(k));
  }
  return added;
}

void Embedder::latents(const std::vector<int64_t>& records, nn::Matf& out) { latents_of(serving_, records, out); }

double Embedder::latent_spread(EmbedModel<float>& m) {
  const auto& tr = cache_.transitions();
  if (tr.empty()) return 0;
  constexpr size_t kSample = 2048;  // evenly strided over the cache: cheap, and covers it
  std::vector<int64_t> rs;
  const size_t stride = std::max<size_t>(1, tr.size() / kSample);
  for (size_t i = 0; i < tr.size(); i += stride) rs.push_back(tr[i]);
  nn::Matf z;
  latents_of(m, rs, z);
  const Eigen::VectorXf c = z.rowwise().mean();
  return std::sqrt(double((z.colwise() - c).squaredNorm()) / double(z.cols()));
}

void Embedder::latents_of(EmbedModel<float>& m, const std::vector<int64_t>& records, nn::Matf& out) {
  const int d = cache_.feature_dim();
  out.resize(o_.model.latent_dim, Eigen::Index(records.size()));
  constexpr size_t kBlock = 2048;  // batched encoder GEMMs, bounded memory
  nn::Matf w, mu;
  for (size_t b0 = 0; b0 < records.size(); b0 += kBlock) {
    const size_t nb = std::min(kBlock, records.size() - b0);
    w.resize(d, Eigen::Index(nb));
    for (size_t i = 0; i < nb; ++i) cache_.copy_view(records[b0 + i], 0, w.col(Eigen::Index(i)).data());
    m.encode_mean(nn::cmap(w), mu, ws_);
    out.middleCols(Eigen::Index(b0), Eigen::Index(nb)) = mu;
  }
}

std::vector<BonusEntry> Embedder::bonus_now(const std::vector<int64_t>& records) {
  std::vector<BonusEntry> out;
  if (status_.model_version <= 0) return out;
  std::vector<int64_t> rs;
  for (int64_t r : records)
    if (r >= 0 && cache_.record(r).key.step > 0) rs.push_back(r);
  if (rs.empty()) return out;
  nn::Matf z;
  latents(rs, z);
  std::vector<Nearest> nn_out;
  nearest_demos(demo_, z, nn_out);
  for (size_t i = 0; i < rs.size(); ++i) {
    const CachedRecord& r = cache_.record(rs[i]);
    out.push_back({r.key, bonus_of(nn_out[i], demo_, epsilon_, r.terminal, o_.bonus)});
  }
  return out;
}

bool Embedder::round_due() const {
  return !trainer_.active() && !held_ && int64_t(cache_.n_transitions()) >= 1 && env_steps_ >= next_round_at_;
}

int64_t Embedder::pace_steps() const {
  if (o_.serve_lag < 0) return -1;
  return (trainer_.active() || held_ ? round_at_ : next_round_at_) + o_.serve_lag;
}

bool Embedder::work(int max_steps) {
  if (!trainer_.active() && !held_) {
    if (!round_due()) return false;
    // Paced, a round belongs to its schedule point (the actors' pace counts on it); unpaced, to
    // the last multiple of embed_every passed, so a late round does not queue up the ones it missed.
    round_at_ = o_.serve_lag >= 0 ? next_round_at_ : env_steps_ / o_.embed_every * o_.embed_every;
    next_round_at_ = round_at_ + o_.embed_every;
    if (o_.capacity > 0) evicted_ += int64_t(cache_.evict_oldest_online(size_t(o_.capacity)));
    // Until a model is served, every round trains from the initial parameters: run it to
    // embed_iters (the plateau stop cut reach's first models at 300 steps with an unused latent:
    // spread 0.06-0.11, 83-96% of transitions "near" the demo; docs/EMBEDDER.md).
    trainer_.begin_round(status_.model_version == 0);
  }
  if (trainer_.active()) {
    for (int i = 0; i < max_steps && trainer_.step(cache_); ++i) {
    }
    if (trainer_.active()) return false;
    held_ = o_.serve_lag >= 0;
  }
  if (held_) {
    if (!serve_due()) return false;
    held_ = released_ = false;
  }
  // Round over: the trained parameters become the serving model (only if finite and not
  // collapsed); otherwise the next round starts again from the serving model.
  bool finite = true;
  for (auto* p : training_.params()) finite = finite && p->value.allFinite();
  status_.spread = finite ? latent_spread(training_) : 0.0;
  if (finite && trainer_.iters() > 0 && status_.spread >= o_.min_spread) {
    nn::copy_params(serving_.params(), training_.params());
    ++status_.model_version;
  } else {
    if (trainer_.iters() > 0) ++status_.rejected_models;
    nn::copy_params(training_.params(), serving_.params());
    trainer_.reset_optimizer();
  }
  status_.loss = trainer_.recent();
  status_.train_iters = trainer_.iters();
  return true;
}

std::vector<BonusEntry> Embedder::relabel() {
  // Demo latents o_t^i (Eq. 2) and epsilon (Eq. 11).
  const auto demos = cache_.demos();
  std::vector<int64_t> demo_records;
  demo_ = DemoLatents{};
  for (size_t i = 0; i < demos.size(); ++i) {
    demo_.length.push_back(demos[i].length());
    for (size_t t = 0; t < demos[i].records.size(); ++t) {
      demo_records.push_back(demos[i].records[t]);
      demo_.demo.push_back(int(i));
      demo_.t.push_back(int(t));
    }
  }
  latents(demo_records, demo_.z);
  epsilon_ = compute_epsilon(demo_);
  status_.epsilon = epsilon_;
  status_.n_demos = int(demos.size());
  status_.n_transitions = int64_t(cache_.n_transitions());
  std::vector<BonusEntry> out;
  if (status_.model_version <= 0) return out;
  // Eq. 12-13 for every transition's reached observation o'.
  const auto& tr = cache_.transitions();
  nn::Matf z;
  latents(tr, z);
  std::vector<Nearest> near;
  nearest_demos(demo_, z, near);
  out.reserve(tr.size());
  int64_t n_near = 0;
  for (size_t i = 0; i < tr.size(); ++i) {
    const CachedRecord& r = cache_.record(tr[i]);
    if (near[i].column >= 0 && double(near[i].dist) <= bonus_radius(epsilon_, o_.bonus)) ++n_near;
    out.push_back({r.key, bonus_of(near[i], demo_, epsilon_, r.terminal, o_.bonus)});
  }
  status_.near_fraction = tr.empty() ? 0.0 : double(n_near) / double(tr.size());
  return out;
}

void Embedder::count_cached_steps() { env_steps_ = std::max(env_steps_, online_transitions_); }

void Embedder::restore(int64_t model_version, int64_t env_steps) {
  nn::copy_params(training_.params(), serving_.params());
  status_.model_version = model_version;
  env_steps_ = env_steps;
  next_round_at_ = (env_steps / o_.embed_every + 1) * o_.embed_every;
  round_at_ = next_round_at_ - o_.embed_every;
}

}  // namespace lane::embedder
