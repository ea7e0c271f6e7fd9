# KMPS_ENABLE_MPI: the distributed building blocks (src/kmps/mpi) on Cabana's particle communication, and their
# tests (tests/mpi, label `mpi`). Everything is found, nothing downloaded: MPI, and a Cabana (0.7: Kokkos >= 4.1)
# built with MPI against the same installed Kokkos that kmps uses. cmake/build-mpi-deps.sh builds all three
# (Kokkos 4.6.01, Kokkos Kernels 4.6.01, Cabana 0.7.0) from release sources into one prefix.
set(_kmps_mpi_hint "cmake/build-mpi-deps.sh DEPS_DIR builds Kokkos 4.6.01, Kokkos Kernels 4.6.01 and Cabana 0.7.0 \
with MPI into one prefix; pass it as -DCMAKE_PREFIX_PATH=PREFIX (or Kokkos_ROOT, KokkosKernels_ROOT, Cabana_ROOT)")
if(KMPS_FETCH_KOKKOS)
  message(FATAL_ERROR "kmps: KMPS_ENABLE_MPI needs an installed Kokkos that Cabana was built against; it cannot be \
combined with KMPS_FETCH_KOKKOS=ON (in-tree Kokkos). ${_kmps_mpi_hint}.")
endif()
if(Kokkos_VERSION VERSION_LESS 4.1)
  message(FATAL_ERROR "kmps: KMPS_ENABLE_MPI needs Kokkos >= 4.1 (Cabana 0.7 does); found Kokkos ${Kokkos_VERSION} \
(${Kokkos_DIR}). ${_kmps_mpi_hint}.")
endif()
find_package(MPI COMPONENTS CXX)
if(NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "kmps: KMPS_ENABLE_MPI needs MPI with its C++ compiler wrapper; none found \
(Debian: apt-get install libopenmpi-dev openmpi-bin).")
endif()
find_package(Cabana CONFIG QUIET)
if(NOT Cabana_FOUND)
  message(FATAL_ERROR "kmps: KMPS_ENABLE_MPI needs Cabana (>= 0.7, with MPI); not found \
(Cabana_DIR=${Cabana_DIR}). ${_kmps_mpi_hint}.")
endif()
if(NOT Cabana_ENABLE_MPI OR NOT TARGET Cabana::Core)
  message(FATAL_ERROR "kmps: the Cabana at ${Cabana_DIR} was built without MPI (Cabana_REQUIRE_MPI=ON is needed). \
${_kmps_mpi_hint}.")
endif()
if(NOT MPIEXEC_EXECUTABLE)
  message(FATAL_ERROR "kmps: KMPS_ENABLE_MPI found no mpiexec/mpirun to run its tests with (Debian: openmpi-bin).")
endif()
message(STATUS "kmps: MPI ranks on Cabana ${Cabana_VERSION} (${Cabana_DIR}), Kokkos ${Kokkos_VERSION}, \
tests through ${MPIEXEC_EXECUTABLE}")
# The frames of a run on ranks are written by every rank at once (parallel HDF5, MPI-IO): the MPI build takes
# HDF5's MPI flavour (Debian: libhdf5-openmpi-dev, beside the serial libhdf5-dev), checked after find_package.
set(HDF5_PREFER_PARALLEL TRUE)
