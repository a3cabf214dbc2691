# Whole-system checks over the built binaries.
add_test(NAME system_cli_errors COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_errors.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_cli_errors PROPERTIES TIMEOUT 120 LABELS integration
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
