lane_add_test(replay_unit_test SOURCES formulas_test.cc store_test.cc window_test.cc wire_test.cc shm_test.cc
              DEPS lane_replay TIMEOUT 120)
# Multi-process over real LCM in a private namespace (scripts/netns), with real packet loss.
lane_add_netns_test(replay_lossy_multiprocess COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lossy_multiprocess.sh TIMEOUT 180)
lane_add_netns_test(replay_kill9_recovery COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/kill9_recovery.sh TIMEOUT 180)
lane_add_netns_test(replay_storage_outage COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/storage_outage.sh TIMEOUT 300)
# /dev/shm full (a tiny full tmpfs in a private mount namespace): the batches take the bus.
add_test(NAME replay_shm_full COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/shm_full.sh)
set_tests_properties(replay_shm_full PROPERTIES TIMEOUT 60 LABELS integration ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
