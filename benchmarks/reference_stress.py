"""Stress report of the finite-volume reference: the stress scenarios at meaningful sizes, timed and checked.

    python -m benchmarks.reference_stress            # everything (~2-3 minutes on 2 cores)
    python -m benchmarks.reference_stress --quick    # coarse grids only (a smoke test, ~20 s)
    python -m benchmarks.reference_stress --only thin_2d_5mm,cfl_forced_3   # a few scenarios by name

Writes results/stress/reference_stress.csv (one row per scenario: parameters, grid, wall time, min h, largest
relative volume error over the run, final and peak max speed, largest post-step Courant number, steps, status),
atomically, and records it in results/stress/manifest.json (`make report` then rebuilds results/stress/report.md). Every run is checked: h >= 0, finite, volume + outflow conserved to 1e-12
(relative) at every diagnostics row; 'rest' scenarios must end exactly at rest; 'detect' scenarios must raise
SolverBlowUp. Status is 'ok', 'ok, at rest', 'detected: <the error message>' or 'FAIL: <why>'; the exit status is 1
when any scenario fails.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from unittest import mock

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from benchmarks.study import invocation, record, study_dir  # noqa: E402
VOLUME_TOL = 1e-12

PILE = dict(zeta_deg=15.0, delta_deg=28.0, phi_deg=24.0, H0_m=0.215, R0_m=0.05, t_max=0.95)  # C4
SIM = dict(zeta=35.0, delta=30.0, H0=1.0, R0=1.0, t_max=4.0, friction="downslope", shape="parabola")  # sh1d


def S(name, dim, what, scene=None, ref=None, expect="ok", inject=None):
    """A scenario: scene/ref overrides of the C4 pile (2D) or the similarity scene (1D); expect: ok | rest | detect;
    inject: (kind 'nan' | 'jump', step, (x, y)) corrupts one cell's hu at that step."""
    return dict(name=name, dim=dim, what=what, scene=scene or {}, ref=ref or {}, expect=expect, inject=inject)


