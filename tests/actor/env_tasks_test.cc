// The tasks as robosuite builds them: the door's latch holds the door shut when it is pulled
// without turning the handle and releases once the handle is turned; the success rules on
// hand-placed states; a seed fully determines every task's episode.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>

#include "actor/env.h"
#include "actor/env_config.h"
#include "actor/tasks.h"
#include "controller/demonstrator.h"

namespace lane {
namespace {

EnvConfig state_cfg(const std::string& task, double policy_hz = 10) {
  EnvConfig c;
  c.task = task;
  c.render = false;
  c.policy_hz = policy_hz;
  return c;
}

TEST(Door, LatchHoldsUntilTheHandleIsTurned) {
  auto env = make_env(state_cfg("door"));
  auto demo = make_demonstrator("door", {}, "grasp_roll");  // it grasps the lever: a hard pull
  env->reset(5);
  demo->reset();
  const TaskState& s = env->true_state();
  // The demonstrator grasps the lever (the fingers close on its 4 cm height).
  int closed = 0, k = 0;
  for (; k < 60 && closed < 3; ++k) {
    env->step(demo->act(s));
    closed = s.gripper_width < 0.045 ? closed + 1 : 0;
  }
  ASSERT_EQ(closed, 3) << "the lever was not grasped";
  ASSERT_LT(std::abs(s.handle), 0.3);
  // Pull hard along the panel normal for 2 s without turning the handle: the latch holds.
  double max_joint = 0, max_handle = 0;
  const Eigen::Vector3d start = s.tool.translation();
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector3d n = s.goal_normal;
    env->step({static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z()), 0,
               0, 0, 1});
    max_joint = std::max(max_joint, s.joint);
    max_handle = std::max(max_handle, std::abs(s.handle));
    EXPECT_TRUE(s.latched);
  }
  EXPECT_LT(max_handle, 1.16) << "the pull turned the handle: the test shows nothing";
  EXPECT_LT(max_joint, 0.035) << "the door opened past the latch's play (0.025 rad)";
  EXPECT_GT((s.tool.translation() - start).norm(), 0.002) << "the hand did not pull";
  // The demonstrator goes on: it turns the handle past the release (1.16 rad) and pulls again.
  bool released = false, opened = false;
  for (int i = 0; i < 60 && !opened; ++i) {
    const StepResult r = env->step(demo->act(s));
    if (!s.latched && !released) {
      released = true;
      EXPECT_GE(std::abs(s.handle), 1.16) << "released before the handle was turned";
    }
    if (!released) {
      EXPECT_LT(s.joint, 0.035);
    }
    opened = r.success;
  }
  EXPECT_TRUE(released);
  EXPECT_TRUE(opened) << "the door did not open once the handle was turned";
  EXPECT_GT(s.joint, 0.3);
}

// The authors' door demos: the hand only translates (its orientation held within 0.35 rad of the
// start's, pointing down) with the gripper open (never closing on the lever), presses the lever
// past the release and pulls the door open.
TEST(Door, OpenedByPressAndPullAloneWithoutAGrasp) {
  auto env = make_env(state_cfg("door"));
  auto demo = make_demonstrator("door");
  int opened = 0;
  for (uint64_t seed : {5, 6, 7}) {
    env->reset(seed);
    demo->reset();
    const TaskState& s = env->true_state();
    const Eigen::Quaterniond start(s.tool.linear());
    double min_width = 1, max_handle = 0, max_turn = 0;
    bool released_pressed = false;
    for (int k = 0; k < env->max_steps(); ++k) {
      const Action a = demo->act(s);
      EXPECT_EQ(a[6], -1.f) << "the gripper is commanded open throughout";
      const bool was_latched = s.latched;
      const StepResult r = env->step(a);
      min_width = std::min(min_width, s.gripper_width);
      max_handle = std::max(max_handle, s.handle);
      max_turn = std::max(max_turn, start.angularDistance(Eigen::Quaterniond(s.tool.linear())));
      if (was_latched && !s.latched) released_pressed = s.handle >= 1.16;
      if (r.success) {
        ++opened;
        break;
      }
    }
    EXPECT_GT(min_width, 0.075) << "seed " << seed << ": the fingers closed on something";
    EXPECT_LT(max_turn, 0.35) << "seed " << seed << ": the hand turned";
    EXPECT_GE(max_handle, 1.16) << "seed " << seed << ": the lever was not pressed down";
    EXPECT_TRUE(released_pressed) << "seed " << seed << ": the latch released without the lever pressed";
  }
  EXPECT_EQ(opened, 3);
}

