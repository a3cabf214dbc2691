lane_add_test(replay_unit_test SOURCES formulas_test.cc store_test.cc window_test.cc wire_test.cc shm_test.cc
              DEPS lane_replay TIMEOUT 120)
# Multi-process over real LCM in a private namespace (scripts/netns), with real packet loss.
lane_add_netns_test(replay_lossy_multiprocess COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lossy_multiprocess.sh TIMEOUT 180)
lane_add_netns_test(replay_kill9_recovery COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/kill9_recovery.sh TIMEOUT 180)
lane_add_netns_test(replay_storage_outage COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/storage_outage.sh TIMEOUT 300)
