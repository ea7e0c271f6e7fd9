#!/usr/bin/env bash
# kmps-stability on a small still tank (8 x 6 fluid particles, 2D): at rest without gravity nothing presses on the
# particles, and a shear of the lattice leaves every n unchanged, so no mode may grow: the largest |lambda| of the
# step's Jacobian is 1 (to 1e-6; the stabilised preset with the corrected gradient, without shifting and with
# shifting at method.shifting_radius = 2: at the preset's 2.5 l0 the shifting itself moves the lattice's shear away
# from the sites, |lambda| = 1.0013 here). With gravity the scheme's leading mode grows (README, Still water):
# printed, not checked. Without gravity again, with the surface options (no density term in the rows beside the
# surface, beta_s = 0.9, the repulsion over every neighbor): the paper's source of n lets a mode grow there
# (|lambda| = 1.00045 here), method.source_density = "compatible", whose response to the positions is the
# transpose of the gradient, does not (1 to 1e-6).
set -euo pipefail
tool=$1
out=$2
rm -rf "$out"
mkdir -p "$out"
cat >"$out/tank.toml" <<'TOML'
title = "small still tank"
dimension = 2
[particles]
spacing = "0.012 m"
[fluid]
density = "1000 kg/m^3"
viscosity = "1.0e-6 m^2/s"
gravity = ["0 m/s^2", "-9.81 m/s^2"]
[time]
end = "1 s"
dt_max = "1.0e-3 s"
[tank]
size = ["0.096 m", "0.12 m"]
[[water]]
min = ["0 m", "0 m"]
max = ["0.096 m", "0.072 m"]
[output]
interval = "0.1 s"
TOML
scheme=(--set method.preset=stabilised --set method.gradient=corrected --set solver.tolerance=1e-12 --modes 1)
no_gravity='fluid.gravity=["0 m/s^2", "0 m/s^2"]'
"$tool" "$out/tank.toml" "${scheme[@]}" >"$out/gravity.txt"
cat "$out/gravity.txt"
for shifting in 0 0.03; do
    "$tool" "$out/tank.toml" "${scheme[@]}" --set "$no_gravity" --set method.shifting=$shifting \
        --set method.shifting_radius=2 >"$out/no_gravity_$shifting.txt"
    largest=$(awk '/largest \|lambda\|/ { getline; print $5; exit }' "$out/no_gravity_$shifting.txt")
    echo "largest |lambda| without gravity, shifting $shifting at 2 l0: $largest"
    awk -v l="$largest" 'BEGIN { exit !(l != "" && l <= 1.000001 && l >= 0.999999) }' || {
        echo "FAIL: the still tank without gravity has a mode with |lambda| = $largest" >&2
        cat "$out/no_gravity_$shifting.txt" >&2
        exit 1
    }
done
surface=(--set method.surface_density_term=false --set method.surface_threshold=0.9 --set method.repulsion=all
         --set method.shifting=0 --set "$no_gravity")
for source in standard compatible; do
    "$tool" "$out/tank.toml" "${scheme[@]}" "${surface[@]}" --set method.source_density=$source >"$out/surface_$source.txt"
    largest=$(awk '/largest \|lambda\|/ { getline; print $5; exit }' "$out/surface_$source.txt")
    echo "largest |lambda| without gravity, surface options, source density $source: $largest"
    if [ "$source" = standard ]; then
        ok=$(awk -v l="$largest" 'BEGIN { print (l != "" && l > 1.0001) }')
    else
        ok=$(awk -v l="$largest" 'BEGIN { print (l != "" && l <= 1.000001 && l >= 0.999999) }')
    fi
    [ "$ok" = 1 ] || {
        echo "FAIL: source density $source, without gravity: |lambda| = $largest" >&2
        cat "$out/surface_$source.txt" >&2
        exit 1
    }
done
