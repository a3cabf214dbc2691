// EGL cameras: images have the configured size, are not blank, show the object (front) and
// the fingers (wrist), and are identical for the same seed (different for another seed).
#include <gtest/gtest.h>

#include "actor/env.h"
#include "controller/demonstrator.h"

namespace lane {
namespace {

struct Frames {
  std::vector<std::vector<uint8_t>> images;
  std::vector<Eigen::Vector3d> tools;
};

Frames run(const std::string& task, uint64_t seed, int steps, int size = 64) {
  EnvConfig c;
  c.task = task;
  c.image_size = size;
  auto env = make_env(c);
  auto demo = make_demonstrator(task);
  Frames f;
  f.images.push_back(env->reset(seed).images);
  for (int k = 0; k < steps; ++k) {
    f.images.push_back(env->step(demo->act(env->true_state())).obs.images);
    f.tools.push_back(env->true_state().tool.translation());
  }
  return f;
}

double variance(const uint8_t* p, size_t n) {
  double s = 0, s2 = 0;
  for (size_t i = 0; i < n; ++i) { s += p[i]; s2 += double(p[i]) * p[i]; }
  return s2 / n - (s / n) * (s / n);
}

// Pixels matching a colour predicate in camera `cam` of an observation.
template <class Pred>
int count(const Observation& o, int cam, Pred pred) {
  const size_t n = size_t(o.height) * o.width;
  const uint8_t* p = o.images.data() + cam * n * 3;
  int c = 0;
  for (size_t i = 0; i < n; ++i, p += 3) c += pred(p[0], p[1], p[2]);
  return c;
}

TEST(Camera, ImagesSizedAndNotBlank) {
  EnvConfig c;
  c.task = "lift";
  c.image_size = 64;
  auto env = make_env(c);
  const Observation o = env->reset(0);
  ASSERT_EQ(o.n_cameras, 2);
  ASSERT_EQ(o.height, 64);
  ASSERT_EQ(o.images.size(), 2u * 64 * 64 * 3);
  for (int cam = 0; cam < 2; ++cam)
    EXPECT_GT(variance(o.images.data() + cam * 64 * 64 * 3, 64 * 64 * 3), 100.0) << "camera " << cam;
}

TEST(Camera, ObjectVisibleInFrontAndFingersInWrist) {
  EnvConfig c;
  c.task = "lift";
  auto env = make_env(c);
  const Observation o = env->reset(0);
  auto red = [](int r, int g, int b) { return r > 140 && g < 70 && b < 70; };
  auto blue = [](int r, int g, int b) { return b > 120 && r < 60 && g < 120; };
  EXPECT_GE(count(o, 0, red), 8);   // the cube in the front view
  EXPECT_GE(count(o, 1, red), 40);  // and below the gripper in the wrist view
  EXPECT_GE(count(o, 1, blue), 40); // the fingers in the wrist view
  EXPECT_GE(count(o, 0, blue), 2);  // and in the front view
  // The pick-and-place can (yellow) is visible too.
  c.task = "pickplace";
  auto env2 = make_env(c);
  const Observation o2 = env2->reset(0);
  EXPECT_GE(count(o2, 0, [](int r, int g, int b) { return r > 150 && g > 120 && b < 60; }), 8);
}

TEST(Camera, SameSeedSameFramesAndStates) {
  const Frames a = run("lift", 42, 12), b = run("lift", 42, 12), d = run("lift", 43, 12);
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) EXPECT_EQ(a.images[i], b.images[i]) << "frame " << i;
  for (size_t i = 0; i < a.tools.size(); ++i) EXPECT_EQ(a.tools[i], b.tools[i]);
  EXPECT_NE(a.images[0], d.images[0]);  // the cube is elsewhere
}

TEST(Camera, Size128Works) {
  const Frames f = run("reach", 0, 1, 128);
  EXPECT_EQ(f.images[0].size(), 2u * 128 * 128 * 3);
}

}  // namespace
}  // namespace lane
