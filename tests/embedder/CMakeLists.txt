lane_add_test(lane_embedder_test
  SOURCES test_kl.cc test_model.cc test_features.cc test_relabel.cc test_service.cc test_collapse_guard.cc test_tools.cc
          test_e2c.cc test_feature_cache.cc test_serve_point.cc
  DEPS lane_embedder lane_replay TIMEOUT 240)
# The point-maze acceptance checks train models for minutes on one core each: their own ctest
# entries (the binary's tests split by filter), so they run beside each other and the rest of the
# suite. 578 s for both in one entry on a clean-clone CI run of 2026-12-17.
lane_add_test(lane_point_maze_test SOURCES test_point_maze.cc DEPS lane_embedder TIMEOUT 1500)
set_tests_properties(lane_point_maze_test PROPERTIES ENVIRONMENT "GTEST_FILTER=-PointMaze.MlpDecoderOnTheCorridorBeatsPixels")
add_test(NAME lane_point_maze_mlp_test COMMAND lane_point_maze_test --gtest_filter=PointMaze.MlpDecoderOnTheCorridorBeatsPixels
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(lane_point_maze_mlp_test PROPERTIES TIMEOUT 1500 LABELS unit)
lane_add_executable(lane-bench-embedder SOURCES bench_embedder.cc DEPS lane_embedder)
