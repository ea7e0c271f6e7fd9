#!/usr/bin/env python3
"""Validation of kmps against experiment and theory: the figures and tables of README.md.

    validate.py front       --kmps BIN --out DIR [--max-rms F]   leading edge vs Martin & Moyce (1952)
    validate.py oscillation --kmps BIN --out DIR [--min-ratio F] probe pressure smoothness per scheme
    validate.py hydrostatic --kmps BIN --out DIR [--max-error F] still water, 2D (and 3D with --3d)
    validate.py stillwater  --kmps BIN --out DIR [--min-gain G] [--max-bottom-sd F] [--max-surface-early V]
                            [--max-still V [--max-still-bottom F]]
                                                                 2D still water to t = 2 s, paper vs stabilised
    validate.py volume      RUN_DIR                              number density and fluid count drift
    validate.py front3d     --kmps BIN --out DIR --figures DIR   the 3D dam break's mid-plane front (long)
    validate.py stillwater3d --kmps BIN --out DIR [--schemes S] [--max-still V] [--max-growth G]
                                                                 3D still water (10 layers) to t = 2 s
    validate.py all         --kmps BIN --out DIR --figures DIR   front, oscillation, hydrostatic (2D and 3D),
                                                                 volume, stillwater and kicked, with PNG plots
    validate.py spread      --kmps BIN --out DIR                 the oscillation metric under small perturbations
    validate.py kicked      --kmps BIN --out DIR [--schemes S] [--t-end T] [--max-kicked V]
                                                                 2D still water kicked with 1 mm/s, to t = T (6 s)

Each check runs kmps itself, prints its figures and exits 1 when a limit is passed. Nothing here is fitted to
the experiment: the only constant applied to it is the gate-release shift stated with the data.
"""
import argparse
import csv
import glob
import math
import os
import subprocess
import sys

# numpy, h5py and matplotlib are Debian's python3-numpy, python3-h5py and python3-matplotlib: an interpreter
# without them (a pyenv or conda python3 first on PATH) gets told what to do instead of a traceback.
try:
    import h5py  # noqa: F401 (used by the checks that read frames)
    import matplotlib  # noqa: F401
    import numpy as np
except ImportError as missing:
    sys.exit("validate.py: %s with %s. Run it with Debian's interpreter, /usr/bin/python3 %s ..., or install "
             "python3-numpy python3-h5py python3-matplotlib (apt-get install)." % (missing, sys.executable,
                                                                                    sys.argv[0]))

HERE = os.path.dirname(os.path.abspath(__file__))
TOP = os.path.dirname(os.path.dirname(HERE))
CASES = os.path.join(TOP, "cases")
DATA = os.path.join(HERE, "..", "data", "martin_moyce_1952_surge_front_n2.csv")

# Martin & Moyce's clock includes the release of the gate; the data's own note gives the shift that published
# comparisons apply to simulated time for it: T_experiment = T_simulation + 0.175. A fixed constant, not fitted.
GATE_SHIFT_T = 0.175

# The three schemes of the paper's Fig. 4 and 8b; everything else (radii, tank, dt) is the case file's.
# (the preset named: the still-water cases run the still-water preset unless told)
SCHEMES = {
    "standard": ["method.preset=paper", "method.weight=standard", "method.source=standard"],
    "log": ["method.preset=paper", "method.weight=log", "method.source=standard"],
    "log+eq7": ["method.preset=paper", "method.weight=log", "method.source=improved"],
}
# Not in the paper: the stabilised preset with the corrected gradient and the options that concern the free
# surface and the walls (README, Still water): beta_s = 0.9 (0.97 puts the second row on the surface at 2.5 l0),
# the wall particles beside the surface on it, no density term in rows with a surface neighbor, the repulsion over
# every neighbor.
SURFACE = ["method.preset=stabilised", "method.gradient=corrected", "method.surface_threshold=0.9",
           "method.wall_surface_distance=1.2", "method.surface_density_term=false", "method.repulsion=all"]
# The nineteenth landing's still-water preset (README, Still water): the stabilised preset with the corrected
# gradient, beta_s = 0.9, the repulsion over every neighbor, shifting at 2 l0 (surface particles not shifted), the
# three hydrostatic options (the surface pressure's normal now with no component into a side wall) and the
# source's number density compatible with the gradient.
STILL = ["method.preset=still_water"]
# The still-water preset before the twenty-sixth landing (the figures of README's earlier tables): the lattice's
# reference density of the compatible source. Since then the preset takes the water's reference (the twenty-fifth
# landing's "still+water").
STILL_LATTICE = STILL + ["method.source_reference=lattice"]
# kmps's stabilised preset (log weight + Eq. 7 at a pressure radius of 2.5 l0, with particle shifting), the surface
# scheme and the still-water preset, compared beside the paper's three.
STABILISED = {"stabilised": ["method.preset=stabilised"], "surface": SURFACE,
              # (dam_break_2d.toml sets the paper's beta_s = 0.97, which would win over the preset's)
              "still": STILL + ["method.surface_threshold=0.9"],
              "still-lattice": STILL_LATTICE + ["method.surface_threshold=0.9"],
              # the stabilised preset with the sub-particle-scale turbulence model (C_s = 0.12, the default)
              "stabilised+sps": ["method.preset=stabilised", "method.turbulence=sps"]}
# Not in the paper, beside the above (validate.py spread and front3d; not in `all`): Tanaka & Masunaga's mixed
# source (the velocity divergence of u* and gamma's density deviation) in place of Eq. 7, in the paper's scheme, the
# stabilised preset (with and without the turbulence model), the still-water preset, and the still-water preset
# with the source's number density the standard one.
MIXED = {"mixed": ["method.preset=paper", "method.source=mixed"],
         "stabilised+mixed": ["method.preset=stabilised", "method.source=mixed"],
         "stabilised+mixed+sps": ["method.preset=stabilised", "method.source=mixed", "method.turbulence=sps"],
         "still+mixed": STILL_LATTICE + ["method.surface_threshold=0.9", "method.source=mixed"],
         "still+mixed+n": STILL_LATTICE + ["method.surface_threshold=0.9", "method.source=mixed",
                                           "method.source_density=standard"]}