SCENARIOS = [
    # ---- 2D (SI units), the C4 pile (H0 = 0.215 m, R0 = 5 cm, phi = 24) unless stated
    S("c4_baseline_5mm", 2, "C4 as in the paper (15/28 deg): the reference's everyday run", ref=dict(dx=0.005),
      expect="rest"),
    S("accelerating_30_5mm", 2, "zeta > delta (30/28): the pile never stops, speeds keep growing",
      dict(zeta_deg=30.0, t_max=0.6), dict(dx=0.005)),
    S("accelerating_35_5mm", 2, "zeta > delta (35/28): faster, the front leaves the domain",
      dict(zeta_deg=35.0, t_max=0.6), dict(dx=0.005)),
    S("frictionless_35_5mm", 2, "delta = 0 on 35 deg: free acceleration g sin(zeta), no Coulomb term at all",
      dict(zeta_deg=35.0, delta_deg=0.0, t_max=0.5), dict(dx=0.005)),
    S("frictionless_flat_5mm", 2, "zeta = delta = phi = 0: pure pressure-driven spreading (dam break in 2D)",
      dict(zeta_deg=0.0, delta_deg=0.0, phi_deg=0.0, t_max=0.3), dict(dx=0.005)),
    S("thin_H0_1e-4_5mm", 2, "H0 = 0.1 mm = 100 h_dry on 35/28: wet/dry logic at every cell",
      dict(zeta_deg=35.0, H0_m=1e-4), dict(dx=0.005)),
    S("thin_H0_1e-4_2.5mm", 2, "the same on a 2.5 mm grid", dict(zeta_deg=35.0, H0_m=1e-4), dict(dx=0.0025)),
    S("tall_H0_1m_5mm", 2, "H0 = 1 m (aspect 20) on 15/28: c = 3 m/s, most of the mass leaves the domain",
      dict(H0_m=1.0, t_max=0.5), dict(dx=0.005)),
    S("tall_H0_3m_frictionless_5mm", 2, "H0 = 3 m, delta = 0 on 30 deg: the fastest flow here",
      dict(zeta_deg=30.0, delta_deg=0.0, H0_m=3.0, t_max=0.2), dict(dx=0.005)),
    S("coarse_5cm", 2, "a 5 cm grid: the pile is 2 cells across", dict(zeta_deg=35.0), dict(dx=0.05)),
    S("fine_2.5mm_35", 2, "a 2.5 mm grid on 35/28", dict(zeta_deg=35.0, t_max=0.3), dict(dx=0.0025)),
    S("cfl_1_5mm", 2, "CFL at its limit (1.0) on 35/28", dict(zeta_deg=35.0, t_max=0.6), dict(dx=0.005, cfl=1.0)),
    S("cfl_1_2.5mm", 2, "CFL 1.0 on a 2.5 mm grid (rim cells overshoot on the first steps)",
      dict(zeta_deg=35.0, t_max=0.2), dict(dx=0.0025, cfl=1.0)),
    S("cfl_1_order1_R15cm_2.5mm", 2, "CFL 1.0, first order, a wide pile (R0 = 15 cm): the largest overshoot found",
      dict(zeta_deg=35.0, delta_deg=0.0, R0_m=0.15, t_max=0.05), dict(dx=0.0025, cfl=1.0, order=1)),
    S("cfl_0.45_order1_R15cm_2.5mm", 2, "the same at the default CFL 0.45",
      dict(zeta_deg=35.0, delta_deg=0.0, R0_m=0.15, t_max=0.05), dict(dx=0.0025, order=1)),
    S("titan2d_like_cfl_1_5mm", 2, "TITAN2D-like preset (k_act/pass, order 1, no clamp) at CFL 1.0 on 35/28",
      dict(zeta_deg=35.0, t_max=0.6), dict(dx=0.005, cfl=1.0, order=1, earth_pressure="active_passive",
                                           stopping="none", sign_dead_zone=0.01)),
    S("rest_c2_5mm", 2, "zeta < delta (15/28, C2): the deposit comes exactly to rest",
      dict(H0_m=0.085, t_max=0.7), dict(dx=0.005), expect="rest"),
    S("rest_25_35_tall_5mm", 2, "zeta < delta (25/35) with a 0.5 m pile: a long run-out, then exactly at rest",
      dict(zeta_deg=25.0, delta_deg=35.0, phi_deg=35.0, H0_m=0.5, t_max=1.5), dict(dx=0.005), expect="rest"),
    S("rest_thin_5mm", 2, "zeta < delta (10/28), H0 = 0.1 mm: held from the start",
      dict(zeta_deg=10.0, H0_m=1e-4, t_max=0.5), dict(dx=0.005), expect="rest"),
    # ---- detection (2D)
    S("cfl_forced_3", 2, "a forced time step 3x the CFL limit (settings built without validation)",
      dict(zeta_deg=35.0, t_max=0.2), dict(dx=0.005, cfl=3.0, diag_dt=1.0, n_snapshots=2), expect="detect"),
    S("nan_injected_step_20", 2, "a NaN injected into hu of one cell at step 20 (a stand-in for a kernel bug)",
      dict(zeta_deg=35.0, t_max=0.3), dict(dx=0.005, wet_box=False), expect="detect", inject=("nan", 20, (0.05, 0.02))),
    S("speed_jump_step_20", 2, "hu x 1e4 in one cell at step 20: finite, but the speeds explode",
      dict(zeta_deg=35.0, t_max=0.3), dict(dx=0.005, wet_box=False), expect="detect",
      inject=("jump", 20, (0.05, 0.02))),
    S("titan2d_like_k_act_negative", 2, "TITAN2D-like with phi = 24, delta = 40: k_act < 0 (c = sqrt(k g h) would be NaN)",
      dict(zeta_deg=10.0, delta_deg=40.0, t_max=0.3), dict(dx=0.005, order=1, earth_pressure="active_passive",
                                                            stopping="none"), expect="detect"),
    # ---- 1D (non-dimensional), the similarity scene (35/30, eps = 0.894, parabola H0 = R0 = 1) unless stated
    S("sim_1d_dx_0.0025", 1, "the 1D verification scene on a fine grid (t = 4)", ref=dict(dx_1d=0.0025)),
    S("sim_1d_cfl_1_mc", 1, "CFL 1.0 with the MC limiter", ref=dict(dx_1d=0.0025, cfl=1.0, limiter="mc")),
    S("dam_break_1d_frictionless", 1, "a box (dam break both ways), zeta = delta = 0, dx = 0.002",
      dict(zeta=0.0, delta=0.0, shape="box", t_max=3.0), dict(dx_1d=0.002)),
    S("frictionless_1d_35", 1, "delta = 0 on 35 deg", dict(delta=0.0, t_max=3.0), dict(dx_1d=0.0025)),
    S("thin_1d_H0_1e-4", 1, "H0 = 1e-4 = 100 h_dry, box, frictionless 30 deg",
      dict(zeta=30.0, delta=0.0, H0=1e-4, shape="box", t_max=3.0), dict(dx_1d=0.0025)),
    S("tall_1d_H0_100", 1, "H0 = 100 (c = 8.6): a violent dam break", dict(H0=100.0, shape="box", t_max=0.5),
      dict(dx_1d=0.0025)),
    S("coarse_1d_dx_0.5", 1, "dx = 0.5: the pile is 4 cells across", ref=dict(dx_1d=0.5)),
    S("rest_1d_local_25_30", 1, "local friction, zeta < delta (25/30): stops exactly (at t = 16.7)",
      dict(zeta=25.0, delta=30.0, friction="local", t_max=20.0, x_max=15.0), dict(dx_1d=0.005, n_snapshots=11),
      expect="rest"),
    S("cfl_forced_1d_1.5", 1, "a forced time step 1.5x the CFL limit", ref=dict(dx_1d=0.01, cfl=1.5, diag_dt=5.0,
                                                                                n_snapshots=2), expect="detect"),
]


