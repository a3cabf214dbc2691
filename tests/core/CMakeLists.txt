lane_add_test(core_config_test SOURCES config_test.cc DEPS lane_core)
lane_add_test(core_chunking_test SOURCES chunking_test.cc DEPS lane_bus)
lane_add_test(core_mac_test SOURCES mac_test.cc DEPS lane_bus)
lane_add_test(core_node_test SOURCES node_test.cc DEPS lane_bus)
lane_add_test(core_lcmtypes_test SOURCES lcmtypes_test.cc DEPS lane_bus)
lane_add_test(core_record_db_test SOURCES record_db_test.cc DEPS lane_store)
lane_add_test(core_tb_events_test SOURCES tb_events_test.cc DEPS lane_interop)
lane_add_test(core_mp4_faststart_test SOURCES mp4_faststart_test.cc DEPS lane_interop)
lane_add_test(core_shm_slots_test SOURCES shm_slots_test.cc DEPS lane_bus)

lane_add_executable(lane-lcm-probe SOURCES lcm_probe_main.cc DEPS lane_bus)
lane_add_executable(lane-lcm-samples SOURCES lcm_samples_main.cc DEPS lane_bus)

lane_add_netns_test(core_lcm_bulk_bus COMMAND ${CMAKE_BINARY_DIR}/bin/core_node_test --gtest_filter=LcmBus.* TIMEOUT 60)
lane_add_netns_test(core_two_process_lcm COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/two_process_lcm.sh TIMEOUT 120)
lane_add_netns_test(core_two_process_lcm_lossy COMMAND env LOSS=0.05 ${CMAKE_CURRENT_SOURCE_DIR}/two_process_lcm.sh TIMEOUT 120)
add_test(NAME core_types_jar COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/jar_check.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(core_types_jar PROPERTIES TIMEOUT 120 LABELS integration
  ENVIRONMENT "LANE_BUILD=${CMAKE_BINARY_DIR};LANE_BIN=${CMAKE_BINARY_DIR}/bin")
lane_add_netns_test(core_spy_starts COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/spy_check.sh TIMEOUT 120)
lane_add_executable(lane-bus-fuzz SOURCES bus_fuzz_main.cc DEPS lane_bus)
lane_add_executable(lane-frame-fuzz SOURCES frame_fuzz_main.cc DEPS lane_bus)
# The LCM patch's own test (third_party/lcm), compiled from the patched tree: raw hostile
# datagrams against the udpm provider.
add_executable(lcm_udpm_framing_test ${LCM_SOURCE_DIR}/test/c/udpm_framing_test.cpp)
target_link_libraries(lcm_udpm_framing_test PRIVATE lcm::lcm GTest::gtest GTest::gtest_main)
lane_add_netns_test(lcm_udpm_framing COMMAND ${CMAKE_BINARY_DIR}/bin/lcm_udpm_framing_test TIMEOUT 60)
lane_add_executable(lane-bench-bus-auth SOURCES bench_bus_auth.cc DEPS lane_bus)
