lane_add_test(run_monitor_test SOURCES run_monitor_test.cc DEPS lane_monitor TIMEOUT 60)
