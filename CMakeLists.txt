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

# SIMD level: the widest of these the build host runs, so the build never depends on one
# machine (each machine builds its own; override with -DLANE_ARCH_FLAGS="..."):
# - AVX-512 (F, DQ, BW, VL) + AVX2 + FMA: Eigen's GEMM and the direct conv kernels use 16-float
#   vectors (docs/BENCHMARKS.md, "system": measured on this project's 2-core EPYC);
# - AVX2 + FMA (x86-64-v3): 2.5x faster on Eigen GEMM than the default (CONVENTIONS.md);
# - none. The AVX-512 BF16 conv kernels are built when the host has them (off until a config turns
#   them on: learner.bf16, embedder.bf16). -DLANE_AVX512=OFF keeps a host with AVX-512 on AVX2 (the figures' baseline).
include(CheckCXXSourceRuns)
option(LANE_AVX512 "Use AVX-512 when the build host has it" ON)
if(NOT DEFINED LANE_ARCH_FLAGS)
  set(LANE_ARCH_FLAGS "")
  set(CMAKE_REQUIRED_FLAGS "-mavx2 -mfma")
  check_cxx_source_runs("#include <immintrin.h>
    int main(){ __m256 a=_mm256_set1_ps(1.f); a=_mm256_fmadd_ps(a,a,a); return _mm256_cvtss_f32(a)==2.f?0:1; }"
    LANE_HOST_HAS_AVX2_FMA)
  set(CMAKE_REQUIRED_FLAGS "-mavx2 -mfma -mavx512f -mavx512dq -mavx512bw -mavx512vl")
  check_cxx_source_runs("#include <immintrin.h>
    int main(){ __m512 a=_mm512_set1_ps(1.f); a=_mm512_fmadd_ps(a,a,a); __m256i b=_mm256_set1_epi32(1);
      b=_mm256_add_epi32(b,b); return _mm512_reduce_add_ps(a)==32.f && _mm256_extract_epi32(b,0)==2?0:1; }"
    LANE_HOST_HAS_AVX512)
  set(CMAKE_REQUIRED_FLAGS "-mavx2 -mfma -mavx512f -mavx512dq -mavx512bw -mavx512vl -mavx512bf16")
  check_cxx_source_runs("#include <immintrin.h>
    int main(){ __m512 a=_mm512_setzero_ps(); __m512bh o=_mm512_cvtne2ps_pbh(_mm512_set1_ps(1.f),_mm512_set1_ps(1.f));
      a=_mm512_dpbf16_ps(a,o,o); return _mm512_reduce_add_ps(a)==32.f?0:1; }"
    LANE_HOST_HAS_AVX512_BF16)
  unset(CMAKE_REQUIRED_FLAGS)
  if(LANE_HOST_HAS_AVX512 AND LANE_AVX512)
    # -Wno-maybe-uninitialized: GCC 12's AVX-512 intrinsics headers start from an uninitialised
    # register (`__m512 __Y = __Y;`, the _mm512_undefined_* idiom), which warns thousands of times through Eigen
    set(LANE_ARCH_FLAGS "-mavx2 -mfma -mavx512f -mavx512dq -mavx512bw -mavx512vl -Wno-maybe-uninitialized")
    # only core/nn/conv_kernels_bf16.cc is built with -mavx512bf16 (nn::kernels::set_bf16)
    set(LANE_BF16_KERNELS ${LANE_HOST_HAS_AVX512_BF16})
  elseif(LANE_HOST_HAS_AVX2_FMA)
    set(LANE_ARCH_FLAGS "-mavx2 -mfma")
  endif()
endif()
message(STATUS "lane: SIMD flags '${LANE_ARCH_FLAGS}'")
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

# LCM's C library from the pinned Debian source with the project's patch (lcm::lcm; issue 48,
# docs/DECISIONS.md); lcm-gen and the Java jar (lcm-spy, the types jar) from Debian's packages.
add_subdirectory(third_party/lcm)
find_program(LCM_GEN lcm-gen REQUIRED)
find_file(LCM_JAR lcm.jar PATHS /usr/share/java REQUIRED)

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
