cmake_minimum_required(VERSION 3.25)
project(jamix VERSION 0.1.0 LANGUAGES CXX)

# Release with optimisation unless the user asks otherwise: DEM runs are long.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Executables (jamix, tests, benchmarks) land in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

option(JAMIX_BUILD_TESTS "Build the GoogleTest suite" ON)
option(JAMIX_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(JAMIX_WERROR "Treat warnings as errors" OFF)
# The contact law and the list scan run in SIMD lanes. By default jamix
# targets x86-64-v4 (AVX-512: 8 doubles per lane) when this machine has it,
# x86-64-v3 (AVX2, FMA: 4) otherwise when it has that, else the baseline;
# on AMD it also tunes for Zen 3 (GCC 12's newest Zen), whose cost model
# suits the gathers of the scan. v4 with the Zen tuning was 8 % faster than
# v3 on the standard silo, with bit-identical results (docs/performance.md).
# valgrind cannot run AVX-512 code: configure with -DJAMIX_MARCH=x86-64-v3
# for callgrind. Override with -DJAMIX_MARCH=... and -DJAMIX_MTUNE=...
set(JAMIX_MARCH "auto" CACHE STRING "-march for jamix: auto, native, none, or a GCC architecture name")
set(JAMIX_MTUNE "auto" CACHE STRING "-mtune for jamix: auto, none, or a GCC CPU name")
set(_jamix_cpuinfo "")
if(EXISTS /proc/cpuinfo AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  file(READ /proc/cpuinfo _jamix_cpuinfo)
endif()
if(JAMIX_MARCH STREQUAL "auto")
  set(JAMIX_MARCH "none")
  if(_jamix_cpuinfo MATCHES " avx2 " AND _jamix_cpuinfo MATCHES " fma " AND _jamix_cpuinfo MATCHES " bmi2 ")
    set(JAMIX_MARCH "x86-64-v3")
    if(_jamix_cpuinfo MATCHES " avx512f " AND _jamix_cpuinfo MATCHES " avx512bw " AND
       _jamix_cpuinfo MATCHES " avx512vl " AND _jamix_cpuinfo MATCHES " avx512dq ")
      set(JAMIX_MARCH "x86-64-v4")
    endif()
  endif()
endif()
if(JAMIX_MTUNE STREQUAL "auto")
  set(JAMIX_MTUNE "none")
  if(_jamix_cpuinfo MATCHES "AuthenticAMD" AND NOT JAMIX_MARCH STREQUAL "none")
    set(JAMIX_MTUNE "znver3")
  endif()
endif()
if(NOT JAMIX_MARCH STREQUAL "none")
  add_compile_options(-march=${JAMIX_MARCH})
endif()
if(NOT JAMIX_MTUNE STREQUAL "none")
  add_compile_options(-mtune=${JAMIX_MTUNE})
endif()
if(JAMIX_MARCH STREQUAL "x86-64-v4" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12's AVX-512 headers give hundreds of false "'__Y' may be used
  # uninitialized" warnings in Eigen code (and one false array-bounds one).
  add_compile_options(-Wno-maybe-uninitialized -Wno-array-bounds)
endif()
message(STATUS "jamix: -march=${JAMIX_MARCH} -mtune=${JAMIX_MTUNE}")


find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(GSL REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS graph)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

# One place for the warning flags every jamix target uses.
add_library(jamix_warnings INTERFACE)
target_compile_options(jamix_warnings INTERFACE -Wall -Wextra -Wpedantic
  $<$<BOOL:${JAMIX_WERROR}>:-Werror>)

add_subdirectory(dem)
add_subdirectory(arches)
add_subdirectory(mapping)
add_subdirectory(study)

if(JAMIX_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()

if(JAMIX_BUILD_BENCH)
  add_subdirectory(bench)
endif()
