#!/usr/bin/env bash
# Smoke test of `kmps bench` (no timing is checked): 2 steps of the 2D dam break; the JSON must hold every figure,
# with a positive value where there must be one, and `kmps run --steps 3` must stop after 3 steps with the last
# step written as a frame; `kmps bench --restart` starts from that run's checkpoint (step 3), and says so.
set -euo pipefail
kmps=$1
cases=$2
out=$3
rm -rf "$out"
mkdir -p "$out"
"$kmps" bench "$cases/dam_break_2d.toml" --steps 2 --warmup 1 --repeat 1 --json "$out/bench.json" >"$out/bench.txt"
grep -q "particle-steps/s" "$out/bench.txt"
python3 - "$out/bench.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
stages = d["stage_seconds_per_step"]
assert set(stages) == {"neighbor search", "number density", "PPE assembly", "CG", "gradient + correction",
                       "prediction", "reorder"}, stages
for key in ("seconds_per_step", "particle_steps_per_second", "wall_seconds_per_simulated_second",
            "cg_iterations_per_step", "cg_bandwidth_bytes_per_second", "stream_triad_bytes_per_second",
            "cg_unknowns_per_solve",
            "peak_host_bytes", "solver_bytes", "bytes_per_particle"):
    assert d[key] > 0, (key, d[key])
assert d["steps"] == 2 and d["particles"] > d["fluid"] == 1458, d
# One unknown a fluid particle off the free surface and a wetted wall particle: between the fluid's count (some
# of it on the surface, p = 0) and the pressure carriers' (fluid + wall).
assert 0.5 * d["fluid"] < d["cg_unknowns_per_solve"] < d["particles"], d
# Several CPU threads run the single-launch CG: its threads' meeting is measured, its slices' setup reported.
if d["backend"] != "cuda" and d["threads"] >= 2:
    assert d["cg_meeting_seconds"] > 0 and d["cg_setup_seconds_per_step"] > 0, d
print("bench json ok:", d["particle_steps_per_second"], "particle-steps/s")
PY
"$kmps" run "$cases/dam_break_2d.toml" --steps 3 --output-dir "$out/run" >"$out/run.txt"
last=$(tail -n 1 "$out/run/steps.csv" | cut -d, -f1)
[ "$last" = 3 ] || { echo "run --steps 3 stopped at step $last" >&2; exit 1; }
ls "$out/run/frames" | grep -q frame_00001.h5 || { echo "the last step was not written as a frame" >&2; exit 1; }
"$kmps" bench --restart "$out/run" --steps 2 --warmup 0 --repeat 1 --json "$out/restart.json" >"$out/restart.txt"
grep -q "from step 3 (t = " "$out/restart.txt" || { echo "bench --restart did not start from step 3" >&2; exit 1; }
python3 -c "import json,sys; d=json.load(open(sys.argv[1])); assert d['steps'] == 2 and d['fluid'] == 1458, d" \
    "$out/restart.json"
"$kmps" bench --restart "$out/run/frames" --steps 2 2>/dev/null && { echo "bench --restart of no checkpoint accepted" >&2; exit 1; }
"$kmps" bench "$cases/dam_break_2d.toml" --steps 0 2>/dev/null && { echo "--steps 0 accepted" >&2; exit 1; }
echo "bench smoke ok"
