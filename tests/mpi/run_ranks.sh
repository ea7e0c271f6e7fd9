#!/bin/sh
# `kmps run` on several ranks, as a user runs it (label mpi):
#   run_ranks.sh KMPS CASES_DIR WORK_DIR MPIEXEC_COMMAND...   (MPIEXEC_COMMAND ends with its -np flag)
# 1. the 2D dam break to t = 0.3 s on 3 ranks and on 1: one series (as many frames, steps and XDMF entries), the
#    front Z within 0.5 %, the particles by id within 1e-5 relative (the runs' sums differ in order);
# 2. continued from its checkpoint on 2 ranks to 0.35 s, appending to the same series;
# 3. refusals: 5 ranks on a tank the case cannot split (exit 2, said once, nothing written); kmps bench on ranks.
set -eu
kmps=$1; cases=$2; work=$3; shift 3
rm -rf "$work"; mkdir -p "$work"
fail() { echo "run_ranks.sh: $*" >&2; exit 1; }

"$@" 3 "$kmps" run "$cases/dam_break_2d.toml" --output-dir "$work/three" --set time.end='"0.3 s"' \
  >"$work/three.log" 2>&1 || { cat "$work/three.log"; fail "the run on 3 ranks failed"; }
grep -q "3 ranks as" "$work/three.log" || fail "the log does not name the decomposition"
grep -q "kmps: on 3 ranks, per step" "$work/three.log" || fail "no phase times"
"$kmps" run "$cases/dam_break_2d.toml" --output-dir "$work/one" --set time.end='"0.3 s"' >"$work/one.log" 2>&1 ||
  fail "the run on 1 rank failed"
for f in steps.csv front.csv probes.csv; do
  a=$(wc -l <"$work/three/$f"); b=$(wc -l <"$work/one/$f")
  [ "$a" -eq "$b" ] || fail "$f: $a rows on 3 ranks, $b on 1"
done
a=$(ls "$work/three/frames" | wc -l); b=$(ls "$work/one/frames" | wc -l)
[ "$a" -eq "$b" ] || fail "$a frames on 3 ranks, $b on 1"
a=$(grep -c "<Time " "$work/three/kmps.xdmf"); b=$(grep -c "<Time " "$work/one/kmps.xdmf")
[ "$a" -eq "$b" ] || fail "$a XDMF times on 3 ranks, $b on 1"
z3=$(tail -n 1 "$work/three/front.csv" | cut -d, -f6); z1=$(tail -n 1 "$work/one/front.csv" | cut -d, -f6)
awk -v a="$z3" -v b="$z1" 'BEGIN { d = (a - b) / b; if (d < 0) d = -d; exit !(d < 0.005) }' ||
  fail "front Z at 0.3 s: $z3 on 3 ranks, $z1 on 1"
"$kmps" compare "$work/three" "$work/one" --tolerance 1e-5 || fail "the particles differ by more than 1e-5"

"$@" 2 "$kmps" run --restart "$work/three" --set time.end='"0.35 s"' >"$work/restart.log" 2>&1 ||
  { cat "$work/restart.log"; fail "the restart on 2 ranks failed"; }
a=$(ls "$work/three/frames" | wc -l)
[ "$a" -gt "$b" ] || fail "the restart appended no frame"
tail -n 1 "$work/three/steps.csv" | awk -F, '{ exit !($2 > 0.349) }' || fail "the restart did not reach 0.35 s"

set +e
"$@" 5 "$kmps" run "$cases/../tests/mpi/data/narrow_2d.toml" --output-dir "$work/narrow" >"$work/narrow.log" 2>&1
rc=$?
set -e
[ "$rc" -ne 0 ] || fail "5 ranks on the narrow tank were not refused"
n=$(grep -c "MPI ranks cannot be used here" "$work/narrow.log")
[ "$n" -eq 1 ] || { cat "$work/narrow.log"; fail "the refusal was said $n times"; }
[ ! -e "$work/narrow" ] || fail "a refused run created its output directory"
set +e
"$@" 2 "$kmps" bench "$cases/dam_break_2d.toml" --steps 2 >"$work/bench.log" 2>&1
rc=$?
set -e
[ "$rc" -ne 0 ] && grep -q "kmps bench runs on one rank" "$work/bench.log" || fail "kmps bench on ranks not refused"
echo "run_ranks.sh: 3 ranks = 1 rank (Z $z3 / $z1), restart on 2 ranks appended, refusals said once"