# Not in the paper, beside the above (the twenty-fifth landing): the still-water preset of that landing with the
# source's reference density taken from the water (method.source_reference = "water"), alone and with the
# compressibility of MPS-Basic's form at 1e-7 1/Pa on the fluid's rows (method.compressibility_walls = false) and
# on every row; the still-water and the stabilised presets with that compressibility on every row. Every key is
# spelled out, so each scheme is what it was ("still+water" is the preset since the twenty-sixth landing).
ALPHA = 'method.compressibility="1e-7 1/Pa"'
WATER = {"still+water": STILL + ["method.surface_threshold=0.9", "method.source_reference=water",
                                 'method.compressibility="0 1/Pa"'],
         "still+water+alpha": STILL + ["method.surface_threshold=0.9", "method.source_reference=water", ALPHA,
                                       "method.compressibility_walls=false"],
         "still+water+alpha-walls": STILL + ["method.surface_threshold=0.9", "method.source_reference=water", ALPHA,
                                             "method.compressibility_walls=true"],
         "still+alpha": STILL + ["method.surface_threshold=0.9", "method.source_reference=lattice", ALPHA,
                                 "method.compressibility_walls=true"],
         "stabilised+alpha": ["method.preset=stabilised", ALPHA]}
ALL_SCHEMES = {**SCHEMES, **STABILISED, **MIXED, **WATER}
LABELS = {"standard": "standard MPS", "log": "log weight", "log+eq7": "log weight + Eq. 7 (improved)",
          "stabilised": "stabilised preset (not in the paper)", "corrected": "stabilised + corrected gradient",
          "surface": "stabilised + corrected + surface options",
          "hydrostatic": "surface options + shifting options + hydrostatic options",
          "still": "still-water preset (the water's reference density)",
          "still-lattice": "still-water preset before (the lattice's reference)",
          "stabilised+sps": "stabilised preset + SPS turbulence (C_s 0.12)",
          "mixed": "log weight + mixed source (Tanaka & Masunaga)",
          "stabilised+mixed": "stabilised preset + mixed source",
          "stabilised+mixed+sps": "stabilised + mixed source + SPS",
          "still+mixed": "still-water preset + mixed source",
          "still+mixed+n": "still-water + mixed source, standard n",
          "still+water": "still-water preset, the water's reference density",
          "still+water+alpha": "still-water + water's reference + fluid's alpha 1e-7 1/Pa",
          "still+water+alpha-walls": "still-water + water's reference + alpha 1e-7 1/Pa, every row",
          "still+alpha": "still-water preset + alpha 1e-7 1/Pa",
          "stabilised+alpha": "stabilised preset + alpha 1e-7 1/Pa"}


def run_kmps(kmps, case, out, sets, threads=2, args=()):
    cmd = [kmps, "run", case, "--output-dir", out, "--overwrite", *args]
    for s in sets:
        cmd += ["--set", s]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OMP_PROC_BIND="false")
    r = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode == 3:
        # A blow-up is a result too (standard MPS is the fragile one): the series stop at the last good step.
        line = [l for l in r.stdout.splitlines() if "blow-up" in l]
        print(f"note: {os.path.basename(out)}: {line[0] if line else 'blew up'}")
        BLOWUPS[out] = read_csv(os.path.join(out, "steps.csv"))["t"][-1]
    elif r.returncode != 0:
        sys.stderr.write(r.stdout)
        raise SystemExit(f"validate: kmps failed on {case} ({' '.join(sets)})")
    return out


BLOWUPS = {}  # run directory -> time of the last good step


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def experiment():
    rows = [l for l in open(DATA) if l.strip() and not l.startswith("#")]
    data = np.array([[float(v) for v in l.split(",")] for l in rows[1:]])
    return data[:, 0], data[:, 1]


def front_errors(run, column="Z_connected"):
    """Relative error of the simulated front at every experimental point (simulation interpolated in T)."""
    f = read_csv(os.path.join(run, "front.csv"))
    T_exp, Z_exp = experiment()
    Z_sim = np.interp(T_exp - GATE_SHIFT_T, f["T"], f[column])
    rel = (Z_sim - Z_exp) / Z_exp
    return T_exp, Z_exp, Z_sim, rel


# The front is compared up to T = 3.4 (the last experimental point is at 3.33); the pressure histories run to
# t = 1 s, past the impact on the far wall (t = 0.5 s).
T_FRONT = 3.4
T_PRESSURE = 1.0


def dam_break(kmps, out, scheme, t_end):
    sets = ALL_SCHEMES[scheme]
    return run_kmps(kmps, os.path.join(CASES, "dam_break_2d.toml"), os.path.join(out, f"dam_break_2d_{scheme}"),
                    sets + [f'time.end="{t_end:.6f} s"', 'output.interval="0.05 s"'])


def front_time():
    return T_FRONT / math.sqrt(2 * 9.81 / 0.324)


def cmd_front(args, schemes=None, t_end=None):
    schemes = schemes or tuple(args.schemes.split(","))
    ok = True
    results = {}
    for s in schemes:
        run = dam_break(args.kmps, args.out, s, t_end or front_time())
        T, Ze, Zs, rel = front_errors(run)
        rms, worst = math.sqrt(np.mean(rel ** 2)), np.max(np.abs(rel))
        results[s] = (run, rms, worst)
        print(f"front {LABELS[s]:32s} RMS relative error {100 * rms:5.2f} %   largest {100 * worst:5.2f} %"
              f"   (gate shift {GATE_SHIFT_T} in T, {len(T)} points)")
        f = read_csv(os.path.join(run, "front.csv"))
        for Tq in (1.0, 2.0, 3.0):
            print(f"      Z at T = {Tq:.0f}: {np.interp(Tq, f['T'], f['Z_connected']):.3f}"
                  f" (shifted to the experiment's clock: {np.interp(Tq - GATE_SHIFT_T, f['T'], f['Z_connected']):.3f})")
        if args.max_rms is not None and s in args.schemes.split(",") and rms > args.max_rms:
            print(f"FAIL: RMS relative error {100 * rms:.2f} % above {100 * args.max_rms:.1f} %")
            ok = False
    return ok, results