# ---------------------------------------------------------------------------------------------------- scenes
def pile_scene(over: dict):
    from avalanche_pinn.scenes.scene2d import build_scene2d

    c = dict(name="stress", kind="pile2d", g_m_s2=9.81, rho_kg_m3=1481.0, x_min=-0.4, x_max=0.8, y_min=-0.4,
             y_max=0.4, **PILE)
    c.update(over)
    return build_scene2d(c)


def scene_1d(over: dict):
    p = dict(SIM, x_min=-8.0, x_max=10.0, eps=0.8942173862677666)
    p.update(over)
    H0, R0 = p["H0"], p["R0"]
    if p["shape"] == "parabola":
        def h0(x):
            return H0 * np.clip(1.0 - (x / R0) ** 2, 0.0, None)
    else:
        def h0(x):
            return H0 * (np.abs(x) < R0) + 0.0 * x
    return SimpleNamespace(zeta=math.radians(p["zeta"]), delta=math.radians(p["delta"]), eps=p["eps"],
                           x_min=p["x_min"], x_max=p["x_max"], t_max=p["t_max"], friction_direction=p["friction"],
                           initial_depth=h0, H0=H0, dimension=1), p


def settings_for(over: dict):
    from avalanche_pinn.reference import ReferenceSettings

    base = dict(progress=False, cache=False, n_snapshots=11)
    base.update(over)
    if base.get("cfl", 0.45) > 1.0:  # a forced, invalid time step: bypass the validation on purpose
        return ReferenceSettings(**base)
    return ReferenceSettings.from_config(base)


def _injector(kind, at_step, xy, grid):
    """Wrap solver2d.explicit_stage: corrupt hu of the cell nearest to xy at the 2nd stage of step `at_step` (the
    scenario runs with wet_box=false, so the stage's box is the whole grid)."""
    from avalanche_pinn.reference import solver2d

    real = solver2d.explicit_stage
    i, j = int(np.argmin(np.abs(grid.x - xy[0]))), int(np.argmin(np.abs(grid.y - xy[1])))
    calls = {"n": 0}

    def stage(*args, **kwargs):
        out = list(real(*args, **kwargs))
        calls["n"] += 1
        if calls["n"] == 2 * at_step:
            hu = out[1].copy()
            hu[i, j] = np.nan if kind == "nan" else hu[i, j] * 1e4
            out[1] = hu
            if out[4] is not None:
                held = out[4].copy()
                held[i, j] = False
                out[4] = held
        return tuple(out)

    return mock.patch.object(solver2d, "explicit_stage", stage), (i, j)


