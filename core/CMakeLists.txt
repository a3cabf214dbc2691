lane_add_library(lane_core
  SOURCES transport.cc signals.cc chunking.cc mac.cc envelope.cc node.cc bus_security.cc config.cc cli.cc log.cc sqlite.cc heartbeat.cc record_db.cc batch_codec.cc batch_client.cc shm_slots.cc outbox.cc control.cc policy_store.cc tb_events.cc
  DEPS lane_lcmtypes lcm::lcm Eigen3::Eigen yaml-cpp spdlog::spdlog SQLite::SQLite3 PkgConfig::SODIUM Threads::Threads)
add_subdirectory(nn)
# lane_policy: the actor's policy from LANE_POLICY bytes (core/policy.h) and its chunked, signed
# transfer (core/policy_transfer.h); linked by the learner and the actor. (The policies table,
# core/policy_store.h, is plain SQLite: in lane_core.) And its ONNX export (core/policy_onnx.h):
# hand-written protobuf, so no ONNX or OpenCV dependency here (tests verify it with OpenCV DNN).
lane_add_library(lane_policy SOURCES policy.cc policy_transfer.cc policy_onnx.cc DEPS lane_nn lane_core)
# lane_tdmpc: TD-MPC's latent world model (core/tdmpc_model.h) and the MPPI planner over it
# (core/mppi.h), the model's LNTM bytes, and TdmpcPolicy (core/tdmpc_policy.h), what a planning
# actor runs; linked by the learner (training) and the actor (planning).
lane_add_library(lane_tdmpc SOURCES mppi.cc tdmpc_model.cc tdmpc_policy.cc DEPS lane_nn lane_policy)
