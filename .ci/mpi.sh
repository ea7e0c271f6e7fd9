#!/usr/bin/env bash
# The MPI variant (KMPS_ENABLE_MPI=ON): Kokkos 4.6.01, Kokkos Kernels 4.6.01 and Cabana 0.7.0 built from the
# release sources in $KMPS_DEPS_DIR (default ../shared/deps beside the repository, checked against their SHA-256s,
# cached under ~/.cache/kmps by cmake/build-mpi-deps.sh), kmps' MPI targets built against them, then the tests of
# label `mpi` (mpirun on 1 to 4 ranks). Open MPI is installed from Debian when missing; where the sources are absent
# or no MPI can be had, the step says so and is skipped.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
start=$SECONDS
deps=${KMPS_DEPS_DIR:-$top/../shared/deps}
for t in kokkos-4.6.01.tar.xz kokkos-kernels-4.6.01.tar.xz cabana-0.7.0.tar.xz; do
  if [ ! -f "$deps/$t" ]; then
    echo "mpi: no $t in '$deps' (set KMPS_DEPS_DIR); the MPI build is skipped"
    exit 0
  fi
done

# Open MPI and HDF5's Open MPI flavour (the frames written by every rank; beside the serial libhdf5-dev, which the
# single-node build keeps), Debian names, installed only when missing, as cmake/bootstrap.sh installs its packages.
packages=(libopenmpi-dev openmpi-bin libhdf5-openmpi-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if command -v apt-get >/dev/null; then
    echo "mpi: installing ${missing[*]}"
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  fi
fi
if ! command -v mpicxx >/dev/null || ! command -v mpirun >/dev/null || ! command -v h5pcc >/dev/null; then
  echo "mpi: no MPI (mpicxx, mpirun) or parallel HDF5 (h5pcc) on this machine and none could be installed; the MPI build is skipped"
  exit 0
fi

prefix=$(bash cmake/build-mpi-deps.sh "$deps" | tail -n 1)
echo "mpi: Kokkos 4.6.01 + Kokkos Kernels 4.6.01 + Cabana 0.7.0 in $prefix ($(( SECONDS - start )) s)"
work=$top/build-mpi
mkdir -p "$work"
cmake -S . -B "$work" -G Ninja -DCMAKE_BUILD_TYPE=Release -DKMPS_ENABLE_MPI=ON -DCMAKE_PREFIX_PATH="$prefix" \
      >"$work/configure.log" 2>&1 || { tail -n 40 "$work/configure.log" >&2; exit 1; }
cmake --build "$work" -j "${KMPS_JOBS:-$(nproc)}" --target kmps_mpi_tests kmps_mpi_decompose kmps_cli >"$work/build.log" 2>&1 ||
  { grep -E "error" "$work/build.log" | head -n 40 >&2; exit 1; }
echo "mpi: built in $(( SECONDS - start )) s"
(cd "$work" && ctest -L mpi --output-on-failure)
echo "mpi: the tests of label mpi passed on 1 to 4 ranks ($work, $(( SECONDS - start )) s)"
