#!/usr/bin/env bash
# Build Kokkos 3.4.1 and Kokkos Kernels 3.4.1 from Debian's `trilinos` source package into a cache prefix.
#
# Debian 12 ships Kokkos only inside Trilinos, built for the Serial backend alone. Its source package carries
# the standalone Kokkos and Kokkos Kernels trees, which we build with OpenMP + Serial (or CUDA, --cuda).
#
# usage: cmake/build-kokkos.sh [--cuda [--arch KOKKOS_ARCH]] [--prefix-root DIR]
#   --arch: the Kokkos architecture name of the GPU (TURING75, the default and CUDA 13's oldest; AMPERE80,
#           HOPPER90, ...)
# prints the install prefix on its last line; reuses it when the recipe (this script + patches) is unchanged.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
backend=openmp
arch=TURING75
root=${KMPS_DEPS_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/kmps}
while [ $# -gt 0 ]; do
  case "$1" in
    --cuda) backend=cuda ;;
    --arch) arch=$2; shift ;;
    --prefix-root) root=$2; shift ;;
    *) echo "build-kokkos.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
  shift
done

orig=trilinos_13.2.0.orig.tar.gz
orig_sha256=0ddb47784ba7b8a6b9a07a4822b33be508feb4ccd54301b2a5d10c9e54524b90
jobs=$(nproc)

# The recipe key: this script and every patch it applies. A change to either builds a fresh prefix.
shopt -s nullglob
recipe=("$here/build-kokkos.sh" "$here"/patches/*.patch)
shopt -u nullglob
key=$(cat "${recipe[@]}" | sha256sum | cut -c1-16)
[ "$backend" = cuda ] && backend=cuda-$arch
prefix=$root/kokkos-3.4.1-$backend-$key
if [ -f "$prefix/.complete" ]; then
  echo "$prefix"
  exit 0
fi

work=$root/work-$backend-$key
rm -rf "$work"
mkdir -p "$work" "$root/src"

# 1. The source tarball, through a private apt configuration whose only entries are deb-src lines derived from
#    the system's own sources (nothing of the system's apt state is changed).
if [ ! -f "$root/src/$orig" ] || ! echo "$orig_sha256  $root/src/$orig" | sha256sum -c --status; then
  apt=$work/apt
  mkdir -p "$apt/sources.list.d" "$apt/lists/partial" "$apt/cache/archives/partial"
  sys=/etc/apt/sources.list.d/debian.sources
  if [ ! -f "$sys" ]; then
    echo "build-kokkos.sh: $sys not found; cannot derive a deb-src entry" >&2
    exit 1
  fi
  sed -e 's/^Types:.*/Types: deb-src/' "$sys" > "$apt/sources.list.d/debian-src.sources"
  aptopts=(-o "Dir::Etc::sourcelist=/dev/null" -o "Dir::Etc::sourceparts=$apt/sources.list.d"
           -o "Dir::State::Lists=$apt/lists" -o "Dir::Cache=$apt/cache" -o "Debug::NoLocking=1" -o "APT::Sandbox::User=root")
  apt-get "${aptopts[@]}" update -qq
  (cd "$root/src" && apt-get "${aptopts[@]}" source --download-only trilinos >/dev/null)
  tarball=$(ls "$root/src"/trilinos_13.2.0.orig.tar.* | head -n 1)
  [ "$tarball" = "$root/src/$orig" ] || mv "$tarball" "$root/src/$orig"
fi
echo "$orig_sha256  $root/src/$orig" | sha256sum -c --status || {
  echo "build-kokkos.sh: sha256 mismatch for $root/src/$orig" >&2; exit 1; }

# 2. Only the two subtrees we need.
tar -xf "$root/src/$orig" -C "$work" --wildcards '*/packages/kokkos/*' '*/packages/kokkos-kernels/*'
src=$(echo "$work"/*/packages)
if [ "${backend%%-*}" = cuda ]; then
  shopt -s nullglob
  for p in "$here"/patches/kokkos-3.4.1-cuda13*.patch; do
    patch -d "$src/kokkos" -p1 < "$p"
  done
fi

# 3. Kokkos, then Kokkos Kernels (explicit instantiation off: our code instantiates what it uses).
common=(-G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX="$prefix" -DCMAKE_CXX_STANDARD=17)
if [ "${backend%%-*}" = cuda ]; then
  kokkos=(-DKokkos_ENABLE_SERIAL=ON -DKokkos_ENABLE_CUDA=ON -DKokkos_ENABLE_CUDA_LAMBDA=ON
          -DKokkos_ARCH_$arch=ON -DCMAKE_CXX_COMPILER="$src/kokkos/bin/nvcc_wrapper")
  export NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++}
  export PATH=/usr/local/cuda/bin:$PATH
else
  kokkos=(-DKokkos_ENABLE_SERIAL=ON -DKokkos_ENABLE_OPENMP=ON)
fi
cmake -S "$src/kokkos" -B "$work/build-kokkos" "${common[@]}" "${kokkos[@]}" >"$work/kokkos.log"
cmake --build "$work/build-kokkos" -j "$jobs" >>"$work/kokkos.log"
cmake --install "$work/build-kokkos" >>"$work/kokkos.log"

kk=(-DKokkos_ROOT="$prefix" -DKokkosKernels_ADD_DEFAULT_ETI=OFF -DKokkosKernels_INST_DOUBLE=OFF
    -DKokkosKernels_INST_ORDINAL_INT=OFF -DKokkosKernels_INST_OFFSET_INT=OFF -DKokkosKernels_INST_OFFSET_SIZE_T=OFF
    -DKokkosKernels_INST_LAYOUTLEFT=OFF -DKokkosKernels_ENABLE_TPL_CUBLAS=OFF -DKokkosKernels_ENABLE_TPL_CUSPARSE=OFF
    -DKokkosKernels_ENABLE_TESTS=OFF -DKokkosKernels_ENABLE_EXAMPLES=OFF)
[ "${backend%%-*}" = cuda ] && kk+=(-DCMAKE_CXX_COMPILER="$prefix/bin/nvcc_wrapper")
cmake -S "$src/kokkos-kernels" -B "$work/build-kk" "${common[@]}" "${kk[@]}" >"$work/kokkos-kernels.log"
cmake --build "$work/build-kk" -j "$jobs" >>"$work/kokkos-kernels.log"
cmake --install "$work/build-kk" >>"$work/kokkos-kernels.log"

touch "$prefix/.complete"
rm -rf "$work"
echo "$prefix"
