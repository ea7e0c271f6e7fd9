# Builds Kokkos and Kokkos Kernels 4.7.01 in-tree, for users with internet and no Kokkos of their own.
#   cmake --preset cuda -DKokkos_ARCH_HOPPER90=ON      (or -DKokkos_ENABLE_CUDA=ON -DKMPS_FETCH_KOKKOS=ON ...)
# The backend options (Kokkos_ENABLE_CUDA, Kokkos_ENABLE_OPENMP, Kokkos_ARCH_*) are Kokkos' own and are passed
# straight to it. Kokkos >= 4.7.01 is the first release that builds with CUDA 13.
# Hashes: the release tarballs, as Spack's kokkos and kokkos_kernels recipes record them.
include(FetchContent)

set(Kokkos_ENABLE_SERIAL ON CACHE BOOL "Kokkos Serial backend")
set(KokkosKernels_ENABLE_TPL_CUBLAS OFF CACHE BOOL "kmps uses no cuBLAS")
set(KokkosKernels_ENABLE_TPL_CUSPARSE OFF CACHE BOOL "kmps uses no cuSPARSE")
set(KokkosKernels_ENABLE_TESTS OFF CACHE BOOL "")
set(KokkosKernels_ENABLE_EXAMPLES OFF CACHE BOOL "")
if(Kokkos_ENABLE_CUDA)
  set(Kokkos_ENABLE_CUDA_LAMBDA ON CACHE BOOL "kmps kernels are lambdas")
endif()

FetchContent_Declare(Kokkos
  URL https://github.com/kokkos/kokkos/releases/download/4.7.01/kokkos-4.7.01.tar.gz
  URL_HASH SHA256=404cf33e76159e83b8b4ad5d86f6899d442b5da4624820ab457412116cdcd201)
FetchContent_Declare(KokkosKernels
  URL https://github.com/kokkos/kokkos-kernels/releases/download/4.7.01/kokkos-kernels-4.7.01.tar.gz
  URL_HASH SHA256=f3e1452db0e182c8e32c61632465e3a829159b9ae0645d9e4cd97b4fa09c36e1)
# Kokkos Kernels must come after Kokkos: as a subproject it uses the in-tree Kokkos::kokkos target.
FetchContent_MakeAvailable(Kokkos)
FetchContent_MakeAvailable(KokkosKernels)
if(NOT TARGET Kokkos::kokkoskernels AND TARGET kokkoskernels)
  add_library(Kokkos::kokkoskernels ALIAS kokkoskernels)
endif()
