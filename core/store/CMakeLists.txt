# lane_store: SQLite (one connection wrapper) and the tables shared by services: step records,
# stored policies. -> core/ (base).
lane_add_library(lane_store SOURCES sqlite.cc record_db.cc policy_store.cc DEPS lane_core SQLite::SQLite3)
