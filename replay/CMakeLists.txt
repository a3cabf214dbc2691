lane_add_library(lane_replay
  SOURCES seq_tracker.cc sum_tree.cc validate.cc tuple_index.cc sampler.cc options.cc replay_store.cc
          service.cc storage_outage.cc synthetic.cc
  DEPS lane_bus lane_store lane_interop)
lane_add_executable(lane-replay SOURCES main.cc DEPS lane_replay)
lane_add_executable(lane-replay-testactor SOURCES test_actor_main.cc DEPS lane_replay)
lane_add_executable(lane-replay-probe SOURCES probe_main.cc DEPS lane_replay)
lane_add_executable(lane-bench-replay SOURCES bench_main.cc DEPS lane_replay)
