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

# hypre for solver.method = "amg-pcg": used where found (Debian: libhypre-dev), unless KMPS_ENABLE_HYPRE=OFF.
option(KMPS_ENABLE_HYPRE "Use hypre (BoomerAMG-preconditioned CG) where found" ON)
set(KMPS_HAVE_HYPRE OFF)
if(KMPS_ENABLE_HYPRE)
  find_path(HYPRE_INCLUDE_DIR HYPRE.h PATH_SUFFIXES hypre)
  find_library(HYPRE_LIBRARY HYPRE)
  find_package(MPI COMPONENTS C CXX QUIET)
  if(HYPRE_INCLUDE_DIR AND HYPRE_LIBRARY AND MPI_C_FOUND AND MPI_CXX_FOUND)
    set(KMPS_HAVE_HYPRE ON)
    message(STATUS "kmps: hypre ${HYPRE_LIBRARY} (solver.method = amg-pcg available)")
  else()
    message(STATUS "kmps: hypre not found; solver.method = amg-pcg unavailable (Debian: libhypre-dev)")
  endif()
endif()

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
