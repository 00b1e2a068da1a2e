"""Benchmarks of the finite-volume reference: speed (wet box vs whole domain), grid convergence, C1-C4 areas.

    python -m benchmarks.reference_bench                 # everything (a few minutes on 2 cores)
    python -m benchmarks.reference_bench --what speed    # speed | convergence | areas (comma-separated)
    python -m benchmarks.reference_bench --quick         # coarse grids only (a smoke test, ~30 s)

Writes results/reference/reference_{speed,convergence,areas}.csv (atomically). Every run is a fresh subprocess,
so its peak memory (max RSS) is its own; the machine's load average is recorded beside each timing, because the
numbers are only comparable on an otherwise idle machine.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

if str(ROOT) not in sys.path:  # run as a script (the one-solve subprocesses), benchmarks/ is not on the path
    sys.path.insert(0, str(ROOT))
from benchmarks.study import RESULTS, invocation, record, study_dir  # noqa: E402
TITAN2D_AREA_M2 = {"c1": 0.0965, "c2": 0.1061, "c3": 0.1538, "c4": 0.1579}  # paper, metrics_2d.csv


def _settings(mode: str, **over):
    from omegaconf import OmegaConf

    from avalanche_pinn.reference import ReferenceSettings

    base = OmegaConf.load(ROOT / "conf/reference/default.yaml")
    if mode == "titan2d_like":
        preset = OmegaConf.load(ROOT / "conf/reference/titan2d_like.yaml")
        preset.pop("defaults", None)
        base = OmegaConf.merge(base, preset)
    over.setdefault("progress", False)
    over.setdefault("cache", False)
    return ReferenceSettings.from_config(base, **over)


def _scene(case: str):
    from hydra import compose, initialize_config_dir

    from avalanche_pinn.scenes.scene2d import build_scene2d

    # composed, not read: a case file states only what differs from its base (conf/case/base/)
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return build_scene2d(compose("reference", [f"case={case}"]).case)


def run_one(spec: dict) -> dict:
    """One solve in this process: spec = {case, mode, dx, wet_box, threads[, save]}; returns timings and results."""
    import resource

    import numpy as np

    from avalanche_pinn.reference.solver2d import solve_2d

    scene = _scene(spec["case"])
    s = _settings(spec.get("mode", "unity"), dx=spec["dx"], wet_box=spec.get("wet_box", True),
                  threads=spec.get("threads", 1), n_snapshots=spec.get("n_snapshots", 2))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # imports (numpy, torch via scenes, ...)
    t0 = time.perf_counter()
    r = solve_2d(scene, s)
    wall = time.perf_counter() - t0
    d = r.diagnostics
    out = {
        **spec,
        "wall_s": round(wall, 3),
        "steps": r.stats["steps"],
        "cells_updated": r.stats["cells_updated"],
        "grid": f"{r.grid.nx}x{r.grid.ny}",
        "area_final_m2": float(d["wetted_area"][-1]),
        "outflow_m3": float(r.stats["outflow_m3"]),
        "volume_error_rel": float(r.stats["volume_error_rel"]),
        "mean_speed_peak_m_s": float(d["mean_speed"].max()),
        "t_mean_speed_peak_s": float(d["time"][int(np.argmax(d["mean_speed"]))]),
        "stopped_at_end": bool(r.stats["stationary_at_end"]),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        "rss_before_solve_mb": round(rss0, 1),
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }
    if spec.get("save"):  # every snapshot's depth (time, x, y)
        np.save(spec["save"], r.h)
    return out


def _sub(spec: dict) -> dict:
    p = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", json.dumps(spec)],
                       capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise RuntimeError(f"benchmark run {spec} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _write_csv(name: str, rows: list[dict]) -> Path:
    from avalanche_pinn.reference.io import atomic_write_text

    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys and k != "save"]
    lines = [",".join(keys)] + [",".join(str(r.get(k, "")) for k in keys) for r in rows]
    path = study_dir("reference") / name
    atomic_write_text(path, "\n".join(lines) + "\n")
    record(path, name, invocation("benchmarks.reference_bench"))
    return path


def bench_speed(quick: bool = False) -> list[dict]:
    """C4 to t = 0.95 s: active box vs whole domain at 5 mm (1 and 2 threads), and the active box at 2.5 mm."""
    specs = [dict(case="c4", mode="unity", dx=0.01 if quick else 0.005, wet_box=True, threads=1),
             dict(case="c4", mode="unity", dx=0.01 if quick else 0.005, wet_box=False, threads=1),
             dict(case="c4", mode="unity", dx=0.01 if quick else 0.005, wet_box=True, threads=2)]
    if not quick:
        specs += [dict(case="c4", mode="unity", dx=0.0025, wet_box=True, threads=1)]
    rows = []
    for spec in specs:
        r = _sub(spec)
        print(f"speed: {spec} -> {r['wall_s']} s, {r['steps']} steps, {r['peak_rss_mb']} MB, load {r['load_avg_1min']}",
              flush=True)
        rows.append(r)
    # gain of the wet box over the whole-domain loop, same dx and threads
    for r in rows:
        if r["wet_box"]:
            whole = [q for q in rows if not q["wet_box"] and q["dx"] == r["dx"] and q["threads"] == r["threads"]]
            if whole:
                r["speedup_vs_whole_domain"] = round(whole[0]["wall_s"] / r["wall_s"], 2)
    _write_csv("reference_speed.csv", rows)
    return rows


def bench_convergence(quick: bool = False) -> list[dict]:
    """C4 final deposit at dx = 20, 10, 5 (and 2.5) mm against the finest run (block-averaged onto each grid), and the
    wetted-area IoU against it at the evaluation's snapshot times (the PINN's metric, between two solutions of one
    model: what a score against the reference can mean)."""
    import tempfile

    import numpy as np

    from avalanche_pinn.evaluation.metrics import iou, wetted_mask

    dxs = [0.02, 0.01, 0.005] if quick else [0.02, 0.01, 0.005, 0.0025]
    tmp = Path(tempfile.mkdtemp(prefix="refbench_"))
    runs = []
    for dx in dxs:
        spec = dict(case="c4", mode="unity", dx=dx, wet_box=True, threads=1, save=str(tmp / f"h_{dx}.npy"),
                    n_snapshots=20)  # the reference's default: the 22 times every 2D metric is scored at
        r = _sub(spec)
        r["h"] = np.load(spec["save"])  # (time, x, y) at the evaluation's snapshot times
        runs.append(r)
        print(f"convergence: dx={dx} -> {r['wall_s']} s, area {r['area_final_m2']:.4f} m^2", flush=True)
    fine = runs[-1]
    threshold = _scene("c4").wet_threshold
    rows = []
    for r in runs:
        n_t, nx, ny = r["h"].shape
        f = fine["h"].shape[1] // nx
        fine_here = fine["h"].reshape(n_t, nx, f, ny, f).mean(axis=(2, 4))  # the finest run block-averaged onto this grid
        h, hf = r["h"][-1], fine_here[-1]  # the final deposits
        cell = r["dx"] * r["dx"]
        err = float(np.abs(h - hf).sum() * cell)
        vol = float(hf.sum() * cell)
        # the deposit's thin film: the share of the mass at or below the wet threshold (H0 / 50), which the wetted
        # area and the IoU do not see, and the deepest cell -- a film that shrank with dx would be numerical
        film = float(h[h <= threshold].sum() / h.sum())
        ious = iou(wetted_mask(r["h"], threshold), wetted_mask(fine_here, threshold))
        rows.append({k: r[k] for k in ("case", "mode", "dx", "grid", "wall_s", "steps", "peak_rss_mb", "area_final_m2",
                                       "load_avg_1min")}
                    | {"l1_error_vs_finest_m3": err, "l1_error_rel": err / vol, "finest_dx": fine["dx"],
                       "film_mass_share_final": film, "h_max_final_m": float(h.max()),
                       "iou_mean_vs_finest": float(np.mean(ious)), "iou_final_vs_finest": float(ious[-1]),
                       "n_snapshots": len(ious)})
    _write_csv("reference_convergence.csv", rows)
    return rows


def bench_areas(quick: bool = False) -> list[dict]:
    """C1-C4 final wetted areas (h > H0/50) in both modes against the paper's TITAN2D areas."""
    dx = 0.01 if quick else 0.005
    rows = []
    for mode in ("unity", "titan2d_like"):
        for case in ("c1", "c2", "c3", "c4"):
            r = _sub(dict(case=case, mode=mode, dx=dx, wet_box=True, threads=1))
            ref = TITAN2D_AREA_M2[case]
            r["area_titan2d_m2"] = ref
            r["area_diff_pct"] = round(100.0 * (r["area_final_m2"] - ref) / ref, 1)
            print(f"areas: {case} {mode} dx={dx}: {r['area_final_m2']:.4f} m^2 vs TITAN2D {ref} "
                  f"({r['area_diff_pct']:+.1f} %), {r['wall_s']} s", flush=True)
            rows.append(r)
    _write_csv("reference_areas.csv", rows)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--what", default="speed,convergence,areas")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(json.loads(a.one))))
        return 0
    jobs = {"speed": bench_speed, "convergence": bench_convergence, "areas": bench_areas}
    for what in a.what.split(","):
        if what not in jobs:
            print(f"error: unknown benchmark {what!r}; expected {', '.join(jobs)}", file=sys.stderr)
            return 2
        jobs[what](a.quick)
    print(f"results in {RESULTS / 'reference'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
