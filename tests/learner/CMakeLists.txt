lane_add_test(lane_learner_test
  SOURCES policy_test.cc agent_test.cc sac_losses_test.cc point_reach_test.cc service_test.cc
  DEPS lane_learner TIMEOUT 240)
lane_add_executable(lane-bench-learner SOURCES bench_learner.cc DEPS lane_learner)
