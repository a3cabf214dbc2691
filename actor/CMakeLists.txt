# lane_env: task environments (Bullet Featherstone physics, the six tasks), EGL cameras,
# simple policies and demo recording; the lane-env tool and the lane-bench-env benchmark.
# The lane-actor service (added later) links lane_env.
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
pkg_check_modules(OPENGL REQUIRED IMPORTED_TARGET opengl)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)

lane_add_library(lane_env
  SOURCES env_config.cc sim_world.cc tasks.cc bullet_env.cc egl_renderer.cc policies.cc
          demo_recorder.cc step_response.cc
  DEPS lane_controller lane_store PkgConfig::BULLET PkgConfig::EGL PkgConfig::OPENGL)

lane_add_executable(lane-env SOURCES lane_env_main.cc DEPS lane_actor)

lane_add_executable(lane-bench-env SOURCES bench_env_main.cc DEPS lane_env)

# lane-actor: the actor service (env + cameras + policy inference + outbox over LCM).
# (frame_writer: the evaluation videos; lane-env's --frames / --video.)
lane_add_library(lane_actor SOURCES actor_service.cc actor_claim.cc learned_policy.cc planner_config.cc frame_writer.cc
  DEPS lane_env lane_policy lane_embedder lane_bus lane_store lane_interop ${OpenCV_LIBS})
target_include_directories(lane_actor PRIVATE ${OpenCV_INCLUDE_DIRS})
lane_add_executable(lane-actor SOURCES actor_main.cc DEPS lane_actor)
