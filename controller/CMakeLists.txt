# lane_controller: robot description (URDF via urdfdom), kinematics/dynamics, the compliant
# operational-space controller, gripper law, action mapping and the scripted demonstrators.
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
lane_add_library(lane_controller
  SOURCES robot_model.cc osc_controller.cc action_map.cc ik.cc gripper.cc robot_paths.cc
          demonstrator.cc
  DEPS Eigen3::Eigen PkgConfig::URDFDOM)
target_compile_definitions(lane_controller PRIVATE
  LANE_ROBOT_URDF_PATH="${CMAKE_CURRENT_SOURCE_DIR}/urdf/panda.urdf")
