#include "embedder/fit.h"

#include <limits>

namespace lane::embedder {

namespace {
void run_round(Embedder& e, FitReport& r, const std::function<void(const EmbedderStatus&)>& on_round) {
  while (!e.work(std::numeric_limits<int>::max())) {
  }
  e.relabel();
  ++r.rounds;
  if (on_round) on_round(e.status());
}
}  // namespace

FitReport fit_records(Embedder& e, RecordDb& db, const std::function<void(const EmbedderStatus&)>& on_round) {
  FitReport r;
  db.for_each([&](int64_t, const transition_t& t) {
    try {
      if (e.add_transition(t) >= 0) ++r.records;
    } catch (const FeatureError&) {
      ++r.rejected;
    }
    if (e.round_due()) run_round(e, r, on_round);
    return true;
  });
  r.status = e.status();
  return r;
}

}  // namespace lane::embedder
