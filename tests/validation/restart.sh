#!/usr/bin/env bash
# Checkpoint and restart, end to end (the ctest restart):
#   restart.sh KMPS CASES OUT PYTHON
# 1. 200 steps straight, and 110 + restart (appending) + 90, give the same bits (kmps compare --tolerance 0) and
#    the same steps.csv; a restart into a new directory too.
# 2. A restart refuses --set of a key that changes the motion, and a case file beside --restart.
# 3. SIGINT and SIGTERM: the step under way finishes, a frame and the checkpoint are written, exit 130 / 143.
# 4. SIGKILL mid-run: every frame left is readable, the XDMF lists them, and the run goes on from the latest
#    periodic checkpoint into one series.
# 5. An output directory that cannot be written is refused before the run starts.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
kmps=$1
cases=$2
out=$3
python=$4
rm -rf "$out"
mkdir -p "$out"
cd "$out"
export OMP_NUM_THREADS=2
case2d="$cases/dam_break_2d.toml"
quiet() { "$@" >>"$out/log.txt" 2>&1; }
expect_fail() { # CODE MESSAGE COMMAND...: exit code CODE and MESSAGE on stderr
  local code=$1 message=$2
  shift 2
  set +e
  "$@" >"$out/expect.out" 2>"$out/expect.err"
  local got=$?
  set -e
  [ "$got" = "$code" ] || { echo "FAIL: '$*' exited $got, not $code" >&2; cat "$out/expect.err" >&2; exit 1; }
  grep -qF -- "$message" "$out/expect.err" || { echo "FAIL: '$*': no '$message' in:" >&2; cat "$out/expect.err" >&2; exit 1; }
}

# 1. Exact continuation (step 110 is not an output time: the restart starts between frames).
quiet "$kmps" run "$case2d" --steps 200 --output-dir straight
quiet "$kmps" run "$case2d" --steps 110 --output-dir split
cp -r split split_copy
quiet "$kmps" run --restart split --steps 90
"$kmps" compare straight split --tolerance 0 >>"$out/log.txt"
cmp <(cut -d, -f1-8 straight/steps.csv) <(cut -d, -f1-8 split/steps.csv) ||
  { echo "FAIL: steps.csv of the continued run differs" >&2; exit 1; }
cmp <(cut -d, -f1-7 straight/front.csv) <(cut -d, -f1-7 split/front.csv) ||
  { echo "FAIL: front.csv of the continued run differs" >&2; exit 1; }
quiet "$kmps" run --restart split_copy --steps 90 --output-dir elsewhere
"$kmps" compare straight elsewhere --tolerance 0 >>"$out/log.txt"
"$python" "$here/check_xdmf.py" split elsewhere >>"$out/log.txt"
echo "restart: 110 + 90 steps equal 200 to the bit (appended, and into a new directory)"
# A restart with another output.interval writes its frames at the new interval from the checkpoint on.
quiet "$kmps" run --restart split_copy --steps 90 --output-dir finer --set output.interval='"0.005 s"'
"$python" - finer <<'PY' >>"$out/log.txt"
import glob, math, sys
import h5py
times = [float(h5py.File(f, "r").attrs["time"]) for f in sorted(glob.glob(sys.argv[1] + "/frames/*.h5"))]
slots = [math.floor(t / 0.005 * (1 + 1e-12)) for t in times[1:-1]]  # the checkpoint's frame first, the end last
if len(slots) < 5 or any(b != a + 1 for a, b in zip(slots, slots[1:])) or slots[0] != math.floor(times[0] / 0.005) + 1:
    sys.exit(f"FAIL: frames at {times} are not every 0.005 s from the checkpoint on")
print(f"restart: {len(times)} frames every 0.005 s from t = {times[0]:.4f} s")
PY
echo "restart: a restart with another output.interval writes frames at it"

# 2. What a restart refuses.
expect_fail 2 "method.weight" "$kmps" run --restart split --set method.weight=standard
expect_fail 2 "drop" "$kmps" run "$case2d" --restart split
expect_fail 2 "is not a directory" "$kmps" run --restart "$out/log.txt"
mkdir -p empty
expect_fail 2 "no readable checkpoint" "$kmps" run --restart empty

