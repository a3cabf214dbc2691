# Generates C++ headers and the Java types jar (for lcm-spy) from every lcmtypes/*.lcm.
file(GLOB LANE_LCM_FILES ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
set(cpp_dir ${CMAKE_CURRENT_BINARY_DIR}/cpp)
set(java_dir ${CMAKE_CURRENT_BINARY_DIR}/java)
set(cpp_headers "")
set(java_sources "")
foreach(f ${LANE_LCM_FILES})
  get_filename_component(n ${f} NAME_WE)
  list(APPEND cpp_headers ${cpp_dir}/lane/${n}.hpp)
  list(APPEND java_sources ${java_dir}/lane/${n}.java)
endforeach()
# lcm-gen's C++ decoders, then every length they read bounded before anything is allocated
# (harden_decoders.cmake).
add_custom_command(OUTPUT ${cpp_headers}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${cpp_dir}/lane  # lcm-gen skips headers newer than their .lcm
  COMMAND ${LCM_GEN} -x --cpp-hpath ${cpp_dir} ${LANE_LCM_FILES}
  COMMAND ${CMAKE_COMMAND} -DDIR=${cpp_dir} -P ${CMAKE_CURRENT_SOURCE_DIR}/harden_decoders.cmake
  DEPENDS ${LANE_LCM_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/harden_decoders.cmake COMMENT "lcm-gen C++ (hardened decoders)")
add_custom_command(OUTPUT ${java_sources}
  COMMAND ${LCM_GEN} -j --jpath ${java_dir} ${LANE_LCM_FILES}
  DEPENDS ${LANE_LCM_FILES} COMMENT "lcm-gen Java")
set(jar ${CMAKE_CURRENT_BINARY_DIR}/lane_types.jar)
add_custom_command(OUTPUT ${jar}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_CURRENT_BINARY_DIR}/classes
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/classes
  COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -cp ${LCM_JAR} -d ${CMAKE_CURRENT_BINARY_DIR}/classes ${java_sources}
  COMMAND ${Java_JAR_EXECUTABLE} cf ${jar} -C ${CMAKE_CURRENT_BINARY_DIR}/classes .
  DEPENDS ${java_sources} COMMENT "lane_types.jar")
add_custom_target(lane_types_gen ALL DEPENDS ${cpp_headers} ${jar})
add_library(lane_lcmtypes INTERFACE)
add_dependencies(lane_lcmtypes lane_types_gen)
target_include_directories(lane_lcmtypes INTERFACE ${cpp_dir})
target_link_libraries(lane_lcmtypes INTERFACE lcm::lcm)
