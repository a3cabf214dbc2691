# lane_store: SQLite (one connection wrapper) and the tables shared by services: step records,
# stored policies (records are lane.transition_t, lcmtypes/). -> core/ (base).
lane_add_library(lane_store SOURCES sqlite.cc record_db.cc policy_store.cc DEPS lane_core lane_lcmtypes SQLite::SQLite3)
