cmake_minimum_required(VERSION 3.21)
project(kmps VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(KMPS_FETCH_KOKKOS "Download and build Kokkos and Kokkos Kernels 4.7.01 in-tree (needs internet)" OFF)
option(KMPS_ENABLE_TESTS "Build the GoogleTest suite" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
if(KMPS_FETCH_KOKKOS)
  include(FetchKokkos)
else()
  find_package(Kokkos 3.4 CONFIG REQUIRED)
  find_package(KokkosKernels CONFIG REQUIRED)
endif()
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(tomlplusplus REQUIRED)

# The version and git hash printed in the banner.
execute_process(COMMAND git -C ${CMAKE_CURRENT_SOURCE_DIR} rev-parse --short=12 HEAD
                OUTPUT_VARIABLE KMPS_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT KMPS_GIT_HASH)
  set(KMPS_GIT_HASH unknown)
endif()

add_subdirectory(src)

if(KMPS_ENABLE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