// lift: robosuite's rule, the cube's centre above 4 cm (a 4 cm cube resting has its centre at
// 2 cm: about 2 cm of lift); lift20: raised 4 cm from where it rested (built with its cube).
TEST(TaskSuccess, LiftByRobosuitesHeightRuleAndLift20ByFourCentimetres) {
  auto lift = make_task("lift");
  TaskState s;
  s.bodies.resize(1);
  s.bodies[0].pos = {0.56, 0, 0.041};
  EXPECT_TRUE(lift->success(s));
  s.bodies[0].pos.z() = 0.039;
  EXPECT_FALSE(lift->success(s));
  EXPECT_EQ(lift->home(), Eigen::Vector3d(0.46, 0, 0.21));
  auto env = make_env(state_cfg("lift20", 20));
  env->reset(3);
  const double z0 = env->true_state().bodies.at(0).pos.z();  // resting: half the cube's side
  EXPECT_NEAR(z0, 0.021, 0.0015);
  auto lift20 = make_task("lift20");
  EXPECT_EQ(std::string(lift20->name()), "lift20");
  s.bodies[0].pos.z() = 0.041;  // robosuite's rule would count it; lift20 needs z0 + 0.04 (z0 = 0.02 unbuilt)
  EXPECT_FALSE(lift20->success(s));
  s.bodies[0].pos.z() = 0.061;
  EXPECT_TRUE(lift20->success(s));
}

// Where the cube starts: robosuite's table centre for lift (0.56 m ahead, +-3 cm), 0.50 m for lift20.
TEST(TaskReset, LiftCubeAtRobosuitesTableCentre) {
  for (const auto& [task, x] : {std::pair<std::string, double>{"lift", 0.56}, {"lift20", 0.50}}) {
    auto env = make_env(state_cfg(task));
    for (uint64_t seed = 0; seed < 20; ++seed) {
      env->reset(seed);
      const Eigen::Vector3d p = env->true_state().bodies.at(0).pos;
      EXPECT_NEAR(p.x(), x, 0.0301) << task;
      EXPECT_NEAR(p.y(), 0, 0.0301) << task;
    }
  }
}

TEST(TaskSuccess, DoorByHingeAngleAsRobosuite) {
  auto door = make_task("door");
  TaskState s;
  s.joint = 0.31;
  EXPECT_TRUE(door->success(s));
  s.joint = 0.29;
  EXPECT_FALSE(door->success(s));
}

TEST(TaskSuccess, StackLiftedTouchingAndNotHeld) {
  auto stack = make_task("stack");
  TaskState s;
  BodyState a, b;
  a.pos = {0.56, 0.0, 0.07};  // 4 cm cube resting on the 5 cm cube
  b.pos = {0.56, 0.0, 0.025};
  a.size = Eigen::Vector3d::Constant(0.04);
  b.size = Eigen::Vector3d::Constant(0.05);
  s.bodies = {a, b};
  s.touching = true;
  s.fingers_on_body = 0;
  EXPECT_TRUE(stack->success(s));
  s.fingers_on_body = 1;  // one finger brushing the cube is not a grasp
  EXPECT_TRUE(stack->success(s));
  s.fingers_on_body = 2;  // still held
  EXPECT_FALSE(stack->success(s));
  s.fingers_on_body = 0;
  s.touching = false;  // hovering above B
  EXPECT_FALSE(stack->success(s));
  s.touching = true;
  s.bodies[0].pos.z() = 0.02;  // on the table beside B, touching it
  EXPECT_FALSE(stack->success(s));
}

