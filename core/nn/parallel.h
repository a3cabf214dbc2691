// Coarse data parallelism for the numeric kernels: a range is cut into one contiguous chunk per
// thread and each chunk runs a single-threaded Eigen kernel on a small persistent pool. Chunk i
// is a task that whichever thread comes first runs (the caller takes those no worker has claimed
// yet), so its index, not the thread, picks its slice and scratch: the same bits either way.
// Why not Eigen's OpenMP GEMM: measured here on a loaded 2-core machine it ran 4-9x SLOWER with 2
// threads than with 1 (OpenMP busy-waits at every block); the pool spins only briefly, then sleeps.
// The pool is process-wide; a call made while another thread holds it runs serially on the caller
// (thread-safe, never blocks on the pool). set_num_threads must not race with running kernels.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <functional>

namespace lane::nn {

// Threads used by parallel_chunks (1 = serial). set_num_threads (optim.h) sets it.
int nn_threads();
void set_pool_threads(int n);
// Runs task(i) once for each i in [0, nn_threads()) on the pool (i = 0 on the caller; others on
// a worker, or on the caller when no worker has claimed them yet) and waits for all.
void run_on_pool(const std::function<void(int)>& task);

// How many chunks parallel_chunks(n, min_chunk, f) cuts [0, n) into (1: it runs serially).
inline int chunk_count(Eigen::Index n, Eigen::Index min_chunk) {
  return int(std::max<Eigen::Index>(1, std::min<Eigen::Index>(nn_threads(), n / std::max<Eigen::Index>(1, min_chunk))));
}

// Runs f(chunk, begin, end) on [0, n) cut into at most nn_threads() chunks, each at least
// min_chunk long (chunk < nn_threads(): the index of its scratch and partial sums), serially as
// f(0, 0, n) when that leaves one chunk.
template <class F>
void parallel_chunks(Eigen::Index n, Eigen::Index min_chunk, F&& f) {
  const int t = chunk_count(n, min_chunk);
  if (t <= 1) {
    f(0, Eigen::Index(0), n);
    return;
  }
  run_on_pool([&](int i) {
    if (i >= t) return;
    const Eigen::Index b = n * i / t, e = n * (i + 1) / t;
    if (e > b) f(i, b, e);
  });
}

}  // namespace lane::nn