# ---------------------------------------------------------------------------------------------------- one run
def _params_text(sc: dict, p: dict, s) -> str:
    keys = ("cfl", "order", "limiter", "earth_pressure", "stopping")
    d = {k: getattr(s, k) for k in keys}
    if sc["dim"] == 2:
        q = dict(PILE, **sc["scene"])
        head = (f"zeta={q['zeta_deg']:g} delta={q['delta_deg']:g} phi={q['phi_deg']:g} H0={q['H0_m']:g}m "
                f"R0={q['R0_m']:g}m t_max={q['t_max']:g}s dx={s.dx:g}m")
    else:
        head = (f"zeta={p['zeta']:g} delta={p['delta']:g} H0={p['H0']:g} R0={p['R0']:g} {p['shape']} "
                f"{p['friction']} t_max={p['t_max']:g} dx={s.dx_1d:g}")
    return head + " " + " ".join(f"{k}={v}" for k, v in d.items() if not (k in ("earth_pressure", "stopping") and
                                                                          sc["dim"] == 1))


def run_scenario(sc: dict, quick: bool) -> dict:
    from avalanche_pinn.reference.solver1d import solve_1d
    from avalanche_pinn.reference.solver2d import Grid2D, SolverBlowUp, solve_2d

    scene_over = dict(sc["scene"])
    ref_over = dict(sc["ref"])
    if quick:  # a smoke test: cells of at least 1 cm (2D) / 0.01 (1D)
        key = "dx" if sc["dim"] == 2 else "dx_1d"
        ref_over[key] = max(ref_over.get(key, 0.01), 0.01)
    s = settings_for(ref_over)
    if sc["dim"] == 2:
        scene, p = pile_scene(scene_over), None
        grid = Grid2D.for_scene(scene, s.dx)
        grid_txt = f"{grid.nx}x{grid.ny}"
    else:
        scene, p = scene_1d(scene_over)
        grid_txt = str(max(5, int(round((scene.x_max - scene.x_min) / s.dx_1d))))
    row = dict(scenario=sc["name"], dim=sc["dim"], tests=sc["what"], parameters=_params_text(sc, p or {}, s),
               grid=grid_txt, wall_s=float("nan"), steps=0, min_h=float("nan"), max_rel_volume_error=float("nan"),
               outflow_fraction=float("nan"), final_max_speed=float("nan"), peak_max_speed=float("nan"),
               courant_post_max=float("nan"), status="")
    patch = None
    if sc["inject"] is not None:
        kind, at_step, xy = sc["inject"]
        patch, cell = _injector(kind, at_step, xy, grid)
    t0 = time.perf_counter()
    try:
        # the detect scenarios make NaN on purpose: numpy's RuntimeWarnings there are expected noise
        with np.errstate(invalid="ignore" if sc["expect"] == "detect" else "warn"):
            if patch is not None:
                with patch:
                    r = solve_2d(scene, s)
            else:
                r = solve_2d(scene, s) if sc["dim"] == 2 else solve_1d(scene, s)
    except SolverBlowUp as e:
        row["wall_s"] = round(time.perf_counter() - t0, 3)
        row["steps"] = e.step
        row["status"] = ("detected: " if sc["expect"] == "detect" else "FAIL: ") + str(e)
        return row
    except ValueError as e:  # a setting refused before any step (the solver's up-front checks)
        row["wall_s"] = round(time.perf_counter() - t0, 3)
        row["steps"] = 0
        row["status"] = ("detected: refused up front: " if sc["expect"] == "detect" else "FAIL: ") + str(e)
        return row
    except Exception as e:  # noqa: BLE001 - reported, never hidden
        row["wall_s"] = round(time.perf_counter() - t0, 3)
        row["status"] = f"FAIL: {type(e).__name__}: {e}"
        return row
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    st = r.stats
    d = r.diagnostics
    v0 = st["volume_initial_m3"] if sc["dim"] == 2 else st["volume_initial"]
    vol_err = float(np.max(np.abs(d["volume"] + d["outflow"] - v0)) / v0)
    if sc["dim"] == 2:
        speed = np.sqrt(r.u ** 2 + r.v ** 2)
    else:
        speed = np.abs(r.u)
    finite = bool(np.isfinite(r.h).all() and np.isfinite(speed).all())
    row.update(steps=st["steps"], min_h=float(r.h.min()), max_rel_volume_error=vol_err,
               outflow_fraction=float(d["outflow"][-1] / v0), final_max_speed=float(speed[-1].max()),
               peak_max_speed=float(speed.max()), courant_post_max=float(st["courant_post_max"]))
    problems = []
    if not finite:
        problems.append("non-finite output")
    if not r.h.min() >= 0.0:
        problems.append(f"h < 0 (min {r.h.min():.3g})")
    if not vol_err <= VOLUME_TOL:
        problems.append(f"volume error {vol_err:.3g} > {VOLUME_TOL:g}")
    at_rest = bool(np.all(speed[-1] == 0.0) and np.array_equal(r.h[-1], r.h[-2]))
    if sc["expect"] == "rest" and not at_rest:
        problems.append(f"not at rest at t_max (max speed {speed[-1].max():.3g})")
    if sc["expect"] == "detect":
        problems.append("blow-up not detected")
    if problems:
        row["status"] = "FAIL: " + "; ".join(problems)
    else:
        row["status"] = "ok, at rest" if at_rest and sc["expect"] == "rest" else "ok"
    return row


