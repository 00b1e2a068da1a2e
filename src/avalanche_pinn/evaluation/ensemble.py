"""Combine finished 2D runs of one scene (seeds of a preset) into an ensemble, scored like a single run.

    python -m avalanche_pinn.evaluation.ensemble RUN_DIR RUN_DIR ... --out DIR
    python -m avalanche_pinn.evaluation.ensemble SWEEP_DIR --out DIR      # every job of a multirun

DIR must be new, empty, or an earlier ensemble of the same members: a folder holding another run's results is
refused (one line, exit 2) unless --force.

Why: seed-to-seed spread of one PINN run (C4: sigma ~ 3.5 IoU points) is as large as the margins we care about. The
ensemble's depth is the members' mean depth, so its volume is the members' mean volume (mass is conserved exactly
when each member conserves it); its velocities are momentum-weighted (sum h u / sum h). `wet_fraction` is the share
of members wetted in each cell (a hazard map's "how many of the runs reach here"), and `h_std` their spread (population standard deviation).

Outputs in DIR (README "Output contract"): fields.npz (x, y, t, h, u, v, h_std, wet_fraction), time_series.csv,
summary.csv, figures/*.png (a single run's, and wet_fraction.png), and metrics.json last (its presence means the rest is complete). metrics.json holds the
ensemble's scalars as a single run's, plus `iou_mean_majority` (the mask wetted by more than half of the members),
the members' own `iou_mean` values and mean, and their summed `train_time_s` (the ensemble's training cost).
"""
from __future__ import annotations

import argparse
import json
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from .. import io
from . import evaluate2d, figures, figures2d, metrics
from .run_folders import FolderRefused, check_ensemble_output, job_dirs

FIELD_KEYS = ("x", "y", "t", "h", "u", "v")


class EnsembleError(ValueError):
    """Members that cannot be combined (missing, failed, different scenes or grids)."""


def combine(members: list[dict[str, np.ndarray]], threshold: float) -> dict[str, np.ndarray]:
    """The ensemble of member fields {h, u, v} (each (nt, nx, ny)) on one grid: mean depth, momentum-weighted
    velocity (zero where every member is dry), the depth's standard deviation and the fraction of wet members."""
    if len(members) < 2:
        raise EnsembleError(f"an ensemble needs at least 2 members, got {len(members)}")
    h = np.stack([m["h"] for m in members])
    h_sum = h.sum(axis=0)
    out = {"h": h.mean(axis=0), "h_std": h.std(axis=0), "wet_fraction": (h > threshold).mean(axis=0)}
    for key in ("u", "v"):
        momentum = sum(m["h"] * m[key] for m in members)
        out[key] = np.divide(momentum, h_sum, out=np.zeros_like(h_sum), where=h_sum > 0)
    return out


def member_dirs(paths: list[str | Path]) -> list[Path]:
    """Run folders from the arguments: a run folder as given, a multirun folder expanded to its jobs."""
    found: list[Path] = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise EnsembleError(f"{p}: no such folder")
        if (p / "fields.npz").is_file() or (p / "metrics.json").is_file():
            found.append(p)
        else:
            jobs = job_dirs(p)
            if not jobs:
                raise EnsembleError(f"{p}: neither a run folder (fields.npz) nor a multirun folder with jobs")
            found.extend(jobs)
    return found


