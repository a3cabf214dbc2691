cmake_minimum_required(VERSION 3.20)
project(lane_lcm LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# SIMD level: AVX2+FMA (x86-64-v3) measured 2.5x faster on Eigen GEMM than the default
# (CONVENTIONS.md). Used only when the build host supports it, so the build never depends
# on one machine; override with -DLANE_ARCH_FLAGS="".
include(CheckCXXSourceRuns)
if(NOT DEFINED LANE_ARCH_FLAGS)
  set(CMAKE_REQUIRED_FLAGS "-mavx2 -mfma")
  check_cxx_source_runs("#include <immintrin.h>
    int main(){ __m256 a=_mm256_set1_ps(1.f); a=_mm256_fmadd_ps(a,a,a); return _mm256_cvtss_f32(a)==2.f?0:1; }"
    LANE_HOST_HAS_AVX2_FMA)
  unset(CMAKE_REQUIRED_FLAGS)
  if(LANE_HOST_HAS_AVX2_FMA)
    set(LANE_ARCH_FLAGS "-mavx2 -mfma")
  else()
    set(LANE_ARCH_FLAGS "")
  endif()
endif()
separate_arguments(LANE_ARCH_LIST UNIX_COMMAND "${LANE_ARCH_FLAGS}")
add_compile_options(-Wall -Wextra -Wno-unused-parameter ${LANE_ARCH_LIST})

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 QUIET)
find_package(SQLite3 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark QUIET)
find_package(Java REQUIRED COMPONENTS Development)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)

# LCM 1.3 ships no CMake package; lcm.pc needs glib, so find it directly (CONVENTIONS.md).
find_path(LCM_INCLUDE_DIR lcm/lcm-cpp.hpp REQUIRED)
find_library(LCM_LIBRARY lcm REQUIRED)
find_program(LCM_GEN lcm-gen REQUIRED)
find_file(LCM_JAR lcm.jar PATHS /usr/share/java REQUIRED)
add_library(lcm::lcm UNKNOWN IMPORTED)
set_target_properties(lcm::lcm PROPERTIES IMPORTED_LOCATION ${LCM_LIBRARY}
  INTERFACE_INCLUDE_DIRECTORIES ${LCM_INCLUDE_DIR})

enable_testing()
include(cmake/lane.cmake)

add_subdirectory(lcmtypes)
# Components in dependency order; each folder is one library plus thin main(s).
# -DLANE_ONLY="core;tools" configures a subset (for working on one part while another is broken).
set(LANE_ONLY "" CACHE STRING "configure only these folders (empty = all)")
foreach(dir core controller embedder actor replay learner tools python)
  if(LANE_ONLY AND NOT dir IN_LIST LANE_ONLY)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
# Tests mirror the source folders: tests/<component>/CMakeLists.txt.
foreach(dir core nn controller actor replay embedder learner tools system python)
  if(LANE_ONLY AND NOT dir IN_LIST LANE_ONLY)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/${dir}/CMakeLists.txt)
    add_subdirectory(tests/${dir})
  endif()
endforeach()