# ---------------------------------------------------------------------------------------------------- output
COLUMNS = ("scenario", "dim", "tests", "parameters", "grid", "wall_s", "steps", "min_h", "max_rel_volume_error",
           "outflow_fraction", "final_max_speed", "peak_max_speed", "courant_post_max", "status")


def machine() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def write_csv(rows: list[dict], path: Path) -> Path:
    import csv
    import io

    from avalanche_pinn.reference.io import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r[k] for k in COLUMNS})
    atomic_write_text(path, buf.getvalue())
    return path


def _g(v, fmt):
    return "—" if isinstance(v, float) and math.isnan(v) else format(v, fmt)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="coarse grids only (a smoke test)")
    ap.add_argument("--only", default="", help="comma-separated scenario names")
    ap.add_argument("--out", help="CSV to write instead of results/stress/reference_stress.csv (no manifest entry)")
    args = ap.parse_args(argv)
    chosen = [s for s in SCENARIOS if not args.only or s["name"] in args.only.split(",")]
    if not chosen:
        ap.error(f"no scenario named {args.only!r}; known: {', '.join(s['name'] for s in SCENARIOS)}")
    load_before = os.getloadavg()[0]
    t_all = time.perf_counter()
    rows = []
    for sc in chosen:
        row = run_scenario(sc, args.quick)
        rows.append(row)
        print(f"{row['scenario']:32s} {row['grid']:>8s} {row['wall_s']:7.2f} s  {row['steps']:6d} steps  "
              f"vol err {_g(row['max_rel_volume_error'], '.1e'):>8s}  Courant {_g(row['courant_post_max'], '.2f'):>5s}"
              f"  {row['status'][:110]}", flush=True)
    total = time.perf_counter() - t_all
    path = write_csv(rows, Path(args.out) if args.out else study_dir("stress") / "reference_stress.csv")
    print(f"wrote {path} ({total:.0f} s; 1-min load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after)")
    if not args.out:
        record(path, "Scenarios", invocation("benchmarks.reference_stress"),
               f"{machine()}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    failed = [r["scenario"] for r in rows if r["status"].startswith("FAIL")]
    if failed:
        print(f"FAILED: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
