#!/usr/bin/env bash
# On a GPU host: build kmps for CUDA next to the OpenMP build, then
#   1. the 2D dam break on CUDA and on OpenMP, compared particle by particle after 10 steps and at t = 0.3 s;
#   2. the GPU-vs-CPU speed-up on the 3D dam breaks (89,168 and 200,000 particles), 100 steps each.
# usage: tests/validation/gpu_check.sh [KOKKOS_ARCH] [OUTDIR]      (KOKKOS_ARCH e.g. HOPPER90, AMPERE80)
# Needs nvcc and what cmake/bootstrap.sh installs; Kokkos 3.4.1 is built from the cached trilinos tarball
# (cmake/build-kokkos.sh), or set Kokkos_CUDA_ROOT / Kokkos_ROOT to installs of your own.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
arch=${1:-TURING75}
out=${2:-$top/output/gpu_check}
cd "$top"
mkdir -p "$out"
threads=$(nproc)

host_root=${Kokkos_ROOT:-$(bash cmake/build-kokkos.sh | tail -n 1)}
cuda_root=${Kokkos_CUDA_ROOT:-$(bash cmake/build-kokkos.sh --cuda --arch "$arch" | tail -n 1)}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DKokkos_ROOT="$host_root" \
      -DKokkosKernels_ROOT="$host_root" -DKMPS_ENABLE_TESTS=OFF >/dev/null
cmake --build build -j "$threads" >/dev/null
NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake -S . -B "build-cuda-$arch" -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DKokkos_ROOT="$cuda_root" -DKokkosKernels_ROOT="$cuda_root" -DKMPS_ENABLE_TESTS=OFF \
      -DCMAKE_CXX_COMPILER="$cuda_root/bin/nvcc_wrapper" >/dev/null
NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake --build "build-cuda-$arch" -j "$threads" >/dev/null
cpu=build/bin/kmps
gpu=build-cuda-$arch/bin/kmps
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true

run() { # binary backend dir args...
  local bin=$1 backend=$2 dir=$3
  shift 3
  OMP_NUM_THREADS=$threads OMP_PROC_BIND=spread OMP_PLACES=threads "$bin" run --backend "$backend" \
    --output-dir "$dir" --overwrite "$@" >"$dir.log" 2>&1 || { tail -n 20 "$dir.log"; return 1; }
  grep "kmps: done" "$dir.log"
}

echo "== cross-backend: CUDA vs OpenMP ($threads threads), 2D dam break"
run "$cpu" openmp "$out/openmp_10" cases/dam_break_2d.toml --set time.max_steps=10
run "$gpu" cuda "$out/cuda_10" cases/dam_break_2d.toml --set time.max_steps=10
"$cpu" compare "$out/openmp_10" "$out/cuda_10" --tolerance 1e-8 || echo "CUDA and OpenMP differ above 1e-8"
run "$cpu" openmp "$out/openmp_03" cases/dam_break_2d.toml --set 'time.end="0.3 s"'
run "$gpu" cuda "$out/cuda_03" cases/dam_break_2d.toml --set 'time.end="0.3 s"'
paste -d, <(tail -n 1 "$out/openmp_03/front.csv") <(tail -n 1 "$out/cuda_03/front.csv") |
  awk -F, '{ d = ($4 > $11 ? $4 - $11 : $11 - $4) / $4;
             printf "front at t = 0.3 s: OpenMP x = %.5f m, CUDA x = %.5f m, relative difference %.2e\n", $4, $11, d }'

echo "== speed-up: 100 steps, particle-steps/s (median of 3)"
for c in dam_break_3d dam_break_3d_200k; do
  for b in openmp cuda; do
    bin=$cpu
    [ $b = cuda ] && bin=$gpu
    for k in 1 2 3; do
      run "$bin" $b "$out/${c}_${b}_$k" cases/$c.toml --set time.max_steps=100 --set output.interval='"10 s"' |
        sed -E 's/.* in ([0-9.]+) s wall.*, ([0-9.e+]+) particle-steps.*/\1 \2/'
    done | sort -n | sed -n 2p | awk -v c=$c -v b=$b '{ printf "%s %s: %s s wall, %s particle-steps/s\n", c, b, $1, $2 }'
  done
done
