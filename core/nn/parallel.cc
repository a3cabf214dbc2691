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
    for (int i = 1; i < n; ++i) workers_.emplace_back([this, i, start] { loop(i, start); });
  }

  void run(const std::function<void(int)>& task) {
    // Nested calls, and calls from a second thread while the pool is busy, run serially.
    std::unique_lock<std::mutex> busy(run_mu_, std::try_to_lock);
    if (n_ == 1 || in_task_ || !busy.owns_lock()) {
      for (int i = 0; i < n_; ++i) task(i);
      return;
    }
    task_ = &task;
    pending_.store(n_ - 1, std::memory_order_relaxed);
    {
      std::lock_guard<std::mutex> l(mu_);
      gen_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();
    in_task_ = true;
    task(0);
    in_task_ = false;
    for (int s = 0; s < kSpins && pending_.load(std::memory_order_acquire) != 0; ++s) LANE_NN_PAUSE();
    if (pending_.load(std::memory_order_acquire) != 0) {
      std::unique_lock<std::mutex> l(mu_);
      done_cv_.wait(l, [&] { return pending_.load(std::memory_order_acquire) == 0; });
    }
    task_ = nullptr;
  }

 private:
  void loop(int index, uint64_t seen) {
    in_task_ = true;  // a kernel running on a worker never fans out again
    for (;;) {
      for (int s = 0; s < kSpins && gen_.load(std::memory_order_acquire) == seen; ++s) LANE_NN_PAUSE();
      if (gen_.load(std::memory_order_acquire) == seen) {
        std::unique_lock<std::mutex> l(mu_);
        cv_.wait(l, [&] { return gen_.load(std::memory_order_acquire) != seen; });
      }
      seen = gen_.load(std::memory_order_acquire);
      if (stop_) return;
      (*task_)(index);
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        std::lock_guard<std::mutex> l(mu_);
        done_cv_.notify_one();
      }
    }
  }

  int n_ = 1;
  std::vector<std::thread> workers_;
  std::mutex mu_, run_mu_;
  std::condition_variable cv_, done_cv_;
  std::atomic<uint64_t> gen_{0};
  std::atomic<int> pending_{0};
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
