// The kernels' thread pool (core/nn/parallel.h): every task index runs exactly once per call,
// whichever thread claims it (the caller takes the tasks no worker has claimed yet), and a
// reduction over per-index partial sums gives the serial result's bits.
#include <gtest/gtest.h>

#include <atomic>
#include <numeric>
#include <thread>
#include <vector>

#include "core/nn/optim.h"
#include "core/nn/parallel.h"

namespace lane::nn {
namespace {

TEST(Pool, EveryTaskIndexRunsOncePerCall) {
  for (int threads : {2, 3}) {
    set_num_threads(threads);
    ASSERT_EQ(nn_threads(), threads);
    std::vector<std::atomic<int>> runs(static_cast<size_t>(threads));
    for (int call = 0; call < 20000; ++call) {
      for (auto& r : runs) r.store(0);
      run_on_pool([&](int i) { runs[size_t(i)].fetch_add(1); });
      for (int i = 0; i < threads; ++i) ASSERT_EQ(runs[size_t(i)].load(), 1) << "call " << call << " task " << i;
    }
  }
  set_num_threads(1);
}

TEST(Pool, PartialSumsPerIndexGiveTheSerialBits) {
  std::vector<float> v(100003);
  for (size_t i = 0; i < v.size(); ++i) v[i] = 1.0f / float(1 + i % 977);
  auto sum = [&] {
    std::vector<float> part(size_t(nn_threads()), 0.f);
    parallel_chunks(Eigen::Index(v.size()), 1000, [&](int t, Eigen::Index b, Eigen::Index e) {
      for (Eigen::Index i = b; i < e; ++i) part[size_t(t)] += v[size_t(i)];
    });
    return std::accumulate(part.begin(), part.end(), 0.f);
  };
  set_num_threads(2);
  const float first = sum();
  for (int call = 0; call < 2000; ++call) {
    // a second busy thread now and then, so that the worker is sometimes late and the caller
    // runs its task
    std::atomic<bool> stop{false};
    std::thread noise;
    if (call % 100 == 0)
      noise = std::thread([&] {
        while (!stop.load()) {
        }
      });
    ASSERT_EQ(sum(), first) << call;
    stop = true;
    if (noise.joinable()) noise.join();
  }
  set_num_threads(1);
}

}  // namespace
}  // namespace lane::nn
