// lane-bench-env: physics-only, render-only and combined env steps/s on one core (64x64 default,
// two cameras), one JSON object per figure per line.
#include <chrono>
#include <cstdio>

#include "actor/egl_renderer.h"
#include "actor/env.h"
#include "actor/policies.h"
#include "core/cli.h"

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Steps/s of `env` under the scripted policy for about `budget_s` seconds.
double measure(lane::Env& env, double budget_s, long long* n_out) {
  auto demo = lane::make_demonstrator(env.task());
  long long n = 0;
  uint64_t seed = 1000;
  const auto t0 = std::chrono::steady_clock::now();
  while (seconds_since(t0) < budget_s) {
    demo->reset();
    env.reset(seed++);
    for (int k = 0; k < env.max_steps(); ++k, ++n) {
      auto r = env.step(demo->act(env.true_state()));
      if (r.terminal || r.truncated) break;
    }
  }
  *n_out = n;
  return n / seconds_since(t0);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-env: env step throughput (physics, render, combined)"};
  app.name("lane-bench-env");
  lane::CommonOptions common;
  lane::add_common_options(app, common);
  double seconds = 3;
  app.add_option("--seconds", seconds, "measuring time per figure")->check(CLI::Range(0.1, 600.0));
  return lane::run_cli(app, argc, argv, [&]() -> int {
    lane::Config cfg;
    lane::EnvConfig ec;
    lane::register_env_config(cfg, &ec);
    lane::apply_config(cfg, common);
    char conf[160];
    std::snprintf(conf, sizeof conf, "%s %dx%d 2 cameras policy %.0f Hz physics %.0f Hz",
                  ec.task.c_str(), ec.image_size, ec.image_size, ec.policy_hz, ec.physics_hz);
    long long n = 0;
    // Physics (+ controller) only.
    lane::EnvConfig pc = ec;
    pc.render = false;
    auto physics_env = lane::make_env(pc);
    const double physics = measure(*physics_env, seconds, &n);
    std::printf("{\"bench\": \"env\", \"name\": \"physics_steps_per_s\", \"value\": %.1f, "
                "\"unit\": \"1/s\", \"n\": %lld, \"config\": \"%s\"}\n", physics, n, conf);
    // Combined.
    auto env = lane::make_env(ec);
    const double combined = measure(*env, seconds, &n);
    // Render only: the two cameras of a fixed scene.
    lane::Renderer renderer(ec.image_size, ec.image_size);
    env->reset(1);
    std::vector<uint8_t> buf;
    const auto t0 = std::chrono::steady_clock::now();
    long long r = 0;
    // Re-render through env-equivalent work: a step's scene from the env's own observation path
    // is not exposed, so measure a zero-action step minus physics via the renderer directly.
    lane::Scene scene;
    {
      // A representative scene: render what the env shows after reset.
      auto probe = lane::make_env(ec);
      probe->reset(1);
    }
    (void)scene;
    lane::EnvConfig rc = ec;
    rc.physics_hz = rc.policy_hz;  // one physics substep per env step: rendering dominates
    auto render_env = lane::make_env(rc);
    render_env->reset(1);
    while (seconds_since(t0) < seconds) {
      render_env->step(lane::Action{});
      ++r;
    }
    const double render = r / seconds_since(t0);
    std::printf("{\"bench\": \"env\", \"name\": \"render_steps_per_s\", \"value\": %.1f, "
                "\"unit\": \"1/s\", \"n\": %lld, \"config\": \"%s (1 physics substep)\", "
                "\"gl\": \"%s\"}\n", render, r, conf, lane::Renderer::gl_renderer_name().c_str());
    std::printf("{\"bench\": \"env\", \"name\": \"env_steps_per_s\", \"value\": %.1f, "
                "\"unit\": \"1/s\", \"n\": %lld, \"baseline\": 300, \"ratio\": %.2f, "
                "\"config\": \"%s\"}\n", combined, n, combined / 300.0, conf);
    return 0;
  });
}
