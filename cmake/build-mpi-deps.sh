#!/usr/bin/env bash
# Build the MPI variant's dependencies from release sources into a cache prefix: Kokkos 4.6.01 (OpenMP + Serial),
# Kokkos Kernels 4.6.01 (explicit instantiation off, as build-kokkos.sh does for 3.4.1) and Cabana 0.7.0 with MPI
# and Cabana::Grid (Cabana needs Kokkos >= 4.1, hence not the 3.4.1 of the single-node build).
#
# usage: cmake/build-mpi-deps.sh DEPS_DIR [--prefix-root DIR]
#   DEPS_DIR holds kokkos-4.6.01.tar.xz, kokkos-kernels-4.6.01.tar.xz, cabana-0.7.0.tar.xz and their SHA256SUMS.
# KMPS_JOBS sets the build parallelism (default: nproc). Prints the install prefix on its last line; reuses it when
# this script is unchanged.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[ $# -ge 1 ] || { echo "usage: build-mpi-deps.sh DEPS_DIR [--prefix-root DIR]" >&2; exit 2; }
deps=$(cd "$1" && pwd); shift
root=${KMPS_DEPS_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/kmps}
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix-root) root=$2; shift ;;
    *) echo "build-mpi-deps.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
  shift
done
jobs=${KMPS_JOBS:-$(nproc)}

tarballs=(kokkos-4.6.01.tar.xz kokkos-kernels-4.6.01.tar.xz cabana-0.7.0.tar.xz)
for t in "${tarballs[@]}"; do
  grep -q " $t\$" "$deps/SHA256SUMS" || { echo "build-mpi-deps.sh: $t not listed in $deps/SHA256SUMS" >&2; exit 1; }
done
(cd "$deps" && grep -E " ($(IFS='|'; echo "${tarballs[*]}" | sed 's/\./\\./g'))\$" SHA256SUMS | sha256sum -c --quiet -) ||
  { echo "build-mpi-deps.sh: checksum mismatch in $deps" >&2; exit 1; }

# The recipe key: this script and the three tarballs' hashes.
key=$( (cat "$here/build-mpi-deps.sh"; grep -E "kokkos|cabana" "$deps/SHA256SUMS") | sha256sum | cut -c1-16)
prefix=$root/kokkos-4.6.01-cabana-0.7.0-mpi-$key
if [ -f "$prefix/.complete" ]; then
  echo "$prefix"
  exit 0
fi

work=$root/work-mpi-$key
rm -rf "$work"
mkdir -p "$work"
for t in "${tarballs[@]}"; do tar -xJf "$deps/$t" -C "$work"; done

common=(-G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX="$prefix" -DCMAKE_CXX_STANDARD=17)
step() {  # name source-dir cmake-args...
  local name=$1 src=$2; shift 2
  echo "build-mpi-deps.sh: $name" >&2
  { cmake -S "$src" -B "$work/build-$name" "${common[@]}" "$@" &&
    cmake --build "$work/build-$name" -j "$jobs" &&
    cmake --install "$work/build-$name"; } >"$work/$name.log" 2>&1 ||
    { tail -n 40 "$work/$name.log" >&2; echo "build-mpi-deps.sh: $name failed ($work/$name.log)" >&2; exit 1; }
}
step kokkos "$work/kokkos-4.6.01" -DKokkos_ENABLE_SERIAL=ON -DKokkos_ENABLE_OPENMP=ON
step kokkos-kernels "$work/kokkos-kernels-4.6.01" -DKokkos_ROOT="$prefix" -DKokkosKernels_ADD_DEFAULT_ETI=OFF \
  -DKokkosKernels_INST_DOUBLE=OFF -DKokkosKernels_INST_ORDINAL_INT=OFF -DKokkosKernels_INST_OFFSET_INT=OFF \
  -DKokkosKernels_INST_OFFSET_SIZE_T=OFF -DKokkosKernels_INST_LAYOUTLEFT=OFF -DKokkosKernels_ENABLE_TESTS=OFF \
  -DKokkosKernels_ENABLE_EXAMPLES=OFF
# Cabana: MPI required, the optional libraries it would pick up from the system (hypre, HDF5, ...) left out so that
# the prefix depends on nothing but MPI.
step cabana "$work/cabana-0.7.0" -DKokkos_ROOT="$prefix" -DCabana_REQUIRE_MPI=ON -DCabana_ENABLE_GRID=ON \
  -DCabana_ENABLE_TESTING=OFF -DCabana_ENABLE_EXAMPLES=OFF -DCabana_ENABLE_PERFORMANCE_TESTING=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_HYPRE=ON -DCMAKE_DISABLE_FIND_PACKAGE_ArborX=ON -DCMAKE_DISABLE_FIND_PACKAGE_ALL=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_Heffte=ON -DCMAKE_DISABLE_FIND_PACKAGE_SILO=ON -DCMAKE_DISABLE_FIND_PACKAGE_HDF5=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_CLANG_FORMAT=ON -DCMAKE_DISABLE_FIND_PACKAGE_Doxygen=ON

touch "$prefix/.complete"
rm -rf "$work"
echo "$prefix"
