#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer: kmps and its tests built with both (against the same Kokkos as
# the main build), then the whole ctest: the unit tests on every backend (Serial, OpenMP at 1 and 2 threads), the
# validation runs, bench_smoke, restart and the pictures. Any report fails (UBSan halts on the first error).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
Kokkos_ROOT=${Kokkos_ROOT:-$(bash cmake/build-kokkos.sh | tail -n 1)}
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DKokkos_ROOT="$Kokkos_ROOT" \
      -DKokkosKernels_ROOT="$Kokkos_ROOT" -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_C_FLAGS="$flags" \
      -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
cmake --build build-asan -j "$(nproc)" >build-asan/build.log 2>&1 || { tail -n 40 build-asan/build.log >&2; exit 1; }
# Leaks: the MPI library that hypre brings and libgomp's thread pool keep allocations to exit by design.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
(cd build-asan && ctest --output-on-failure -j "$(nproc)")
echo "sanitizers: ASan + UBSan clean (the whole ctest in build-asan)"