def _check_member(run_dir: Path) -> tuple[dict, dict]:
    """(metrics.json, fields) of a finished 2D run, or an EnsembleError naming what is wrong with it."""
    metrics_path, fields_path = run_dir / "metrics.json", run_dir / "fields.npz"
    if not metrics_path.is_file():
        raise EnsembleError(f"{run_dir}: no metrics.json (unfinished run?)")
    try:
        run_metrics = json.loads(metrics_path.read_text())
    except json.JSONDecodeError as err:
        raise EnsembleError(f"{metrics_path}: not JSON ({err})") from None
    if run_metrics.get("status") != "ok":
        reason = " ".join(str(run_metrics.get("reason", "no reason given")).split())  # one line
        raise EnsembleError(f"{run_dir}: run status {run_metrics.get('status')!r} ({reason})")
    if not fields_path.is_file() or not (run_dir / ".hydra" / "config.yaml").is_file():
        raise EnsembleError(f"{run_dir}: no fields.npz or .hydra/config.yaml")
    try:
        with np.load(fields_path) as data:
            missing = [k for k in FIELD_KEYS if k not in data]
            if missing:
                raise EnsembleError(f"{fields_path}: not a 2D run (missing {', '.join(missing)})")
            fields = {k: data[k] for k in FIELD_KEYS}
        config = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
        reference_key = _reference_key(config)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:  # a truncated npz, an unreadable config
        raise EnsembleError(f"{run_dir}: cannot be read ({type(err).__name__}: {' '.join(str(err).split())})") from None
    for key in ("iou_mean", "rmse_h_global_m"):
        if key not in run_metrics:
            raise EnsembleError(f"{metrics_path}: no {key}")
    return run_metrics, {**fields, "reference_key": reference_key}


def _reference_key(config) -> str:
    """The content hash of the reference a run was scored against (its scene's physics and the solver settings that
    change the solution; not e.g. the progress bar)."""
    from ..reference.api import reference_hash
    from ..reference.settings import ReferenceSettings
    from ..scenes import build_scene

    return reference_hash(build_scene(config.case), ReferenceSettings.from_config(config.reference))


def load_members(run_dirs: list[Path]) -> tuple[list[dict], list[dict]]:
    """Every member's metrics and fields, checked to be finished runs of one case on one grid."""
    if len(run_dirs) < 2:
        raise EnsembleError(f"an ensemble needs at least 2 runs, got {len(run_dirs)}")
    if len(set(p.resolve() for p in run_dirs)) < len(run_dirs):
        raise EnsembleError("a run is listed twice")
    all_metrics, all_fields = [], []
    for run_dir in run_dirs:
        run_metrics, fields = _check_member(run_dir)
        if all_fields:
            first = all_fields[0]
            if run_metrics.get("case") != all_metrics[0].get("case"):
                raise EnsembleError(f"{run_dir}: case {run_metrics.get('case')!r}, the first run's is "
                                    f"{all_metrics[0].get('case')!r}")
            for k in ("x", "y", "t"):
                if fields[k].shape != first[k].shape or not np.allclose(fields[k], first[k]):
                    raise EnsembleError(f"{run_dir}: its {k} grid differs from {run_dirs[0]}'s")
            # one reference scores them all: the scene's physics and the solver settings must be the first run's
            if fields["reference_key"] != first["reference_key"]:
                raise EnsembleError(f"{run_dir}: its reference (scene and solver settings, hash "
                                    f"{fields['reference_key']}) is not {run_dirs[0]}'s ({first['reference_key']})")
        all_metrics.append(run_metrics)
        all_fields.append(fields)
    return all_metrics, all_fields


