lane_add_test(lane_nn_test
  SOURCES test_layers.cc test_losses.cc test_optim.cc test_serialize.cc test_augment.cc test_parallel.cc test_fused.cc
  DEPS lane_nn TIMEOUT 120)
lane_add_executable(lane-bench-nn SOURCES bench_nn.cc DEPS lane_nn lane_bus lane_store lane_interop)
lane_add_executable(lane-bench-peak SOURCES bench_peak.cc DEPS lane_nn)
