lane_add_library(lane_core
  SOURCES transport.cc signals.cc chunking.cc mac.cc config.cc cli.cc log.cc sqlite.cc heartbeat.cc record_db.cc batch_codec.cc batch_client.cc outbox.cc control.cc
  DEPS lane_lcmtypes lcm::lcm Eigen3::Eigen yaml-cpp spdlog::spdlog SQLite::SQLite3 PkgConfig::SODIUM Threads::Threads)
add_subdirectory(nn)