def evaluate(run_dirs: list[Path], out_dir: Path, draw_figures: bool = True) -> dict:
    """Score the ensemble of `run_dirs` against the scene's reference and write it to `out_dir`; returns metrics."""
    from ..reference.api import load_or_compute
    from ..scenes import build_scene

    member_metrics, member_fields = load_members(run_dirs)  # every check before any work or output
    # an earlier ensemble's metrics.json must not vouch for the files this one is about to overwrite
    (out_dir / "metrics.json").unlink(missing_ok=True)
    cfg = OmegaConf.load(run_dirs[0] / ".hydra" / "config.yaml")
    scene = build_scene(cfg.case)
    reference = load_or_compute(scene, cfg.reference)
    if reference.h.shape != member_fields[0]["h"].shape:
        raise EnsembleError(f"the reference grid {reference.h.shape} is not the runs' {member_fields[0]['h'].shape}")
    threshold = scene.wet_threshold
    pred = combine(member_fields, threshold)
    scalars, series = evaluate2d.compare(pred, reference, scene)
    majority_iou = metrics.iou(pred["wet_fraction"] > 0.5, reference.h > threshold)
    member_iou = [float(m["iou_mean"]) for m in member_metrics]
    scalars.update({
        "iou_mean_majority": metrics.time_mean(majority_iou),
        "n_members": len(run_dirs),
        "members": [str(p) for p in run_dirs],
        "member_iou_mean": member_iou,
        "member_iou_mean_mean": float(np.mean(member_iou)),
        "member_rmse_h_global_m": [float(m["rmse_h_global_m"]) for m in member_metrics],
        "train_time_s_total": float(sum(float(m.get("train_time_s", float("nan"))) for m in member_metrics)),
    })
    series["iou_majority"] = majority_iou
    io.write_npz(out_dir / "fields.npz", x=reference.x, y=reference.y, t=reference.t, **pred)
    io.write_csv(out_dir / "time_series.csv", pd.DataFrame(series))
    io.write_csv(out_dir / "summary.csv", pd.DataFrame([{
        "case": scene.name, "n_members": len(run_dirs), "global_rmse_m": scalars["rmse_h_global_m"],
        "mean_iou_pct": 100 * scalars["iou_mean"], "mean_iou_majority_pct": 100 * scalars["iou_mean_majority"],
        "member_mean_iou_pct": 100 * scalars["member_iou_mean_mean"], "area_excess_pct": scalars["area_excess_pct"],
        "volume_ratio_final": scalars["volume_ratio_final"]}]))
    if draw_figures:
        for name, fig in figures2d.all_figures(scene, reference, pred, series, None, None):
            io.save_figure(out_dir / "figures" / f"{name}.png", fig)
            figures.close(fig)
        fig = figures2d.wet_fraction(scene, reference, pred["wet_fraction"], len(run_dirs))
        io.save_figure(out_dir / "figures" / "wet_fraction.png", fig)
        figures.close(fig)
    io.write_json(out_dir / "metrics.json", {"case": scene.name, "status": "ok", "kind": "ensemble", **scalars})
    return {"case": scene.name, **scalars}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m avalanche_pinn.evaluation.ensemble",
                                     description="Score the ensemble of finished 2D runs of one scene.")
    parser.add_argument("runs", nargs="+", help="run folders, or a multirun folder (all its jobs)")
    parser.add_argument("--out", required=True, help="folder for the ensemble's metrics.json, fields.npz, ...")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--force", action="store_true",
                        help="write into --out even if it holds another run's results (they are overwritten)")
    args = parser.parse_args(argv)
    out_dir = Path(args.out)
    try:
        run_dirs = member_dirs(args.runs)
        if out_dir.resolve() in {p.resolve() for p in run_dirs}:
            raise EnsembleError(f"--out {out_dir} is one of the members")
        check_ensemble_output(out_dir, run_dirs, force=args.force)  # before anything is written
        scalars = evaluate(run_dirs, out_dir, draw_figures=not args.no_figures)
    except (EnsembleError, FolderRefused) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print("\n".join(summary_lines(out_dir, scalars)))
    return 0


def summary_lines(out_dir: Path, scalars: dict) -> list[str]:
    """What the command prints last: the folder, the ensemble's IoU and RMSE beside the paper's bar, the members'
    mean, the figures folder (the shape of a training run's last lines)."""
    from ..scenes.paper_bars import headline

    lines = [f"ensemble folder: {out_dir}",
             f"  {scalars.get('case', '')} ensemble of {scalars['n_members']}: {headline(str(scalars.get('case')), scalars, 2)}",
             f"  members {100 * scalars['member_iou_mean_mean']:.1f} % mean IoU on average; majority mask "
             f"{100 * scalars['iou_mean_majority']:.1f} %"]
    if (out_dir / "figures").is_dir():
        lines.append(f"  figures: {out_dir / 'figures'}/")
    return lines


if __name__ == "__main__":
    sys.exit(main())
