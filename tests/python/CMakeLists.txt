# lane_py from Python: environments, scripted demonstrator, record reader (python/lane_py.cc).
if(NOT TARGET lane_py OR NOT TARGET lane-env)
  return()
endif()
add_test(NAME lane_py_test COMMAND ${LANE_PYTHON_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/test_lane_py.py
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(lane_py_test PROPERTIES TIMEOUT 120 LABELS "unit"
  ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/lib;LANE_BIN=${CMAKE_BINARY_DIR}/bin")
