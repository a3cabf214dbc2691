# Whole-system checks over the built binaries.
add_test(NAME system_cli_errors COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_errors.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_cli_errors PROPERTIES TIMEOUT 120 LABELS integration
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
add_test(NAME system_embedder_maze_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/embedder_maze_cli.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_embedder_maze_cli PROPERTIES TIMEOUT 300 LABELS integration
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
add_test(NAME system_configs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/configs.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_configs PROPERTIES TIMEOUT 120 LABELS integration
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")

# The whole system headless in a private namespace (scripts/smoke): over udpm with the embedder on
# a second host and 5% of the UDP datagrams dropped at each host (issue 24), every batch over the
# bus (the others take theirs through shared memory, docs/REPLAY.md), over tcpq without
# loss, its demo given as robomimic HDF5 (lane train --demos-from); and recovery from kill -9 of each service
# and of the monitor.
add_test(NAME system_smoke_udpm COMMAND ${PROJECT_SOURCE_DIR}/scripts/smoke --transport udpm --loss 5 --steps 1500
           --set learner.batch_shm=false WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
add_test(NAME system_smoke_tcpq COMMAND ${PROJECT_SOURCE_DIR}/scripts/smoke --transport tcpq --steps 3000 --demos-via-hdf5
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
foreach(t udpm tcpq)
  set_tests_properties(system_smoke_${t} PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
    ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
endforeach()
foreach(role replay learner embedder actor monitor)
  add_test(NAME system_kill9_${role} COMMAND ${PROJECT_SOURCE_DIR}/scripts/smoke --kill ${role} --steps 1500
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(system_kill9_${role} PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
    ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
endforeach()
# MoDem end to end (issue 25): the modem variant's TD-MPC learner through BC, seeding, the phase-2
# block (issue 52: every episode after seeding plans with the block's model) and interactive
# learning, planning actors, LNTM models on the bus, and a kill -9 of the learner mid-run resumed;
# networks, planner and phase lengths shrunk to smoke size (the variant's phases and keys as is).
add_test(NAME system_smoke_modem_kill9_learner
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/smoke --variant modem --kill learner --steps 1500
           --set learner.batch_size=16 --set tdmpc.latent_dim=16 --set tdmpc.enc_dim=32 --set tdmpc.mlp_dim=32
           --set tdmpc.horizon=3 --set learner.bc_steps=100 --set actor.seed_steps=300 --set learner.seed_updates=200
           --set planner.samples=32 --set planner.elites=4 --set planner.iterations=2 --set planner.horizon=3
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_smoke_modem_kill9_learner PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# E2C end to end (issue 25): the embedder publishes its model and goal latent, the actors plan with
# it, no policy is learned; a kill -9 of the embedder mid-run resumes its model and re-sends it.
add_test(NAME system_smoke_e2c_kill9_embedder
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/smoke --variant e2c --kill embedder --steps 1500
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_smoke_e2c_kill9_embedder PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
add_test(NAME system_run_summary COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_run_summary.py)
set_tests_properties(system_run_summary PROPERTIES TIMEOUT 60 LABELS integration)
add_test(NAME system_run_diagnostics COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_run_diagnostics.py)
set_tests_properties(system_run_diagnostics PROPERTIES TIMEOUT 60 LABELS integration)
add_test(NAME system_setup_outside_netns COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/setup_outside_netns.sh)
set_tests_properties(system_setup_outside_netns PROPERTIES TIMEOUT 300 LABELS integration RUN_SERIAL TRUE)
# bench-learning stops when its run is stopped by a signal (not on to the next variant), and resumes.
add_test(NAME system_bench_stop COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bench_stop.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_bench_stop PROPERTIES TIMEOUT 300 LABELS integration RUN_SERIAL TRUE
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# A run killed with SIGKILL (orchestrator and children) and resumed, with a hung learner
# restarted by heartbeat supervision (issue 23).
add_test(NAME system_resume_run COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_run.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_resume_run PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# Broken, forged and replayed copies of real messages on every channel of both buses during an
# authenticated run (issue 24).
add_test(NAME system_fuzz_bus COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_bus.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_fuzz_bus PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# Three namespaces on a bridge for three hosts, one cut off for 20 s mid-run (issue 24).
add_test(NAME system_lan COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lan.sh WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_lan PROPERTIES TIMEOUT 600 LABELS "integration;smoke" RUN_SERIAL TRUE
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# robomimic HDF5 out and in (lane-data) over real files, read back with h5py (issue 26).
add_test(NAME system_robomimic_hdf5 COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/robomimic_hdf5.py
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(system_robomimic_hdf5 PROPERTIES TIMEOUT 120 LABELS integration
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# The run directory lane train makes and resumes, the config fingerprint and the current results
# table (scripts/rundir.py, scripts/results.py --current / --check; issue 49).
add_test(NAME system_rundir COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_rundir.py)
set_tests_properties(system_rundir PROPERTIES TIMEOUT 120 LABELS integration
  ENVIRONMENT "LANE_BIN=${CMAKE_BINARY_DIR}/bin")
# docs/RESULTS.md's first screen is what docs/results/*_runs.jsonl and today's configs give, and its
# summary cites no configuration that is not today's.
add_test(NAME results_check COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/results.py --check
         --bin ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(results_check PROPERTIES TIMEOUT 120 LABELS integration)
