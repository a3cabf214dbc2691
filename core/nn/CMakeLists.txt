# lane_nn: the Eigen neural-network core (layers, losses, Adam, serialization, augmentation).
# Threads: our own small pool (parallel.h), not OpenMP: Eigen's OpenMP GEMM busy-waits and lost
# 4x with 2 threads on the loaded 2-core machine (docs/NN.md).
lane_add_library(lane_nn
  SOURCES layers.cc conv_kernels.cc conv_kernels_bf16.cc sequential.cc losses.cc optim.cc serialize.cc augment.cc parallel.cc
  DEPS lane_core Eigen3::Eigen Threads::Threads)
if(LANE_BF16_KERNELS)
  set_source_files_properties(conv_kernels_bf16.cc PROPERTIES COMPILE_OPTIONS "-mavx512bf16")
endif()
