#!/usr/bin/env bash
# Everything from a fresh Debian 12 machine: system packages, Kokkos + Kokkos Kernels (cached), the kmps build,
# then one of
#   cmake/bootstrap.sh run CASE.toml [kmps run options]   run a case (output in output/<case name>)
#   cmake/bootstrap.sh test                               the test suite (ctest), as CI runs it
#   cmake/bootstrap.sh build                              build only
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
what=${1:-build}
[ $# -gt 0 ] && shift

# 1. System packages (Debian names), installed only when missing. povray, ffmpeg and paraview (its pvpython is in
# python3-paraview, which --no-install-recommends leaves out) serve kmps render and
# the pictures tests (about 2 minutes to install on a fresh machine, measured); clang and libclang-rt-14-dev
# (libFuzzer) the case-reader fuzzing step of `test`.
packages=(g++ cmake ninja-build git ca-certificates xz-utils patch libhdf5-dev hdf5-tools libeigen3-dev
          libtomlplusplus-dev libgtest-dev libhypre-dev python3 python3-numpy python3-matplotlib python3-h5py
          zlib1g-dev povray ffmpeg paraview python3-paraview clang libclang-rt-14-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "bootstrap: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo=sudo
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# 2. Kokkos and Kokkos Kernels 3.4.1 (OpenMP + Serial), unless the user points at their own with Kokkos_ROOT.
if [ -z "${Kokkos_ROOT:-}" ]; then
  Kokkos_ROOT=$(bash cmake/build-kokkos.sh | tail -n 1)
fi
echo "bootstrap: Kokkos from $Kokkos_ROOT"

# 3. kmps.
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DKokkos_ROOT="$Kokkos_ROOT" \
      -DKokkosKernels_ROOT="$Kokkos_ROOT" >/dev/null
cmake --build build -j "$(nproc)"

# CUDA compile check, where nvcc is installed (no GPU needed): Kokkos 3.4.1 for CUDA (Turing, the oldest
# architecture CUDA 13 has) with our patch, then every kmps kernel compiled and linked for it. A warning from
# kmps' own sources fails the check.
cuda_compile_check() {
  local nvcc
  nvcc=$(command -v nvcc || ls /usr/local/cuda/bin/nvcc 2>/dev/null || true)
  if [ -z "$nvcc" ]; then
    echo "bootstrap: no nvcc on this machine; CUDA compile check skipped"
    return 0
  fi
  export PATH="$(dirname "$nvcc"):$PATH"
  local prefix
  prefix=$(bash cmake/build-kokkos.sh --cuda | tail -n 1)
  NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake -S . -B build-cuda -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DKokkos_ROOT="$prefix" -DKokkosKernels_ROOT="$prefix" -DKMPS_ENABLE_TESTS=OFF \
      -DCMAKE_CXX_COMPILER="$prefix/bin/nvcc_wrapper" >/dev/null
  if ! NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake --build build-cuda -j "$(nproc)" >build-cuda/build.log 2>&1; then
    grep -E "error" build-cuda/build.log | head -n 40 >&2
    echo "bootstrap: CUDA build failed (build-cuda/build.log)" >&2
    return 1
  fi
  if grep -E "^$top/src/.*(warning|error)" build-cuda/build.log; then
    echo "bootstrap: warnings in kmps sources under CUDA" >&2
    return 1
  fi
  echo "bootstrap: CUDA compile check passed (build-cuda/bin/kmps, Kokkos $prefix)"
}

case "$what" in
  build) ;;
  run)
    [ $# -ge 1 ] || { echo "usage: cmake/bootstrap.sh run CASE.toml [options]" >&2; exit 2; }
    exec build/bin/kmps run "$@" ;;
  test)
    (cd build && ctest --output-on-failure -j "$(nproc)" "$@")
    # The case reader under libFuzzer, bounded (KMPS_FUZZ_SECONDS, default 60): a crash or a hang fails.
    bash tests/fuzz/run.sh "${KMPS_FUZZ_SECONDS:-60}" build-fuzz
    cuda_compile_check ;;
  *) echo "bootstrap: unknown command '$what' (use run, test or build)" >&2; exit 2 ;;
esac
