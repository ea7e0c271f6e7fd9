#!/usr/bin/env bash
# Prepare, on a build machine with nvcc (this one), what a GPU host with a driver but no packages needs to run
# tests/validation/gpu_check.sh: a CUDA build and a CPU (OpenMP) build of kmps and the shared libraries both load,
# in BUNDLE (default .gpu-bundle/, ignored by git). A GPU session then spends its minutes on the checks:
#   on the GPU host:  KMPS_GPU_BUNDLE=.gpu-bundle tests/validation/gpu_check.sh ARCH OUTDIR
# usage: tests/validation/gpu_bundle.sh [KOKKOS_ARCH] [CPU_ARCH] [BUNDLE]
#   KOKKOS_ARCH: Kokkos 3.4.1's name of the GPU's architecture: AMPERE80 (the default) or TURING75. Kokkos 3.4.1
#                knows no Hopper: on an H100 or H200 the driver compiles the binary's embedded PTX at the first
#                launch, which Kokkos 3.4.1 refused as an architecture mismatch until
#                cmake/patches/kokkos-3.4.1-cuda13-newer-gpus.patch (a newer GPU than the build's is allowed)
#   CPU_ARCH:    -march of the CPU build (KMPS_ARCH), x86-64-v4 by default: any CPU with AVX-512, as GPU hosts'
#                are; x86-64-v3 for AVX2 ones. gpu_check.sh refuses a CPU binary the host cannot run.
# The builds go to build-bundle-cpu/ and build-bundle-cuda-ARCH/ (Kokkos from cmake/build-kokkos.sh, cached).
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
arch=${1:-AMPERE80}
cpu_arch=${2:-x86-64-v4}
bundle=${3:-$top/.gpu-bundle}
cd "$top"
threads=$(nproc)
nvcc=$(command -v nvcc || ls /usr/local/cuda/bin/nvcc 2>/dev/null || true)
[ -n "$nvcc" ] || { echo "gpu_bundle: no nvcc here (PATH or /usr/local/cuda/bin)" >&2; exit 1; }

host_root=$(bash cmake/build-kokkos.sh | tail -n 1)
cuda_root=$(bash cmake/build-kokkos.sh --cuda --arch "$arch" | tail -n 1)
# No hypre (it would bring MPI and its libraries along); the tests are not needed there.
cmake -S . -B build-bundle-cpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DKokkos_ROOT="$host_root" \
      -DKokkosKernels_ROOT="$host_root" -DKMPS_ENABLE_TESTS=OFF -DKMPS_ENABLE_HYPRE=OFF \
      -DKMPS_ARCH="$cpu_arch" >/dev/null
cmake --build build-bundle-cpu -j "$threads" >/dev/null
export PATH=$(dirname "$nvcc"):$PATH
NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake -S . -B "build-bundle-cuda-$arch" -G Ninja \
      -DCMAKE_BUILD_TYPE=Release -DKokkos_ROOT="$cuda_root" -DKokkosKernels_ROOT="$cuda_root" \
      -DKMPS_ENABLE_TESTS=OFF -DKMPS_ENABLE_HYPRE=OFF -DCMAKE_CXX_COMPILER="$cuda_root/bin/nvcc_wrapper" >/dev/null
NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake --build "build-bundle-cuda-$arch" -j "$threads" >/dev/null

rm -rf "$bundle"
mkdir -p "$bundle/bin" "$bundle/lib"
cp build-bundle-cpu/bin/kmps "$bundle/bin/kmps-cpu"
cp "build-bundle-cuda-$arch/bin/kmps" "$bundle/bin/kmps-cuda"
# Every library the two load, but the C library's own (they must match the host's loader) and the driver's
# (libcuda comes with the GPU host's driver). The host then needs a C library as new as this machine's (glibc
# 2.36 for Debian 12's libstdc++).
for b in "$bundle"/bin/*; do
  ldd "$b" | awk '$2 == "=>" && $3 ~ /^\// { print $3 }'
done | sort -u | while read -r lib; do
  case "$(basename "$lib")" in
    libc.so.*|libm.so.*|libpthread.so.*|libdl.so.*|librt.so.*|libresolv.so.*|libnsl.so.*|libutil.so.*|ld-linux*|libcuda.so.*) ;;
    *) cp -L "$lib" "$bundle/lib/" ;;
  esac
done
cat >"$bundle/README" <<EOF
kmps GPU bundle, made by tests/validation/gpu_bundle.sh on $(hostname) at $(date -u +%FT%TZ)
from git $(git -C "$top" rev-parse --short=12 HEAD 2>/dev/null || echo unknown)$(git -C "$top" diff --quiet 2>/dev/null || echo ' (with local changes)')
bin/kmps-cuda: Kokkos 3.4.1 CUDA ($arch) + Serial; bin/kmps-cpu: Kokkos 3.4.1 OpenMP + Serial, -march=$cpu_arch
nvcc: $("$nvcc" --version | tail -n 1)
needs: an NVIDIA driver for CUDA $("$nvcc" --version | sed -n 's/.*release \([0-9.]*\).*/\1/p') or newer, and glibc $(ldd --version | head -n 1 | awk '{ print $NF }') or newer
EOF
du -sh "$bundle"
echo "gpu_bundle: $bundle is ready; on the GPU host: KMPS_GPU_BUNDLE=$(realpath --relative-to="$top" "$bundle") tests/validation/gpu_check.sh $arch OUTDIR"
