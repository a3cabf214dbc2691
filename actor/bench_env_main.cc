// lane-bench-env: physics-only, render-only and combined env steps/s on one core (64x64 default,
// two cameras), one JSON object per figure per line.
#include <chrono>
#include <cstdio>
#include <random>

#include "actor/egl_renderer.h"
#include "actor/env.h"
#include "actor/policies.h"
#include "actor/sim_world.h"
#include "actor/tasks.h"
#include "controller/robot_paths.h"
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
    if (lane::config_check_only(common, cfg, "lane-bench-env")) return 0;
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
    // Render only: the scene of a reset episode from the front and a wrist-like camera.
    const lane::RobotModel model = lane::RobotModel::load_file(
        ec.robot_urdf.empty() ? lane::default_robot_urdf() : ec.robot_urdf);
    lane::SimWorld world(model, 1.0 / ec.physics_hz);
    lane::add_table(world);
    std::mt19937_64 rng(1);
    auto task = lane::make_task(ec.task);
    if (!task) throw lane::ConfigError("unknown task '" + ec.task + "'");
    task->build(world, rng);
    lane::Scene scene;
    world.scene(&scene);
    lane::Renderer renderer(ec.image_size, ec.image_size);
    lane::Camera front, wrist;
    wrist.eye = Eigen::Vector3d(0.5, 0.0, 0.3);
    wrist.target = Eigen::Vector3d(0.5, 0.0, 0.0);
    wrist.up = Eigen::Vector3d::UnitX();
    wrist.fovy_deg = 75;
    std::vector<uint8_t> buf;
    long long r = 0;
    const auto t0 = std::chrono::steady_clock::now();
    while (seconds_since(t0) < seconds) {
      buf.clear();
      world.scene(&scene);
      renderer.render(scene, front, &buf);
      renderer.render(scene, wrist, &buf);
      ++r;
    }
    const double render = r / seconds_since(t0);
    std::printf("{\"bench\": \"env\", \"name\": \"render_steps_per_s\", \"value\": %.1f, "
                "\"unit\": \"1/s\", \"n\": %lld, \"config\": \"%s (scene + 2 renders)\", "
                "\"gl\": \"%s\"}\n", render, r, conf, lane::Renderer::gl_renderer_name().c_str());
    std::printf("{\"bench\": \"env\", \"name\": \"env_steps_per_s\", \"value\": %.1f, "
                "\"unit\": \"1/s\", \"n\": %lld, \"baseline\": 300, \"ratio\": %.2f, "
                "\"config\": \"%s\"}\n", combined, n, combined / 300.0, conf);
    return 0;
  });
}