TEST(TaskSuccess, CanInItsCompartmentAndLetGo) {
  auto pp = make_task("pickplace");
  TaskState s;
  BodyState can;
  can.pos = {0.65, 0.45, 0.07};  // target compartment: x in (0.6, 0.795), y in (0.38, 0.625)
  s.bodies = {can};
  s.tool.translation() = Eigen::Vector3d(0.65, 0.45, 0.2);
  EXPECT_TRUE(pp->success(s));
  s.tool.translation() = Eigen::Vector3d(0.65, 0.45, 0.10);  // 3 cm from its centre: held
  EXPECT_FALSE(pp->success(s));
  s.tool.translation() = Eigen::Vector3d(0.65, 0.45, 0.2);
  s.bodies[0].pos = {0.55, 0.45, 0.07};  // the compartment nearer the robot
  EXPECT_FALSE(pp->success(s));
  s.bodies[0].pos = {0.65, 0.30, 0.07};  // the -y compartments
  EXPECT_FALSE(pp->success(s));
  s.bodies[0].pos = {0.65, 0.45, 0.12};  // above the walls (carried over the bin)
  EXPECT_FALSE(pp->success(s));
  s.bodies[0].pos = {0.79, 0.62, 0.05};  // far corner, lying down
  EXPECT_TRUE(pp->success(s));
}

// The demonstrator drops the can across its compartment, not at one corner: the drop points of
// 20 seeds span more than 6 cm either way, inside the compartment and the tilted hand's reach.
TEST(Can, DemonstratorDropsAcrossTheCompartment) {
  auto env = make_env(state_cfg("pickplace"));
  auto demo = make_demonstrator("pickplace");
  Eigen::Vector2d lo(1, 1), hi(-1, -1);
  int ok = 0;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    env->reset(seed);
    demo->reset();
    const TaskState& s = env->true_state();
    EXPECT_GT(s.goal.x(), 0.6 + 0.045);
    EXPECT_LT(s.goal.x(), 0.795 - 0.045);
    EXPECT_GT(s.goal.y(), 0.38 + 0.045);
    EXPECT_LT(s.goal.y(), 0.625 - 0.045);
    EXPECT_LE(s.goal.head<2>().norm(), 0.88);
    for (int k = 0; k < env->max_steps(); ++k)
      if (env->step(demo->act(s)).success) {
        ++ok;
        lo = lo.cwiseMin(s.bodies.at(0).pos.head<2>());
        hi = hi.cwiseMax(s.bodies.at(0).pos.head<2>());
        break;
      }
  }
  EXPECT_GE(ok, 19);
  EXPECT_GT(hi.x() - lo.x(), 0.06);
  EXPECT_GT(hi.y() - lo.y(), 0.06);
}

class SeededReset : public ::testing::TestWithParam<std::string> {};

// The same seed and actions give bit-identical states; another seed another scene.
TEST_P(SeededReset, SameSeedSameEpisode) {
  auto run = [&](uint64_t seed) {
    auto env = make_env(state_cfg(GetParam()));
    env->reset(seed);
    std::vector<double> trace;
    for (int k = 0; k < 8; ++k) {
      const float a = 0.3f * static_cast<float>(std::sin(k));
      env->step({a, -a, 0.5f * a, 0, 0, 0.2f * a, k < 4 ? -1.f : 1.f});
      const TaskState& s = env->true_state();
      for (int i = 0; i < 3; ++i) trace.push_back(s.tool.translation()[i]);
      for (const BodyState& b : s.bodies)
        for (int i = 0; i < 3; ++i) trace.push_back(b.pos[i]);
      trace.push_back(s.joint);
      trace.push_back(s.handle);
      for (int i = 0; i < 3; ++i) trace.push_back(s.goal[i]);
    }
    return trace;
  };
  const std::vector<double> a = run(11), b = run(11), c = run(12);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

INSTANTIATE_TEST_SUITE_P(AllTasks, SeededReset, ::testing::ValuesIn(task_names()),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace lane
