# lane_embedder: LaNE's representation and reward shaping (docs/EMBEDDER.md).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs dnn)
lane_add_library(lane_embedder
  SOURCES gaussian_kl.cc decoder.cc model.cc features.cc feature_cache.cc relabel.cc trainer.cc embedder.cc
          embedder_config.cc checkpoint.cc point_maze.cc maze_check.cc service.cc tools.cc fit.cc e2c.cc
  DEPS lane_nn lane_bus lane_store lane_interop lane_policy lane_lcmtypes ${OpenCV_LIBS})
target_include_directories(lane_embedder PUBLIC ${OpenCV_INCLUDE_DIRS})
lane_add_executable(lane-embedder SOURCES main.cc DEPS lane_embedder)
