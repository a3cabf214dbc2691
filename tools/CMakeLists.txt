lane_add_library(lane_monitor SOURCES run_monitor.cc DEPS lane_core)
lane_add_executable(lane-monitor SOURCES monitor_main.cc DEPS lane_monitor)
