#include "core/nn/parallel.h"

#include <Eigen/Core>

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define LANE_NN_PAUSE() _mm_pause()
#else
#define LANE_NN_PAUSE() ((void)0)
#endif

namespace lane::nn {

namespace {

constexpr int kSpins = 4000;  // ~10-40 us of polling before sleeping

class Pool {
 public:
  ~Pool() { resize(1); }
  int threads() const { return n_; }

  void resize(int n) {
    if (n < 1) n = 1;
    if (n == n_) return;
    {
      std::lock_guard<std::mutex> l(mu_);
      stop_ = true;
      ++gen_;
    }
    cv_.notify_all();
    for (auto& w : workers_) w.join();
    workers_.clear();
    stop_ = false;
    n_ = n;
    // each worker starts from the current generation, so a run() issued before it is scheduled
    // is still seen as new
    const uint64_t start = gen_.load();
    next_.store(n, std::memory_order_relaxed);  // nothing to claim until the first run()
    for (int i = 1; i < n; ++i) workers_.emplace_back([this, start] { loop(start); });
  }

  void run(const std::function<void(int)>& task) {
    // Nested calls, and calls from a second thread while the pool is busy, run serially.
    std::unique_lock<std::mutex> busy(run_mu_, std::try_to_lock);
    if (n_ == 1 || in_task_ || !busy.owns_lock()) {
      for (int i = 0; i < n_; ++i) task(i);
      return;
    }
    task_ = &task;
    done_.store(0, std::memory_order_relaxed);
    next_.store(1, std::memory_order_release);  // task 0 is the caller's
    {
      std::lock_guard<std::mutex> l(mu_);
      gen_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();
    in_task_ = true;
    task(0);
    // Tasks no worker has claimed yet (a worker still asleep, or preempted by another process on
    // a busy machine) run here instead of being waited for. A task's index, not the thread that
    // runs it, picks its slice and scratch, so the results are the same bits either way.
    for (int i; (i = next_.fetch_add(1, std::memory_order_acq_rel)) < n_;) {
      task(i);
      done_.fetch_add(1, std::memory_order_acq_rel);
    }
    in_task_ = false;
    const int others = n_ - 1;
    for (int s = 0; s < kSpins && done_.load(std::memory_order_acquire) != others; ++s) LANE_NN_PAUSE();
    if (done_.load(std::memory_order_acquire) != others) {
      std::unique_lock<std::mutex> l(mu_);
      done_cv_.wait(l, [&] { return done_.load(std::memory_order_acquire) == others; });
    }
    task_ = nullptr;
  }

 private:
  void loop(uint64_t seen) {
    in_task_ = true;  // a kernel running on a worker never fans out again
    for (;;) {
      for (int s = 0; s < kSpins && gen_.load(std::memory_order_acquire) == seen; ++s) LANE_NN_PAUSE();
      if (gen_.load(std::memory_order_acquire) == seen) {
        std::unique_lock<std::mutex> l(mu_);
        cv_.wait(l, [&] { return gen_.load(std::memory_order_acquire) != seen; });
      }
      seen = gen_.load(std::memory_order_acquire);
      if (stop_) return;
      // Claim tasks until none is left; a claim made after the caller has taken them all (this
      // worker woke late) gets an index >= n_ and runs nothing.
      for (int i; (i = next_.fetch_add(1, std::memory_order_acq_rel)) < n_;) {
        (*task_)(i);
        if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == n_ - 1) {
          std::lock_guard<std::mutex> l(mu_);
          done_cv_.notify_one();
        }
      }
    }
  }

  int n_ = 1;
  std::vector<std::thread> workers_;
  std::mutex mu_, run_mu_;
  std::condition_variable cv_, done_cv_;
  std::atomic<uint64_t> gen_{0};
  std::atomic<int> next_{0};  // the next task index to claim in the current run()
  std::atomic<int> done_{0};  // tasks 1..n_-1 finished in the current run()
  const std::function<void(int)>* task_ = nullptr;
  std::atomic<bool> stop_{false};
  static thread_local bool in_task_;
};

thread_local bool Pool::in_task_ = false;

Pool& pool() {
  static Pool* p = [] {
    Eigen::setNbThreads(1);  // Eigen's kernels stay serial; we split the work ourselves
    return new Pool();        // leaked on purpose: no join at static destruction
  }();
  return *p;
}

}  // namespace

int nn_threads() { return pool().threads(); }
void set_pool_threads(int n) { pool().resize(n); }
void run_on_pool(const std::function<void(int)>& task) { pool().run(task); }

}  // namespace lane::nn
