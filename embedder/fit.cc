#include "embedder/fit.h"

#include <limits>

namespace lane::embedder {

FitReport fit_records(Embedder& e, RecordDb& db, const std::function<void(const EmbedderStatus&)>& on_round) {
  FitReport r;
  db.for_each([&](int64_t, const transition_t& t) {
    try {
      if (e.add_transition(t) >= 0) ++r.records;
    } catch (const FeatureError&) {
      ++r.rejected;
    }
    // A due round trains to its end at once; its model serves now, or (embedder.serve_lag)
    // when the records reach its serve point, as in the service.
    if ((e.round_due() || e.serve_due()) && e.work(std::numeric_limits<int>::max())) {
      e.relabel();
      ++r.rounds;
      if (on_round) on_round(e.status());
    }
    return true;
  });
  r.status = e.status();
  return r;
}

}  // namespace lane::embedder