# 3. Signals: a long run stopped at the first progress line.
for sig in INT TERM; do
  code=$([ $sig = INT ] && echo 130 || echo 143)
  rm -rf "sig$sig"
  "$kmps" run "$case2d" --output-dir "sig$sig" --set output.progress_interval=20 >"sig$sig.out" 2>"sig$sig.err" &
  pid=$!
  for _ in $(seq 600); do grep -q "^step" "sig$sig.out" 2>/dev/null && break; sleep 0.05; done
  kill -$sig $pid
  set +e
  wait $pid
  got=$?
  set -e
  [ "$got" = "$code" ] || { echo "FAIL: SIG$sig: exit $got, not $code" >&2; cat "sig$sig.err" >&2; exit 1; }
  grep -q "stopped by SIG$sig" "sig$sig.err" || { echo "FAIL: SIG$sig: no message" >&2; exit 1; }
  [ -s "sig$sig/checkpoint.h5" ] || { echo "FAIL: SIG$sig: no checkpoint" >&2; exit 1; }
  quiet "$kmps" run --restart "sig$sig" --steps 5
done
echo "restart: SIGINT and SIGTERM stop with a frame and a checkpoint (exit 130, 143), and the run goes on"

# 4. SIGKILL with periodic checkpoints every 0.02 s.
rm -rf killed
"$kmps" run "$case2d" --output-dir killed --set output.interval='"0.01 s"' \
    --set output.checkpoint_interval='"0.02 s"' >killed.out 2>&1 &
pid=$!
for _ in $(seq 600); do [ "$(ls killed/checkpoints 2>/dev/null | grep -c '\.h5$')" -ge 2 ] && break; sleep 0.05; done
sleep 0.3
kill -KILL $pid
wait $pid 2>/dev/null || true
[ ! -e killed/checkpoint.h5 ] || { echo "FAIL: a killed run cannot have written its final checkpoint" >&2; exit 1; }
"$python" "$here/check_xdmf.py" killed >>"$out/log.txt"
for f in killed/frames/*.h5; do "$kmps" compare "$f" "$f" --tolerance 0 >/dev/null; done
quiet "$kmps" run --restart killed --steps 20
"$python" "$here/check_xdmf.py" killed >>"$out/log.txt"
ls killed/frames | grep -q part && { echo "FAIL: partial frame files left" >&2; exit 1; }
echo "restart: after SIGKILL every frame reads back, and the run goes on from its latest checkpoint"

# 5. Unwritable output.
expect_fail 2 "cannot be created" "$kmps" run "$case2d" --output-dir /proc/kmps-cannot-write/run
# 6. A disk that fills up mid-run (a 1 MiB tmpfs, where this may mount one): exit 1 naming the file, every frame
#    written before it whole.
mkdir -p full
if mount -t tmpfs -o size=1m tmpfs full 2>/dev/null; then
  set +e
  "$kmps" run "$case2d" --output-dir full/run --set output.interval='"0.002 s"' >full.out 2>full.err
  got=$?
  set -e
  frames=$(ls full/run/frames | grep -c '\.h5$' || true)
  ok=1
  [ "$got" = 1 ] || { echo "FAIL: disk full: exit $got, not 1" >&2; ok=0; }
  grep -q "disk full\|cannot write" full.err || { echo "FAIL: disk full: no message" >&2; cat full.err >&2; ok=0; }
  for f in full/run/frames/*.h5; do "$kmps" compare "$f" "$f" --tolerance 0 >/dev/null || ok=0; done
  ls full/run/frames | grep -q part && { echo "FAIL: disk full: a partial frame left" >&2; ok=0; }
  umount full
  [ $ok = 1 ] || exit 1
  echo "restart: a full disk stops the run with exit 1 ($(head -c 120 full.err)...), $frames frames whole"
else
  echo "restart: disk-full check skipped: cannot mount a small tmpfs here (needs root)"
fi
echo "restart: ok"
