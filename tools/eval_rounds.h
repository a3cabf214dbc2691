// Evaluation rounds of a run, as scripts/run_summary.py counts them: an actor's round is its
// consecutive evaluation episodes at one actor env-step value (it does not step the env for
// training while it evaluates); the run's round k is every actor's k-th round. A round is done
// when each actor that has reported an episode has closed its k-th round (by a training episode,
// or an evaluation episode at another step); an actor that joins late starts at the run's next
// round; flush() closes what is open (at a run's end).
// Feeds lane-monitor's per-round TensorBoard means. Not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <vector>

namespace lane {

class EvalRounds {
 public:
  struct Round {
    int index = 0;            // 1, 2, ...
    int64_t step = 0;         // the run's env step at the round's first episode
    int episodes = 0;
    double success_rate = 0;  // mean over the round's episodes of every actor
    double return_mean = 0;
  };
  // One episode of an actor; run_step: the run's env step it is recorded at. Returns the run's
  // rounds this episode completed, in order.
  std::vector<Round> add(int64_t actor, int64_t actor_steps, bool eval, bool success, double ret,
                         int64_t run_step);
  // Every round still open, as it stands (rounds some actor never closed included).
  std::vector<Round> flush();

 private:
  struct Sum {
    int64_t step = -1;
    int episodes = 0, successes = 0;
    double returns = 0;
  };
  struct Actor {
    int closed = 0;            // rounds this actor has closed
    int64_t open_at = -1;      // actor_steps of its open round; -1: none open
  };
  void close(Actor& a);
  std::vector<Round> ready();
  static Round summary(int index, const Sum& s);

  std::map<int64_t, Actor> actors_;
  std::map<int, Sum> sums_;  // run round index -> its episodes so far
  int emitted_ = 0;          // run rounds already returned
};

}  // namespace lane
