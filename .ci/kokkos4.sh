#!/usr/bin/env bash
# The production Kokkos: kmps built through its own in-tree path (KMPS_FETCH_KOKKOS=ON) against the Kokkos 4.6.01
# and Kokkos Kernels 4.6.01 release sources, checked against their SHA-256s, then the whole ctest. The sources are
# looked for in $KMPS_DEPS_DIR, default ../shared/deps beside the repository; where they are absent (a user's
# machine without them) the step says so and is skipped.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
deps=${KMPS_DEPS_DIR:-$top/../shared/deps}
if [ ! -f "$deps/kokkos-4.6.01.tar.xz" ] || [ ! -f "$deps/kokkos-kernels-4.6.01.tar.xz" ]; then
  echo "kokkos4: no Kokkos 4.6.01 sources in '$deps' (set KMPS_DEPS_DIR); the Kokkos 4 build is skipped"
  exit 0
fi
(cd "$deps" && sha256sum -c --ignore-missing SHA256SUMS) || { echo "kokkos4: checksum mismatch in $deps" >&2; exit 1; }
work=$top/build-kokkos4
mkdir -p "$work/src"
for t in kokkos kokkos-kernels; do
  [ -d "$work/src/$t-4.6.01" ] || tar -xJf "$deps/$t-4.6.01.tar.xz" -C "$work/src"
done
cmake -S . -B "$work/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DKMPS_FETCH_KOKKOS=ON \
      -DFETCHCONTENT_SOURCE_DIR_KOKKOS="$work/src/kokkos-4.6.01" \
      -DFETCHCONTENT_SOURCE_DIR_KOKKOSKERNELS="$work/src/kokkos-kernels-4.6.01" \
      -DKokkos_ENABLE_OPENMP=ON -DKokkos_ENABLE_SERIAL=ON -DKokkosKernels_ADD_DEFAULT_ETI=OFF >"$work/configure.log" 2>&1 ||
  { tail -n 40 "$work/configure.log" >&2; exit 1; }
cmake --build "$work/build" -j "$(nproc)" >"$work/build.log" 2>&1 || { grep -E "error" "$work/build.log" | head -n 40 >&2; exit 1; }
(cd "$work/build" && ctest --output-on-failure -j "$(nproc)")
echo "kokkos4: the whole ctest passed against Kokkos 4.6.01 + Kokkos Kernels 4.6.01 (in-tree, $work/build)"
