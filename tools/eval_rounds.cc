#include "tools/eval_rounds.h"

#include <algorithm>

namespace lane {

void EvalRounds::close(Actor& a) {
  if (a.open_at < 0) return;
  ++a.closed;
  a.open_at = -1;
}

EvalRounds::Round EvalRounds::summary(int index, const Sum& s) {
  Round r;
  r.index = index;
  r.step = s.step;
  r.episodes = s.episodes;
  r.success_rate = s.episodes ? double(s.successes) / s.episodes : 0;
  r.return_mean = s.episodes ? s.returns / s.episodes : 0;
  return r;
}

std::vector<EvalRounds::Round> EvalRounds::ready() {
  if (actors_.empty()) return {};
  int done = 1 << 30;
  for (const auto& [id, a] : actors_) done = std::min(done, a.closed);
  std::vector<Round> out;
  while (emitted_ < done) {
    ++emitted_;
    auto it = sums_.find(emitted_);
    if (it != sums_.end()) {
      out.push_back(summary(emitted_, it->second));
      sums_.erase(it);
    }
  }
  return out;
}

std::vector<EvalRounds::Round> EvalRounds::add(int64_t actor, int64_t actor_steps, bool eval, bool success,
                                               double ret, int64_t run_step) {
  auto [it, fresh] = actors_.try_emplace(actor);
  Actor& a = it->second;
  if (fresh) a.closed = emitted_;  // an actor that joins late joins the run's next round
  if (!eval) {
    close(a);
    return ready();
  }
  if (a.open_at >= 0 && a.open_at != actor_steps) close(a);
  if (a.open_at < 0) a.open_at = actor_steps;
  Sum& s = sums_[a.closed + 1];
  if (s.step < 0 || run_step < s.step) s.step = run_step;
  ++s.episodes;
  s.successes += success ? 1 : 0;
  s.returns += ret;
  return ready();
}

std::vector<EvalRounds::Round> EvalRounds::flush() {
  std::vector<Round> out = ready();
  for (auto& [index, s] : sums_) out.push_back(summary(index, s));
  if (!sums_.empty()) emitted_ = sums_.rbegin()->first;
  sums_.clear();
  for (auto& [id, a] : actors_) a.closed = std::max(a.closed, emitted_), a.open_at = -1;
  return out;
}

}  // namespace lane
