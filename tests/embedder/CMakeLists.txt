lane_add_test(lane_embedder_test
  SOURCES test_kl.cc test_model.cc test_features.cc test_relabel.cc test_service.cc test_collapse_guard.cc test_tools.cc
          test_e2c.cc
  DEPS lane_embedder lane_replay TIMEOUT 240)
# The point-maze acceptance check trains two models (~3 min on one core): its own ctest entry, so
# it runs beside the rest of the suite.
# 940 s single-threaded on the 2-core Xeon of 2026-12-16 (faster on the EPYC it was written on).
lane_add_test(lane_point_maze_test SOURCES test_point_maze.cc DEPS lane_embedder TIMEOUT 1500)
lane_add_executable(lane-bench-embedder SOURCES bench_embedder.cc DEPS lane_embedder)