def oscillation(run, probe, t_max=None, window=20, t_min=None):
    """RMS of p(t) minus its centred moving average over `window` steps, over rho g 2a, for t <= t_max (and
    t >= t_min where given: the average is taken over the whole series, the RMS over that part)."""
    series = read_csv(os.path.join(run, "probes.csv"))
    keep = series["t"] <= t_max if t_max is not None else np.ones(len(series["t"]), bool)
    p, t = series[probe][keep], series["t"][keep]
    kernel = np.ones(window) / window
    smooth = np.convolve(p, kernel, mode="same")
    half = window // 2
    core = np.zeros(len(p), bool)
    core[half:len(p) - half] = True  # away from the ends, where the average is truncated
    if t_min is not None:
        core &= t >= t_min
    return math.sqrt(np.mean((p[core] - smooth[core]) ** 2)) / (1000.0 * 9.81 * 2 * 0.324)


def voronoi_area(run, l0, t_from=0.2):
    """The water's area per particle against l0^2, less 1: the mean Voronoi cell of the interior fluid particles
    (cells closed, every vertex within l0 of the particle: the free surface's open cells left out) over the frames
    from t_from on. Every particle stands for l0^2 of water, so a scheme that keeps the volume keeps this at 0.
    None where SciPy (python3-scipy) is missing."""
    try:
        from scipy.spatial import Voronoi
    except ImportError:
        return None
    import h5py

    means = []
    for f in sorted(glob.glob(os.path.join(run, "frames", "*.h5"))):
        h = h5py.File(f, "r")
        if h.attrs["time"] < t_from - 1e-9:
            continue
        x = h["position"][:][:, :2]
        fluid = np.where(h["type"][:] == 0)[0]
        vor = Voronoi(x)
        areas = []
        for i in fluid:
            region = vor.regions[vor.point_region[i]]
            if not region or -1 in region:
                continue
            v = vor.vertices[region]
            if np.max(np.linalg.norm(v - x[i], axis=1)) > l0:
                continue
            areas.append(0.5 * abs(np.dot(v[:, 0], np.roll(v[:, 1], 1)) - np.dot(v[:, 1], np.roll(v[:, 0], 1))))
        means.append(np.mean(areas) / l0 ** 2)
    return float(np.mean(means)) - 1.0


def cmd_spread(args):
    """The oscillation metric's spread: standard MPS, the stabilised and the still-water presets, each at the
    case's Courant number 0.2, at 0.195 and 0.205, and at a CG tolerance of 1e-9; the metric over 0-1 s and over
    the part after the surge's impact on the far wall (from 0.1 s after the wall probe's first pressure), and
    the ratios standard / scheme in the same perturbation, and each run's front (RMS against Martin & Moyce). A
    report, no limit. --schemes other than the default front's (log+eq7) names the schemes beside standard MPS."""
    perturbations = {"courant 0.2": [], "courant 0.195": ["time.courant=0.195"],
                     "courant 0.205": ["time.courant=0.205"], "tolerance 1e-9": ["solver.tolerance=1e-9"]}
    chosen = ("stabilised", "still") if args.schemes == "log+eq7" else tuple(args.schemes.split(","))
    schemes = ("standard",) + tuple(s for s in chosen if s != "standard")
    table, runs = {}, {}
    for s in schemes:
        for name, extra in perturbations.items():
            sets = ALL_SCHEMES[s] + extra
            run = run_kmps(args.kmps, os.path.join(CASES, "dam_break_2d.toml"),
                           os.path.join(args.out, f"spread_{s}_{name.replace(' ', '_')}"),
                           sets + [f'time.end="{T_PRESSURE:.6f} s"', 'output.interval="0.05 s"'])
            series = read_csv(os.path.join(run, "probes.csv"))
            contact = series["t"][series["wall_particle"] != 0.0][0]
            row = {pr: oscillation(run, pr, T_PRESSURE) for pr in ("floor_particle", "wall_particle")}
            row["wall after impact"] = oscillation(run, "wall_particle", T_PRESSURE, t_min=contact + 0.1)
            rel = front_errors(run)[3]
            row["front RMS"] = math.sqrt(np.mean(rel ** 2))
            area = voronoi_area(run, 0.012)
            if area is not None:
                row["area"] = area
            table[(s, name)] = row
            if name == "courant 0.2":
                runs[s] = run
            print(f"spread {LABELS[s]:40s} {name:15s} " + "  ".join(f"{k} {v:.3f}" for k, v in row.items()) +
                  f"  (impact at t = {contact:.4f} s)", flush=True)
    for s in schemes[1:]:
        for k in ("floor_particle", "wall_particle", "wall after impact"):
            ratios = [table[("standard", n)][k] / table[(s, n)][k] for n in perturbations]
            print(f"spread ratio standard / {s} at {k}: " + ", ".join(f"{r:.2f}" for r in ratios) +
                  f" (median {np.median(ratios):.2f})")
        fronts = [100 * table[(s, n)]["front RMS"] for n in perturbations]
        print(f"spread front RMS of {s}: " + ", ".join(f"{f:.2f} %" for f in fronts) +
              f" (median {np.median(fronts):.2f} %)")
    for s in schemes:
        if "area" in table[(s, "courant 0.2")]:
            areas = [100 * table[(s, n)]["area"] for n in perturbations]
            print(f"spread water area per particle of {s} (t >= 0.2 s, against l0^2): " +
                  ", ".join(f"{a:+.2f} %" for a in areas) + f" (median {np.median(areas):+.2f} %)")
    os.makedirs(args.figures, exist_ok=True)
    plot_pressure(runs, os.path.join(args.figures, "pressure_spread_2d.png"))
    if all("area" in row for row in table.values()):
        plot_front_against_area(table, schemes, os.path.join(args.figures, "front_against_area_2d.png"))
    return True, table


