lane_add_test(run_monitor_test SOURCES run_monitor_test.cc DEPS lane_monitor TIMEOUT 60)
lane_add_test(tools_tcpq_hub_test SOURCES tcpq_hub_test.cc DEPS lane_tcpq_hub TIMEOUT 60)
lane_add_netns_test(tools_tcpq_hub COMMAND ${CMAKE_BINARY_DIR}/bin/tools_tcpq_hub_test TIMEOUT 60)
lane_add_test(eval_rounds_test SOURCES eval_rounds_test.cc DEPS lane_monitor TIMEOUT 60)
