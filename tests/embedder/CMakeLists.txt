lane_add_test(lane_embedder_test
  SOURCES test_kl.cc test_model.cc test_features.cc test_relabel.cc test_point_maze.cc
  DEPS lane_embedder TIMEOUT 240)
