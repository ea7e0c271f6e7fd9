#!/usr/bin/env bash
# Pictures, end to end (the ctests pictures_*):
#   pictures.sh runs KMPS CASES OUT                 a 3D dam break (l0 = 0.036 m) and the paper's 2D one to t = 0.3 s
#   pictures.sh render KMPS OUT PYTHON              kmps render on both: PNGs of the requested size whose water differs
#                                                   from the background; bad input; povray's own error; --movie
set -euo pipefail
what=$1
kmps=$2
case "$what" in
runs)
  cases=$3
  out=$4
  rm -rf "$out"
  mkdir -p "$out"
  "$kmps" run "$cases/dam_break_3d.toml" --output-dir "$out/3d" --set particles.spacing='"0.036 m"' \
      --set output.front_band='"0.036 m"' --set time.end='"0.3 s"' --set output.interval='"0.1 s"' >"$out/3d.txt"
  "$kmps" run "$cases/dam_break_2d.toml" --output-dir "$out/2d" --set time.end='"0.3 s"' \
      --set output.interval='"0.05 s"' >"$out/2d.txt"
  grep -q "kmps render" "$out/2d.txt" || { echo "the closing message does not say how to look at the run" >&2; exit 1; }
  echo "pictures: runs ok"
  ;;
render)
  out=$3
  python=$4
  "$kmps" render "$out/3d" --time 0.3 --size 320x180
  "$kmps" render "$out/2d" --time 0.3 --size 640x360
  "$python" - "$out" <<'PY'
import sys
import matplotlib.image as mpimg
import numpy as np
out = sys.argv[1]
for path, size, water in (("3d/render/frame_00003.png", (180, 320), "blue"),
                          ("2d/render/frame_00006.png", (360, 640), "pressure")):
    img = mpimg.imread(out + "/" + path)[:, :, :3]
    assert img.shape[:2] == size, (path, img.shape, size)
    if water == "blue":
        # The water (tinted blue) against the grey background, floor and glass.
        mask = (img[:, :, 2] > img[:, :, 0] + 0.12) & (img[:, :, 2] > img[:, :, 1] + 0.03)
    else:
        # Disks in the colour map's saturated colours against white and grey walls.
        mask = img.max(axis=2) - img.min(axis=2) > 0.3
    background = img[0, 0]
    share = mask.mean()
    differ = np.abs(img[mask].mean(axis=0) - background).max() if mask.any() else 0.0
    print("%s: %dx%d, water %.1f %% of the pixels, mean colour %.2f from the background" %
          (path, size[1], size[0], 100 * share, differ))
    assert share > 0.02 and differ > 0.2, path
PY
  for f in "$out/3d/render/surface_00003.ply" "$out/3d/render/surface_00003.inc" "$out/3d/render/scene.pov"; do
    [ -s "$f" ] || { echo "missing $f" >&2; exit 1; }
  done
  head -c 64 "$out/3d/render/surface_00003.ply" | grep -q "format binary_little_endian 1.0"

  # Bad input: exit 2, one message naming the flag, nothing written.
  expect() { # CODE PATTERN ARGS...
    local code=$1 pattern=$2
    shift 2
    set +e
    msg=$("$@" 2>&1)
    rc=$?
    set -e
    [ "$rc" = "$code" ] || { echo "'$*' exited $rc, expected $code: $msg" >&2; exit 1; }
    echo "$msg" | grep -q -- "$pattern" || { echo "'$*': message lacks '$pattern': $msg" >&2; exit 1; }
  }
  before=$(ls -l --time-style=full-iso "$out/2d/render")
  expect 2 "unknown option '--colour'" "$kmps" render "$out/2d" --colour red
  expect 2 "\-\-frame: 99 is out of range" "$kmps" render "$out/2d" --frame 99
  expect 2 "\-\-time: 5.0000 s is out of range" "$kmps" render "$out/2d" --time 5
  expect 2 "\-\-size" "$kmps" render "$out/2d" --size 100
  expect 2 "not found" "$kmps" render "$out/nowhere"
  expect 2 "\-\-movie needs \-\-all" "$kmps" render "$out/2d" --movie
  [ "$before" = "$(ls -l --time-style=full-iso "$out/2d/render")" ] || { echo "bad input changed the render directory" >&2; exit 1; }
  # No povray on PATH: the package to install, exit 4.
  mkdir -p "$out/empty-path"
  expect 4 "install the Debian package povray" env PATH="$out/empty-path" "$kmps" render "$out/3d" --out "$out/nopov"
  # A broken scene: povray's own error, exit 4 (its "Parse Error" line wraps at 80 columns with the path).
  mkdir -p "$out/broken"
  echo "sphere { <0, 0, 0> 1 pigment { rgb <1, 0, 0> }" >"$out/broken/scene.pov"
  expect 4 "Cannot parse input" "$kmps" render "$out/3d" --out "$out/broken" --size 64x36
  # The movie of the 2D run.
  "$kmps" render "$out/2d" --all --movie --size 320x180 --out "$out/movie" >/dev/null
  [ -s "$out/movie/movie.mp4" ] || { echo "no movie.mp4" >&2; exit 1; }
  echo "pictures: render ok"
  ;;
*)
  echo "usage: pictures.sh runs|render ..." >&2
  exit 2
  ;;
esac
