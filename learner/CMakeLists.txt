# lane_learner_sac: the transport-free SAC agent (tests drive it in-process).
lane_add_library(lane_learner_sac
  SOURCES adam.cc sac_config.cc train_batch.cc sac_losses.cc sac_agent.cc
  DEPS lane_policy lane_nn lane_bus lane_store lane_interop)
# lane_learner_tdmpc: the transport-free TD-MPC / MoDem learner (issue 25).
lane_add_library(lane_learner_tdmpc SOURCES tdmpc_config.cc tdmpc_losses.cc tdmpc_agent.cc tdmpc_batch.cc
  DEPS lane_policy lane_learner_sac)
# lane_learner: the service (batches, UTD gate, MoDem phases, policy publishing, checkpoints,
# metrics) over either trainer.
lane_add_library(lane_learner SOURCES run_db.cc trainer.cc sac_trainer.cc tdmpc_trainer.cc service.cc
  DEPS lane_learner_tdmpc)
lane_add_executable(lane-learner SOURCES main.cc DEPS lane_learner)
