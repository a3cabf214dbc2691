// The machine's peak FP32 multiply-add rate (issue 27: the limit beside the system figure):
// independent FMA chains in registers, no memory traffic, on 1 and on all threads, for each
// vector width this CPU runs (AVX2 8 floats, AVX-512 16 floats). BF16 (vdpbf16ps) is timed only
// when the CPU reports avx512_bf16; otherwise its line says so. JSON lines (CONVENTIONS.md).
#include <immintrin.h>

#include <atomic>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "core/cli.h"
#include "core/clock.h"

namespace {

constexpr int kChains = 12;  // > FMA latency x ports: the loop is throughput-bound

__attribute__((target("avx2,fma"))) float fma_avx2(long iters) {
  __m256 acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm256_set1_ps(float(c) * 1e-3f);
  const __m256 a = _mm256_set1_ps(0.999999f), b = _mm256_set1_ps(1e-7f);
  for (long i = 0; i < iters; ++i)
    for (int c = 0; c < kChains; ++c) acc[c] = _mm256_fmadd_ps(acc[c], a, b);
  __m256 s = acc[0];
  for (int c = 1; c < kChains; ++c) s = _mm256_add_ps(s, acc[c]);
  return _mm256_cvtss_f32(s);
}

__attribute__((target("avx512f"))) float lanes_sum(__m512 v) {
  alignas(64) float f[16];
  _mm512_store_ps(f, v);
  float s = 0;
  for (float x : f) s += x;
  return s;
}

__attribute__((target("avx512f"))) float fma_avx512(long iters) {
  __m512 acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm512_set1_ps(float(c) * 1e-3f);
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  for (long i = 0; i < iters; ++i)
    for (int c = 0; c < kChains; ++c) acc[c] = _mm512_fmadd_ps(acc[c], a, b);
  __m512 s = acc[0];
  for (int c = 1; c < kChains; ++c) s = _mm512_add_ps(s, acc[c]);
  return lanes_sum(s);
}

__attribute__((target("avx512f,avx512bf16"))) float dot_bf16(long iters) {
  __m512 acc[kChains];
  for (int c = 0; c < kChains; ++c) acc[c] = _mm512_setzero_ps();
  const __m512bh a = (__m512bh)_mm512_set1_epi16(0x3f80), b = (__m512bh)_mm512_set1_epi16(0x3380);  // 1, ~6e-8
  for (long i = 0; i < iters; ++i)
    for (int c = 0; c < kChains; ++c) acc[c] = _mm512_dpbf16_ps(acc[c], a, b);
  __m512 s = acc[0];
  for (int c = 1; c < kChains; ++c) s = _mm512_add_ps(s, acc[c]);
  return lanes_sum(s);
}

// GFLOP/s of `kernel` (flops_per_iter per call iteration) on `threads` threads for ~seconds.
double measure(float (*kernel)(long), double flops_per_iter, int threads, double seconds) {
  long iters = 1 << 20;
  for (;;) {  // calibrate on one thread so a run lasts about `seconds`
    const double t0 = lane::mono_s();
    volatile float sink = kernel(iters);
    (void)sink;
    const double dt = lane::mono_s() - t0;
    if (dt > seconds / 4) {
      iters = long(double(iters) * seconds / dt);
      break;
    }
    iters *= 4;
  }
  std::atomic<float> sink{0};
  std::vector<std::thread> ts;
  const double t0 = lane::mono_s();
  for (int t = 0; t < threads; ++t) ts.emplace_back([&] { sink = sink + kernel(iters); });
  for (auto& t : ts) t.join();
  const double dt = lane::mono_s() - t0;
  return flops_per_iter * double(iters) * threads / dt / 1e9;
}

void report(const char* isa, float (*kernel)(long), double flops_per_iter, int threads, double seconds) {
  for (int t : {1, threads}) {
    const double g = measure(kernel, flops_per_iter, t, seconds);
    std::printf("{\"bench\": \"peak\", \"name\": \"fp32_gflops\", \"isa\": \"%s\", \"threads\": %d, \"value\": %.1f, "
                "\"unit\": \"GFLOP/s\"}\n",
                isa, t, g);
    std::fflush(stdout);
    if (threads == 1) break;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Peak FP32 (and BF16 when the CPU has it) multiply-add rate of this machine", "lane-bench-peak"};
  int threads = int(std::thread::hardware_concurrency());
  double seconds = 1.0;
  app.add_option("--threads", threads, "threads for the all-cores figure")->check(CLI::Range(1, 256));
  app.add_option("--seconds", seconds, "time per figure")->check(CLI::Range(0.05, 60.0));
  return lane::run_cli(app, argc, argv, [&] {
    __builtin_cpu_init();
    // Flops per loop iteration: kChains FMAs of (lanes) multiply-adds, 2 flops each.
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
      report("avx2", fma_avx2, kChains * 8 * 2.0, threads, seconds);
    if (__builtin_cpu_supports("avx512f")) report("avx512", fma_avx512, kChains * 16 * 2.0, threads, seconds);
    if (__builtin_cpu_supports("avx512bf16")) {
      // vdpbf16ps: 32 bf16 products summed pairwise into 16 fp32 lanes = 64 flops.
      for (int t : {1, threads}) {
        std::printf("{\"bench\": \"peak\", \"name\": \"bf16_gflops\", \"isa\": \"avx512_bf16\", \"threads\": %d, "
                    "\"value\": %.1f, \"unit\": \"GFLOP/s\"}\n",
                    t, measure(dot_bf16, kChains * 64.0, t, seconds));
        if (threads == 1) break;
      }
    } else {
      std::printf("{\"bench\": \"peak\", \"name\": \"bf16_gflops\", \"value\": null, \"note\": \"this CPU has no "
                  "avx512_bf16\"}\n");
    }
    return 0;
  });
}
