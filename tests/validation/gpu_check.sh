#!/usr/bin/env bash
# On a GPU host: kmps for CUDA next to the OpenMP build, then
#   1. the 2D dam break on CUDA and on OpenMP, compared particle by particle after 10 steps and at t = 0.3 s;
#   2. the GPU-vs-CPU speed-up on the 3D dam breaks (89,168 and 200,000 particles) by `kmps bench` (20 steps after
#      5, median of 3): CUDA, OpenMP on 1 thread and on all threads, as the paper's Fig. 8a; the stage profiles
#      and JSON files stay in OUTDIR;
#   3. 1 s of the 3D dam break on CUDA, timed.
# usage: tests/validation/gpu_check.sh [KOKKOS_ARCH] [OUTDIR]      (KOKKOS_ARCH e.g. TURING75, AMPERE80)
# Builds here (needs nvcc and what cmake/bootstrap.sh installs; Kokkos 3.4.1 from the cached trilinos tarball,
# cmake/build-kokkos.sh, or Kokkos_CUDA_ROOT / Kokkos_ROOT set to installs of your own), or, with
# KMPS_GPU_BUNDLE=DIR, takes the two builds and their libraries from DIR as tests/validation/gpu_bundle.sh made
# them elsewhere (a GPU host without packages: nothing is built there). KMPS_GPU_BACKEND=serial runs the
# "GPU" side with the CPU binary's Serial backend: a dry run of this script on a machine without a GPU.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
arch=${1:-AMPERE80}
out=${2:-$top/output/gpu_check}
gpu_backend=${KMPS_GPU_BACKEND:-cuda}
cd "$top"
mkdir -p "$out"
out=$(cd "$out" && pwd)
threads=$(nproc)

if [ -n "${KMPS_GPU_BUNDLE:-}" ]; then
  bundle=$(cd "$KMPS_GPU_BUNDLE" && pwd)
  export LD_LIBRARY_PATH=$bundle/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  cpu=$bundle/bin/kmps-cpu
  gpu=$bundle/bin/kmps-cuda
  cat "$bundle/README" 2>/dev/null || true
  for b in "$cpu" "$gpu"; do
    if ! err=$("$b" --version 2>&1 >/dev/null); then
      echo "gpu_check: $b does not start here (built for another CPU or C library? $bundle/README): $err" >&2
      exit 1
    fi
  done
else
  host_root=${Kokkos_ROOT:-$(bash cmake/build-kokkos.sh | tail -n 1)}
  cuda_root=${Kokkos_CUDA_ROOT:-$(bash cmake/build-kokkos.sh --cuda --arch "$arch" | tail -n 1)}
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DKokkos_ROOT="$host_root" \
        -DKokkosKernels_ROOT="$host_root" -DKMPS_ENABLE_TESTS=OFF >/dev/null
  cmake --build build -j "$threads" >/dev/null
  NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake -S . -B "build-cuda-$arch" -G Ninja -DCMAKE_BUILD_TYPE=Release \
        -DKokkos_ROOT="$cuda_root" -DKokkosKernels_ROOT="$cuda_root" -DKMPS_ENABLE_TESTS=OFF \
        -DCMAKE_CXX_COMPILER="$cuda_root/bin/nvcc_wrapper" >/dev/null
  NVCC_WRAPPER_DEFAULT_COMPILER=${CXX:-g++} cmake --build "build-cuda-$arch" -j "$threads" >/dev/null
  cpu=$top/build/bin/kmps
  gpu=$top/build-cuda-$arch/bin/kmps
fi
if [ "$gpu_backend" != cuda ]; then
  echo "gpu_check: dry run, the GPU side on the CPU binary's $gpu_backend backend"
  gpu=$cpu
fi
# A GPU newer than the build runs the binary's PTX, compiled by the driver at each kernel's first launch: room in
# the driver's cache keeps those compilations for the later runs of this script.
export CUDA_CACHE_MAXSIZE=${CUDA_CACHE_MAXSIZE:-4294967296}
nvidia-smi --query-gpu=name,memory.total,driver_version,compute_cap --format=csv,noheader || true
lscpu | grep -E "^Model name|^CPU\(s\)" || true

run() { # binary backend dir args...
  local bin=$1 backend=$2 dir=$3
  shift 3
  OMP_NUM_THREADS=$threads OMP_PROC_BIND=spread OMP_PLACES=threads "$bin" run --backend "$backend" \
    --output-dir "$dir" --overwrite "$@" >"$dir.log" 2>&1 || { tail -n 20 "$dir.log"; return 1; }
  grep "kmps: done" "$dir.log"
}

echo "== cross-backend: CUDA vs OpenMP ($threads threads), 2D dam break"
run "$cpu" openmp "$out/openmp_10" cases/dam_break_2d.toml --steps 10
run "$gpu" "$gpu_backend" "$out/cuda_10" cases/dam_break_2d.toml --steps 10
"$cpu" compare "$out/openmp_10" "$out/cuda_10" --tolerance 1e-8 || echo "CUDA and OpenMP differ above 1e-8"
run "$cpu" openmp "$out/openmp_03" cases/dam_break_2d.toml --set 'time.end="0.3 s"'
run "$gpu" "$gpu_backend" "$out/cuda_03" cases/dam_break_2d.toml --set 'time.end="0.3 s"'
paste -d, <(tail -n 1 "$out/openmp_03/front.csv") <(tail -n 1 "$out/cuda_03/front.csv") |
  awk -F, '{ d = ($4 > $11 ? $4 - $11 : $11 - $4) / $4;
             printf "front at t = 0.3 s: OpenMP x = %.5f m, CUDA x = %.5f m, relative difference %.2e\n", $4, $11, d }'

echo "== speed-up: kmps bench, 20 steps after 5, median of 3"
bench() { # binary backend threads case
  local bin=$1 backend=$2 t=$3 c=$4 name="$out/bench_${4}_${2}_${3}"
  OMP_NUM_THREADS=$t OMP_PROC_BIND=spread OMP_PLACES=threads "$bin" bench "cases/$c.toml" --backend "$backend" \
    --steps 20 --warmup 5 --repeat 3 --json "$name.json" >"$name.txt" 2>&1 || { tail -n 20 "$name.txt"; return 1; }
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(d['seconds_per_step'], d['particle_steps_per_second'], d['cg_iterations_per_step'])" "$name.json"
}
printf "| case | particles | CUDA s/step | OpenMP 1 thread s/step | OpenMP %s threads s/step | CUDA / 1 thread | CUDA / %s threads |\n" "$threads" "$threads"
printf "|---|---|---|---|---|---|---|\n"
for c in dam_break_3d dam_break_3d_200k; do
  read -r g _ _ < <(bench "$gpu" "$gpu_backend" 1 $c)
  read -r s1 _ _ < <(bench "$cpu" openmp 1 $c)
  read -r sn _ _ < <(bench "$cpu" openmp "$threads" $c)
  n=$(python3 -c "import json; print(json.load(open('$out/bench_${c}_${gpu_backend}_1.json'))['particles'])")
  awk -v c=$c -v n=$n -v g=$g -v s1=$s1 -v sn=$sn 'BEGIN { printf "| %s | %d | %.4f | %.4f | %.4f | %.1fx | %.1fx |\n", c, n, g, s1, sn, s1 / g, sn / g }'
done
echo "== 1 s of the 3D dam break on CUDA"
run "$gpu" "$gpu_backend" "$out/cuda_3d_1s" cases/dam_break_3d.toml --set output.interval='"0.1 s"'