def plot_front_against_area(table, schemes, path):
    """Each run of `spread`: its front's RMS error against the water's area per particle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for k, s in enumerate(schemes):
        rows = [row for (scheme, _), row in table.items() if scheme == s]
        ax.plot([100 * r["area"] for r in rows], [100 * r["front RMS"] for r in rows], "os^vDph<>*"[k % 10],
                label=LABELS[s], alpha=0.8)
    ax.axhline(3.0, color="k", lw=0.6, ls="--")
    ax.axvline(0.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("water's area per particle − l0², t ≥ 0.2 s [%]  (interior Voronoi cells)")
    ax.set_ylabel("front RMS error against Martin & Moyce [%]")
    ax.set_title("2D dam break: the front runs ahead where the water expands", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def cmd_oscillation(args, runs=None):
    if runs is None:
        schemes = ("standard", "log+eq7", "stabilised") + (("stabilised+mixed",) if args.min_ratio_mixed else ()) + \
                  (("still",) if args.min_ratio_still else ())
        runs = {s: dam_break(args.kmps, args.out, s, T_PRESSURE) for s in schemes}
    # Schemes are compared over the time they all ran (a blown-up run stops early).
    t_common = min(read_csv(os.path.join(run, "probes.csv"))["t"][-1] for run in runs.values())
    print(f"oscillation measured over 0 <= t <= {t_common:.3f} s")
    table = {}
    for s, run in runs.items():
        table[s] = {pr: oscillation(run, pr, t_common) for pr in ("floor_particle", "wall_particle",
                                                                     "floor_average", "wall_average")}
        note = f"  (to the blow-up at t = {BLOWUPS[run]:.3f} s)" if run in BLOWUPS else ""
        print(f"oscillation {LABELS[s]:32s} " + "  ".join(f"{k} {v:.4f}" for k, v in table[s].items()) + note)
    survivors = {s: run for s, run in runs.items() if run not in BLOWUPS}
    if len(survivors) < len(runs) and len(survivors) > 1:
        t_all = min(read_csv(os.path.join(run, "probes.csv"))["t"][-1] for run in survivors.values())
        print(f"oscillation over 0 <= t <= {t_all:.3f} s for the runs that did not blow up:")
        for s, run in survivors.items():
            values = {pr: oscillation(run, pr, t_all) for pr in ("floor_particle", "wall_particle")}
            print(f"oscillation {LABELS[s]:32s} " + "  ".join(f"{k} {v:.4f}" for k, v in values.items()))
    ok = True
    for scheme, limit in (("log+eq7", args.min_ratio), ("stabilised", args.min_ratio_stabilised),
                          ("stabilised+mixed", args.min_ratio_mixed), ("still", args.min_ratio_still)):
        if "standard" not in table or scheme not in table:
            continue
        for pr in ("floor_particle", "wall_particle"):
            if table["standard"][pr] == 0.0 or table[scheme][pr] == 0.0:
                print(f"oscillation at {pr}: no pressure there before t = {t_common:.3f} s, not compared")
                continue
            ratio = table["standard"][pr] / table[scheme][pr]
            print(f"oscillation ratio standard / {scheme} at {pr}: {ratio:.2f}")
            need = limit[0 if pr == "floor_particle" else 1] if isinstance(limit, list) else limit
            if need is not None and ratio < need:
                print(f"FAIL: {LABELS[scheme]} is not smoother than standard MPS by {need}x at {pr}")
                ok = False
    return ok, table


def hydrostatic(run, depth, l0, t_from, vertical):
    """Time-averaged pressure against rho g (H - y) over the frames after t_from: bottom error (the deepest
    fluid row) and RMS over depth, both relative to rho g H."""
    import h5py

    rows = {}
    for f in sorted(glob.glob(os.path.join(run, "frames", "*.h5"))):
        h = h5py.File(f, "r")
        if h.attrs["time"] < t_from:
            continue
        fluid = h["type"][:] == 0
        y = h["position"][:, vertical][fluid]
        p = h["pressure"][:][fluid]
        ids = h["id"][:][fluid]
        for i, yy, pp in zip(ids, y, p):
            rows.setdefault(i, []).append((yy, pp))
    y = np.array([np.mean([v[0] for v in r]) for r in rows.values()])
    p = np.array([np.mean([v[1] for v in r]) for r in rows.values()])
    rho_g = 1000.0 * 9.81
    exact = rho_g * (depth - y)
    interior = y < depth - 2.5 * l0  # leave out the free-surface rows, where p is set to 0
    bottom = y < y.min() + 0.5 * l0
    bottom_err = (np.mean(p[bottom]) - np.mean(exact[bottom])) / (rho_g * depth)
    rms = math.sqrt(np.mean((p[interior] - exact[interior]) ** 2)) / (rho_g * depth)
    return bottom_err, rms, (y, p)


def cmd_hydrostatic(args):
    ok = True
    cases = [("still_water_2d.toml", 0.3, 0.012, 1, "2D")]
    if args.three_d:
        cases.append(("still_water_3d.toml", 0.2, 0.02, 2, "3D"))
    out = {}
    for case, depth, l0, axis, name in cases:
        run = run_kmps(args.kmps, os.path.join(CASES, case), os.path.join(args.out, case[:-5]),
                       ["method.preset=paper", 'time.end="0.8 s"', 'output.interval="0.02 s"'])
        bottom, rms, profile = hydrostatic(run, depth, l0, 0.3, axis)
        out[name] = (bottom, rms, profile, depth)
        print(f"hydrostatic {name}: bottom error {100 * bottom:+.2f} %, RMS over depth {100 * rms:.2f} % of rho g H"
              f" (time average over 0.3-0.8 s)")
        if args.max_error is not None and (abs(bottom) > args.max_error or rms > args.max_error):
            print(f"FAIL: hydrostatic error above {100 * args.max_error:.1f} %")
            ok = False
    return ok, out


def still_water_series(run, depth, l0, vertical):
    """Per frame (issue 8's definitions, fluid only): time, RMS speed [m/s], bottom pressure error (the fluid
    within 1.5 l0 of the floor against rho g (H - their mean height)), depth profile RMS (y < H - 2.5 l0, over
    rho g H), the free surface's range (highest particle per column of width l0) in l0, and the RMS speed [m/s]
    of the top three rows (y > H - 3 l0) and of the fluid below them (where the motion is)."""
    import h5py

    rho_g = 1000.0 * 9.81
    rows = []
    for f in sorted(glob.glob(os.path.join(run, "frames", "*.h5"))):
        h = h5py.File(f, "r")
        fluid = h["type"][:] == 0
        x = h["position"][:][fluid]
        u = h["velocity"][:][fluid]
        p = h["pressure"][:][fluid]
        y = x[:, vertical]
        near = y < 1.5 * l0
        ref = rho_g * (depth - np.mean(y[near]))
        interior = y < depth - 2.5 * l0
        columns = {}
        keys = np.floor(x[:, 0] / l0).astype(int) if vertical == 1 else (
            np.floor(x[:, 0] / l0).astype(int) * 100000 + np.floor(x[:, 1] / l0).astype(int))
        for k, yy in zip(keys, y):
            columns[k] = max(columns.get(k, -1e30), yy)
        tops = np.array(list(columns.values()))
        speed2 = np.sum(u ** 2, axis=1)
        top = y > depth - 3.0 * l0
        rows.append((h.attrs["time"], math.sqrt(np.mean(speed2)), (np.mean(p[near]) - ref) / ref,
                     math.sqrt(np.mean((p[interior] - rho_g * (depth - y[interior])) ** 2)) / (rho_g * depth),
                     (tops.max() - tops.min()) / l0, math.sqrt(np.mean(speed2[top])) if top.any() else 0.0,
                     math.sqrt(np.mean(speed2[~top])) if (~top).any() else 0.0))
    return np.array(rows[1:])  # frame 0 is the initial state (p = 0)


def still_water_means(r):
    """Of a still_water_series: the frames from t = 0.5 s, and the mean RMS speed over 0.5-1 s and over 1.5-2 s."""
    late = r[r[:, 0] >= 0.5 - 1e-9]
    first = r[(r[:, 0] >= 0.5 - 1e-9) & (r[:, 0] <= 1.0 + 1e-9), 1].mean()
    last = r[(r[:, 0] >= 1.5 - 1e-9) & (r[:, 0] <= 2.0 + 1e-9), 1].mean()
    return late, first, last


# The eighteenth landing's options (tests/validation/HISTORY.md, Still water), on the surface scheme with the fifteenth landing's two
# shifting options: a fluid at rest an exact solution of the step, the free surface's pressure at the water's.
HYDROSTATIC = SURFACE + ["method.shifting_radius=2", "method.shifting_surface=tangential",
                         "method.laplacian=hydrostatic", "method.repulsion_reference=hydrostatic",
                         "method.surface_pressure=hydrostatic"]
STILL_SCHEMES = {"paper": ["method.preset=paper"], "stabilised": ["method.preset=stabilised"],
                 "corrected": ["method.preset=stabilised", "method.gradient=corrected"],
                 "surface": SURFACE, "hydrostatic": HYDROSTATIC, "still-lattice": STILL_LATTICE, "still": STILL}


def cmd_stillwater(args):
    """2D still water (H = 0.3 m, l0 = 0.012 m) to t = 2 s for the paper's scheme, the stabilised preset and the
    stabilised preset with the corrected gradient, the surface scheme, and the surface scheme with the shifting and
    hydrostatic options; --min-gain: the paper's final RMS speed
    over the stabilised one at least this; --max-bottom-sd: the stabilised bottom error's sd over the frames
    t >= 0.5 s at most this; --max-surface-early: the surface scheme's mean RMS speed over 0.5-1 s at most this
    [m/s] (before the instability that starts at the walls has grown); --max-still: the still-water scheme's RMS
    speed at 2 s and its mean over 1.5-2 s at most this [m/s], and --max-still-bottom: its bottom error's mean and
    sd over t >= 0.5 s within this."""
    series = {}
    for name, sets in STILL_SCHEMES.items():
        run = run_kmps(args.kmps, os.path.join(CASES, "still_water_2d.toml"),
                       os.path.join(args.out, f"still_water_2d_{name}"),
                       sets + ['time.end="2 s"', 'output.interval="0.05 s"', "output.surface=false"])
        r = still_water_series(run, 0.3, 0.012, 1)
        series[name] = r
        late, first, last = still_water_means(r)
        growth = f"{last / first:.2f}" if first > 1.0e-6 else "none: at rest"
        print(f"still water 2D {name:11s}: RMS speed at 2 s {1000 * r[-1, 1]:6.1f} mm/s (mean 0.5-1 s {1000 * first:.1f},"
              f" 1.5-2 s {1000 * last:.1f}, growth {growth}); bottom {100 * late[:, 2].mean():+.2f} %"
              f" sd {100 * late[:, 2].std():.2f} %; depth profile {100 * late[:, 3].mean():.2f} % RMS;"
              f" surface range {late[:, 4].mean():.2f} l0 (means over t >= 0.5 s); at 2 s the top three rows"
              f" {1000 * r[-1, 5]:.1f} mm/s, the fluid below them {1000 * r[-1, 6]:.1f}")
    ok = True
    gain = series["paper"][-1, 1] / series["stabilised"][-1, 1]
    print(f"still water 2D: the paper's RMS speed at 2 s over the stabilised one: {gain:.2f}")
    if args.min_gain is not None and gain < args.min_gain:
        print(f"FAIL: the stabilised preset is not {args.min_gain}x stiller than the paper's scheme")
        ok = False
    early = still_water_means(series["surface"])[1]
    if args.max_surface_early is not None and early > args.max_surface_early:
        print(f"FAIL: the surface scheme's RMS speed over 0.5-1 s {1000 * early:.1f} mm/s above"
              f" {1000 * args.max_surface_early:.0f} mm/s")
        ok = False
    r = series["still"]
    late, _, last = still_water_means(r)
    if args.max_still is not None and max(r[-1, 1], last) > args.max_still:
        print(f"FAIL: the still-water scheme's RMS speed at 2 s {1000 * r[-1, 1]:.1f} mm/s or over 1.5-2 s"
              f" {1000 * last:.1f} mm/s above {1000 * args.max_still:.0f} mm/s")
        ok = False
    if args.max_still_bottom is not None and max(abs(late[:, 2].mean()), late[:, 2].std()) > args.max_still_bottom:
        print(f"FAIL: the still-water scheme's bottom error {100 * late[:, 2].mean():+.2f} % sd"
              f" {100 * late[:, 2].std():.2f} % beyond {100 * args.max_still_bottom:.1f} %")
        ok = False
    sd = series["stabilised"][series["stabilised"][:, 0] >= 0.5 - 1e-9, 2].std()
    if args.max_bottom_sd is not None and sd > args.max_bottom_sd:
        print(f"FAIL: the stabilised bottom pressure's sd over frames {100 * sd:.2f} % above {100 * args.max_bottom_sd} %")
        ok = False
    return ok, series


def cmd_stillwater3d(args):
    """3D still water (`still_water_3d.toml`, H = 0.2 m, 10 layers) to t = 2 s for each of --schemes (default the
    still-water preset): the RMS speed at 2 s and its means over
    0.5-1 s and 1.5-2 s, the bottom error. --max-still: the RMS speed at 2 s and over 1.5-2 s at most this [m/s];
    --max-growth: the 1.5-2 s mean over the 0.5-1 s mean at most this."""
    schemes = ("still",) if args.schemes == "log+eq7" else tuple(args.schemes.split(","))
    ok, series = True, {}
    unknown = [name for name in schemes if name not in ALL_SCHEMES]
    if unknown:
        sys.exit(f"validate.py stillwater3d: unknown scheme {', '.join(unknown)} (use {', '.join(ALL_SCHEMES)})")
    for name in schemes:
        run = run_kmps(args.kmps, os.path.join(CASES, "still_water_3d.toml"),
                       os.path.join(args.out, f"still_water_3d_{name}"),
                       ALL_SCHEMES[name] + ['time.end="2 s"', 'output.interval="0.05 s"', "output.surface=false"])
        r = still_water_series(run, 0.2, 0.02, 2)
        series[name] = r
        late, first, last = still_water_means(r)
        # (a tank at rest to roundoff has no growth to speak of: below 1 um/s the ratio is of roundoff)
        growth = last / first if first > 1.0e-6 else 0.0
        print(f"still water 3D {name}: RMS speed at 2 s {1000 * r[-1, 1]:.2f} mm/s (mean 0.5-1 s {1000 * first:.2f},"
              f" 1.5-2 s {1000 * last:.2f}, growth {growth:.2f}); bottom {100 * late[:, 2].mean():+.2f} %"
              f" sd {100 * late[:, 2].std():.2f} % (t >= 0.5 s)")
        if args.max_still is not None and max(r[-1, 1], last) > args.max_still:
            print(f"FAIL: {name}'s RMS speed at 2 s or over 1.5-2 s above {1000 * args.max_still:.0f} mm/s")
            ok = False
        if args.max_growth is not None and growth > args.max_growth:
            print(f"FAIL: {name}'s motion grew {growth:.2f}x from 0.5-1 s to 1.5-2 s (limit {args.max_growth})")
            ok = False
    return ok, series


KICK = 1.0e-3  # [m/s] RMS of the random velocity given to the fluid after the first step


def kicked_still_water(kmps, out, sets, t_end, seed=1):
    """2D still water (`still_water_2d.toml`) one step at rest, then KICK m/s RMS of random velocity (a normal
    sample per component, numpy seed `seed`) written into the checkpoint's fluid velocities, then continued to
    t_end: the still_water_series of the run, the kick's frame included."""
    import h5py

    run_kmps(kmps, os.path.join(CASES, "still_water_2d.toml"), out,
             sets + ['output.interval="0.05 s"', "output.surface=false"], args=("--steps", "1"))
    with h5py.File(os.path.join(out, "checkpoint.h5"), "r+") as f:
        fluid = f["type"][:] == 0
        u = f["velocity"][:]
        rng = np.random.default_rng(seed)
        kick = rng.normal(0.0, KICK / math.sqrt(2.0), (len(u), 2))
        u[fluid, 0], u[fluid, 1], u[fluid, 2] = kick[fluid, 0], kick[fluid, 1], 0.0
        f["velocity"][:] = u
    env = dict(os.environ, OMP_NUM_THREADS="2", OMP_PROC_BIND="false")
    r = subprocess.run([kmps, "run", "--restart", out, "--set", f'time.end="{t_end} s"'], env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode not in (0, 3):
        sys.stderr.write(r.stdout)
        raise SystemExit(f"validate: kmps failed continuing {out}")
    return still_water_series(out, 0.3, 0.012, 1)


def cmd_kicked(args):
    """2D still water kicked off rest with KICK m/s RMS (README, Still water) for each of --schemes (default the
    still-water preset and the preset before), to --t-end (default 6 s): the RMS speed every 0.5 s, the issue's
    growth (1.5-2 s over 0.5-1 s) and the first time it passes 10 times the kick; --max-kicked: the RMS speed at
    2 s at most this [m/s]. The figure still_water_kicked_2d.png goes to --figures with `all`'s others."""
    schemes = ("still", "still-lattice") if args.schemes == "log+eq7" else tuple(args.schemes.split(","))
    ok, series = True, {}
    for name in schemes:
        r = kicked_still_water(args.kmps, os.path.join(args.out, f"kicked_2d_{name}"), ALL_SCHEMES[name],
                               args.t_end)
        series[name] = r
        _, first, last = still_water_means(r)
        marks = " ".join(f"{t:.1f}: {1000 * v:.2f}" for t, v in zip(r[:, 0], r[:, 1])
                         if abs(t * 2 - round(t * 2)) < 0.02 and t > 0.25)
        above = r[r[:, 1] > 10 * KICK, 0]
        when = f"above {10 * KICK * 1000:.0f} mm/s from t = {above[0]:.2f} s" if len(above) else \
            f"below {10 * KICK * 1000:.0f} mm/s to t = {r[-1, 0]:.2f} s"
        print(f"kicked still water 2D {name}: RMS speed [mm/s] at t = {marks}; growth 0.5-1 -> 1.5-2 s "
              f"{last / first:.2f}; {when}")
        kicked = r[1:, 1]  # the continued run's frames (the first is the step before the kick)
        if len(kicked) == 0 or kicked[0] < 0.5 * KICK:  # (a kick that did not take would pass any limit)
            print(f"FAIL: {name}: the first frame after the kick moves at "
                  f"{1000 * (kicked[0] if len(kicked) else 0.0):.2f} mm/s, not about {1000 * KICK:.0f}")
            ok = False
        at2 = np.interp(2.0, r[:, 0], r[:, 1])
        if args.max_kicked is not None and at2 > args.max_kicked:
            print(f"FAIL: {name}'s kicked RMS speed at 2 s {1000 * at2:.2f} mm/s above {1000 * args.max_kicked:.1f}")
            ok = False
    os.makedirs(args.figures, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in series.items():
        after = r[:, 0] > 0.01  # from the kick on (the first frame is the state before it)
        ax.plot(r[after, 0], 1000 * r[after, 1], label=LABELS.get(name, name))
    ax.axhline(10, color="k", ls=":", lw=0.8, label="goal 10 mm/s")
    ax.axhline(1000 * KICK, color="k", ls="--", lw=0.6, label="the kick, 1 mm/s")
    ax.set_yscale("log")
    ax.set_ylim(0.1, 100)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("RMS fluid speed [mm/s]")
    ax.set_title("2D still water kicked with 1 mm/s RMS after the first step", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(args.figures, "still_water_kicked_2d.png"), dpi=100)
    return ok, series


def plot_still_water(series, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for name, r in series.items():
        axes[0].plot(r[:, 0], 1000 * r[:, 1], label=LABELS.get(name, "paper (log + Eq. 7)"))
        axes[1].plot(r[:, 0], 100 * r[:, 2], label=LABELS.get(name, "paper (log + Eq. 7)"))
    axes[0].axhline(10, color="k", ls=":", lw=0.8, label="goal 10 mm/s")
    axes[0].set_yscale("log")
    axes[0].set_ylim(bottom=1e-3)
    at_rest = [name for name, r in series.items() if np.max(r[:, 1]) < 1e-6]
    for k, name in enumerate(at_rest):  # a scheme at rest to roundoff lies below the axis: say so on it
        r = series[name]
        axes[0].annotate(f"{LABELS.get(name, name)}: below {1000 * np.max(r[:, 1]):.0e} mm/s throughout",
                         (0.02, 0.04 + 0.06 * k), xycoords="axes fraction", fontsize=8, color="tab:brown")
    axes[0].set_ylabel("RMS fluid speed [mm/s]")
    axes[1].set_ylabel("bottom pressure error [%]")
    axes[1].set_ylim(-60, 60)
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.suptitle("2D still water, H = 0.3 m, l0 = 0.012 m")
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    fig.savefig(path, dpi=100)


def volume(run, n0):
    import h5py

    lines = []
    for f in sorted(glob.glob(os.path.join(run, "frames", "*.h5"))):
        h = h5py.File(f, "r")
        fluid = h["type"][:] == 0
        n = h["number_density"][:][fluid] / n0
        interior = n >= 0.97
        lines.append((h.attrs["time"], int(fluid.sum()), float(np.mean(n[interior]))))
    return lines


def cmd_volume(args):
    n0 = 4.158883083359672  # log weight, 2D, re = 2 l0 (the pressure radius)
    lines = volume(args.run, n0)
    for t, count, mean in lines:
        print(f"t = {t:.3f} s  fluid particles {count}  mean n/n0 (interior) {mean:.4f}")
    return True, lines


def plot_front(runs, path, title="2D dam break: leading edge"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    T_exp, Z_exp = experiment()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for s, (run, rms, worst) in runs.items():
        f = read_csv(os.path.join(run, "front.csv"))
        ax.plot(f["T"] + GATE_SHIFT_T, f["Z_connected"], label=f"{LABELS[s]} (RMS {100 * rms:.1f} %)")
    ax.plot(T_exp, Z_exp, "ko", label="Martin & Moyce (1952), n² = 2")
    ax.set_xlabel("T = t √(2g/a)  (simulation shifted by +0.175 for the gate)")
    ax.set_ylabel("Z = z / a")
    ax.set_xlim(0, 3.5)
    ax.set_ylim(1, 4.5)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_pressure(runs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.6 * len(runs)), sharex=True, squeeze=False)
    for row, (s, run) in enumerate(runs.items()):
        p = read_csv(os.path.join(run, "probes.csv"))
        for col, probe in enumerate(("floor_particle", "wall_particle")):
            ax = axes[row][col]
            ax.plot(p["t"], p[probe] / 1000.0, lw=0.7)
            note = f" (blew up at t = {BLOWUPS[run]:.3f} s)" if run in BLOWUPS else ""
            ax.set_title(f"{LABELS[s]}: {probe.replace('_particle', '')} particle{note}", fontsize=9)
            ax.set_ylabel("p [kPa]")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_hydrostatic(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(out), figsize=(5 * len(out), 4.5), squeeze=False)
    for ax, (name, (bottom, rms, (y, p), depth)) in zip(axes[0], out.items()):
        ax.plot(p / 1000.0, y, ".", ms=3, label="kmps (time average)")
        yy = np.linspace(0, depth, 10)
        ax.plot(1000 * 9.81 * (depth - yy) / 1000.0, yy, "k-", label="ρ g (H − y)")
        ax.set_xlabel("p [kPa]")
        ax.set_ylabel("height [m]")
        ax.set_title(f"{name} still water: bottom {100 * bottom:+.2f} %, RMS {100 * rms:.2f} %")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def cmd_front3d(args):
    """The 3D dam break (89,168 particles) to T = 3.4, for each of --schemes (default the paper's improved scheme);
    the front of the fluid within one spacing of the mid-plane."""
    results = {}
    for s in args.schemes.split(","):
        sets = ALL_SCHEMES[s]
        name = "dam_break_3d" if s == "log+eq7" else f"dam_break_3d_{s}"
        run = run_kmps(args.kmps, os.path.join(CASES, "dam_break_3d.toml"), os.path.join(args.out, name),
                       sets + [f'time.end="{front_time():.6f} s"', 'output.interval="0.05 s"'])
        T, Ze, Zs, rel = front_errors(run)
        rms, worst = math.sqrt(np.mean(rel ** 2)), np.max(np.abs(rel))
        results[s] = (run, rms, worst)
        print(f"front 3D (mid-plane) {LABELS[s]:44s} RMS relative error {100 * rms:5.2f} %   largest"
              f" {100 * worst:5.2f} %   (gate shift {GATE_SHIFT_T} in T, {len(T)} points)")
    os.makedirs(args.figures, exist_ok=True)
    plot_front(results, os.path.join(args.figures, "front_3d.png"), "3D dam break (mid-plane)")
    return True, results


def cmd_all(args):
    os.makedirs(args.figures, exist_ok=True)
    ok_f, fronts = cmd_front(args, schemes=tuple(SCHEMES) + tuple(STABILISED), t_end=T_PRESSURE)
    plot_front(fronts, os.path.join(args.figures, "front_2d.png"))
    runs = {s: fronts[s][0] for s in fronts}
    ok_o, _ = cmd_oscillation(args, runs)
    plot_pressure(runs, os.path.join(args.figures, "pressure_2d.png"))
    args.three_d = True
    ok_h, hydro = cmd_hydrostatic(args)
    plot_hydrostatic(hydro, os.path.join(args.figures, "hydrostatic.png"))
    args.run = runs["log+eq7"]
    cmd_volume(args)
    ok_s, still = cmd_stillwater(args)
    plot_still_water(still, os.path.join(args.figures, "still_water_2d.png"))
    args.schemes = "log+eq7"  # (kicked's default schemes)
    ok_k, _ = cmd_kicked(args)
    return ok_f and ok_o and ok_h and ok_s and ok_k, None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["front", "oscillation", "hydrostatic", "stillwater", "volume", "all",
                                        "front3d", "spread", "stillwater3d", "kicked"])
    ap.add_argument("run", nargs="?", help="run directory (volume)")
    ap.add_argument("--kmps", default=os.path.join(TOP, "build", "bin", "kmps"))
    ap.add_argument("--out", default=os.path.join(TOP, "output", "validation"))
    ap.add_argument("--figures", default=os.path.join(HERE, "figures"))
    ap.add_argument("--max-rms", type=float, default=None)
    ap.add_argument("--min-ratio", type=float, default=None)
    ap.add_argument("--max-error", type=float, default=None)
    ap.add_argument("--schemes", default="log+eq7", help="front: comma-separated schemes (" +
                    ", ".join(ALL_SCHEMES) + ")")
    ap.add_argument("--min-ratio-stabilised", type=float, default=None)
    ap.add_argument("--min-ratio-mixed", type=float, nargs=2, default=None, metavar=("FLOOR", "WALL"),
                    help="oscillation: also run the stabilised preset with the mixed source and require these "
                         "ratios standard / it at the floor and wall particles")
    ap.add_argument("--min-ratio-still", type=float, nargs=2, default=None, metavar=("FLOOR", "WALL"),
                    help="oscillation: also run the still-water preset and require these ratios standard / it at "
                         "the floor and wall particles")
    ap.add_argument("--min-gain", type=float, default=None)
    ap.add_argument("--max-surface-early", type=float, default=None)
    ap.add_argument("--max-still", type=float, default=None)
    ap.add_argument("--t-end", type=float, default=6.0, help="kicked: the end of the runs [s]")
    ap.add_argument("--max-kicked", type=float, default=None)
    ap.add_argument("--max-still-bottom", type=float, default=None)
    ap.add_argument("--max-bottom-sd", type=float, default=None)
    ap.add_argument("--max-growth", type=float, default=None)
    ap.add_argument("--3d", dest="three_d", action="store_true")
    args = ap.parse_args()
    ok, _ = {"front": cmd_front, "oscillation": cmd_oscillation, "hydrostatic": cmd_hydrostatic,
             "stillwater": cmd_stillwater, "volume": cmd_volume, "all": cmd_all,
             "front3d": cmd_front3d, "spread": cmd_spread, "stillwater3d": cmd_stillwater3d,
             "kicked": cmd_kicked}[args.command](args)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
