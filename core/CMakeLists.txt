# core/: the code every part of the system shares, one room per role, one library per room.
# Dependency direction (checked below at configure time: an include that runs the other way, or
# sideways between bus and store, stops the build):
#   core/ (base: config, cli, log, clock, signals)   <- every room
#   core/nn/       the Eigen networks                 -> base
#   core/bus/      bytes on LCM and shared memory     -> base
#   core/store/    SQLite and its tables              -> base
#   core/policy/   what a run ships to actors         -> nn, base
#   core/interop/  formats for other tools            -> policy, nn, base
lane_add_library(lane_core SOURCES config.cc cli.cc log.cc signals.cc
  DEPS yaml-cpp spdlog::spdlog Threads::Threads)
foreach(room nn bus store policy interop)
  add_subdirectory(${room})
endforeach()

# The layering rule, checked on every build (core/layering.cmake): the build fails on an include
# against the direction above.
add_custom_target(lane_layering ALL
  COMMAND ${CMAKE_COMMAND} -DCORE=${CMAKE_CURRENT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/layering.cmake
  COMMENT "core/ layering")
