lane_add_test(lane_embedder_test
  SOURCES test_kl.cc test_model.cc test_features.cc test_relabel.cc test_point_maze.cc test_service.cc test_collapse_guard.cc test_tools.cc
  DEPS lane_embedder TIMEOUT 240)
lane_add_executable(lane-bench-embedder SOURCES bench_embedder.cc DEPS lane_embedder)
