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
option(KMPS_ENABLE_MPI "Build the MPI building blocks on Cabana (src/kmps/mpi) and their tests (needs MPI, Kokkos >= 4.1, Cabana)" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
if(KMPS_FETCH_KOKKOS)
  include(FetchKokkos)
else()
  find_package(Kokkos 3.4 CONFIG REQUIRED)
  find_package(KokkosKernels CONFIG REQUIRED)
endif()
if(KMPS_ENABLE_MPI)
  include(KmpsMPI)
endif()
find_package(HDF5 REQUIRED COMPONENTS C)
if(KMPS_ENABLE_MPI AND NOT HDF5_IS_PARALLEL)
  message(FATAL_ERROR "kmps: KMPS_ENABLE_MPI writes its frames by parallel HDF5; the HDF5 found (${HDF5_C_LIBRARIES}) \
is serial (Debian: apt-get install libhdf5-openmpi-dev; or point HDF5_ROOT at an MPI build of HDF5).")
endif()
find_package(tomlplusplus REQUIRED)

# CPU builds are for the machine they are built on: the particle sums vectorize their weights (the log weight's log
# is most of a 3D step on x86-64 without AVX2). KMPS_ARCH names another target for -march (x86-64-v4: any CPU with
# AVX-512, x86-64-v3: AVX2; for a cluster's nodes built elsewhere); KMPS_ARCH_NATIVE=OFF gives a binary for any
# x86-64 (or aarch64) CPU. CUDA builds leave the host flags to Kokkos' own Kokkos_ARCH_* choice.
option(KMPS_ARCH_NATIVE "Compile for a CPU family (KMPS_ARCH, default this machine's) in CPU-only builds" ON)
set(KMPS_ARCH "native" CACHE STRING "The -march of CPU-only builds: native, x86-64-v4, x86-64-v3, ...")
if(KMPS_ARCH_NATIVE AND NOT Kokkos_ENABLE_CUDA)
  include(CheckCXXCompilerFlag)
  string(TOUPPER "KMPS_HAVE_MARCH_${KMPS_ARCH}" kmps_march_ok)
  string(MAKE_C_IDENTIFIER "${kmps_march_ok}" kmps_march_ok)
  check_cxx_compiler_flag(-march=${KMPS_ARCH} ${kmps_march_ok})
  if(NOT ${kmps_march_ok} AND NOT KMPS_ARCH STREQUAL "native")
    message(FATAL_ERROR "kmps: the compiler does not take -march=${KMPS_ARCH} (KMPS_ARCH)")
  endif()
  if(${kmps_march_ok})
    # Without contraction: a*b+c stays two roundings whether or not a loop is vectorized, so that the Serial and
    # OpenMP backends (and the vectorized and plain rows) agree to the bit. Without trapping math: the compiler may
    # compute a value a branch does not use (IEEE results unchanged; kmps sets no FP traps), which lets GCC 12
    # vectorize branchy loops with AVX2 (it did so for the log weight before the table log, Weight.hpp, was
    # written with AVX2 intrinsics).
    add_compile_options(-march=${KMPS_ARCH} -ffp-contract=off -fno-trapping-math)
  endif()
endif()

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

add_subdirectory(src)

if(KMPS_ENABLE_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(KMPS_ENABLE_MPI)
    add_subdirectory(tests/mpi)
  endif()
endif()
