lane_add_test(controller_test SOURCES robot_model_test.cc controller_test.cc
  DEPS lane_controller TIMEOUT 60)
