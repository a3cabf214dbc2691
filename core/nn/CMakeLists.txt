# lane_nn: the Eigen neural-network core (layers, losses, Adam, serialization, augmentation).
# OpenMP parallelizes Eigen's GEMM and our own loops; linked PUBLIC so every translation unit that
# instantiates Eigen products is built with the same -fopenmp (avoids ODR-mixed GEMM kernels).
find_package(OpenMP REQUIRED COMPONENTS CXX)
lane_add_library(lane_nn
  SOURCES layers.cc sequential.cc losses.cc optim.cc serialize.cc augment.cc
  DEPS Eigen3::Eigen OpenMP::OpenMP_CXX)
