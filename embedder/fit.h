// `lane-embedder fit`: trains the embedder offline on a finished run's records, replaying the
// service's schedule (records in file order, a training round every embed_every env steps, a
// relabel after each) and saving the final model as a checkpoint. So embedder settings (features,
// camera, decoder, latent size) can be compared on the same experience with `near` / `project`
// in minutes, without a learning run. One thread of control; not thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "core/store/record_db.h"
#include "embedder/embedder.h"

namespace lane::embedder {

struct FitReport {
  int64_t records = 0, rejected = 0;  // rejected: records the embedder refused (sizes, NaN)
  int rounds = 0;
  EmbedderStatus status;  // after the last round
};

// Feeds every record of db to e (in id order), running each due round to its end and
// relabelling after it is served (at once, or at its serve point: embedder.serve_lag);
// on_round is called after every round. Records after the last round (fewer than embed_every env
// steps) are cached but not trained on, and a model whose serve point the file does not reach is
// not served, as in the service.
FitReport fit_records(Embedder& e, RecordDb& db, const std::function<void(const EmbedderStatus&)>& on_round);

}  // namespace lane::embedder
