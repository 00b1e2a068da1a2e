"""Sweep aggregation: one table and the study figures from a finished (or aborted) Hydra multirun.

    python -m avalanche_pinn.report multirun/<date>/<time> [--no-figures]

reads every job folder of the sweep (``<job>/metrics.json`` and ``<job>/.hydra/overrides.yaml``) and writes, in the
sweep folder:

- ``summary.csv``: one row per job: ``job``, ``status`` (``ok`` | ``failed`` | ``missing``), ``reason``, one column
  per override key (``model.width``, ``case``, ``seed``, ...), the ``study.*`` keys of the job's config (presets that
  vary one hyperparameter at a time record ``study.axis``/``study.value``), then every metric of ``metrics.json``.
  A job whose run failed keeps its row (``status: failed`` and the reason); a job folder without ``metrics.json``
  (crash, config error, still running) and a job the sweep planned but never launched (an aborted basic-launcher
  sweep) are rows with ``status: missing``. Nothing is dropped.
- ``summary_by_setting.csv``: mean, std and count of each metric over seeds, per setting of the other swept keys.
- ``selected.csv`` (when seeds are swept and the jobs report ``holdout_loss``): per setting, the seed whose final
  network has the lowest training objective on the fixed held-out points (pipeline.holdout_loss: physics, boundary,
  volume and data terms, no reference), its metrics, the number of restarts and their summed training time (the
  cost of the selected result). Ranked by the physics alone, nothing in the choice looks at the answer; a ranking,
  not a guarantee (on C4 without data it correlates weakly with the IoU: results/data_free/).
- ``ensemble/`` (when only seeds are swept and every job is a finished 2D run): the jobs' ensemble, scored as one
  run (avalanche_pinn.evaluation.ensemble: mean depth, ``metrics.json`` with ``iou_mean_majority``, ``fields.npz``
  with ``wet_fraction``).
- ``figures/*.png``: ``sensitivity*.png`` (error mean +- std and wall time against each swept value, one row per
  swept key: the layout of the paper's Appendix A), ``rmse_vs_N.png`` (when ``data.obs_per_profile`` is swept: the
  minimum-data study), ``seed_spread.png`` and ``profiles_across_seeds.png`` (when seeds are swept: repeatability).

:class:`AggregateSweep` is the Hydra callback (registered in ``conf/hydra/default.yaml``) that runs the same
:func:`aggregate` when a multirun ends -- and also when it aborts (a job that calls ``sys.exit`` or raises stops
Hydra's basic launcher before ``on_multirun_end``; an ``atexit`` hook then aggregates what exists).

Heavy imports (pandas, matplotlib) happen inside the functions: Hydra instantiates the callback for every run.
"""
from __future__ import annotations

import atexit
import json
import logging
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

from .evaluation.run_folders import ENSEMBLE, _job_sort_key, is_run_dir, job_dirs

log = logging.getLogger(__name__)

SUMMARY = "summary.csv"
BY_SETTING = "summary_by_setting.csv"
SELECTED = "selected.csv"
SELECT_BY = "holdout_loss"
FIGURES = "figures"
SEED_KEY = "seed"
N_KEY = "data.obs_per_profile"
# metrics drawn as errors (whichever a sweep's jobs report) and as cost
# (1D: the u error on the exact support, not rmse_u_mean over the whole grid, whose dry part the README says to ignore)
ERROR_METRICS = ("rmse_h_mean", "rmse_u_wet_mean", "rmse_h_global_m", "iou_mean")
TIME_METRIC = "wall_time_s"
# bookkeeping columns: never "swept keys"
META_COLUMNS = ("job", "status", "reason", "job_dir")


# ---------------------------------------------------------------------------------------------------- collecting
def parse_override(text: str) -> tuple[str, Any]:
    """``"model.width=16"`` -> ``("model.width", 16)``; ``"+experiment/hp_1d=lr"`` -> ``("experiment/hp_1d", "lr")``."""
    try:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        override = OverridesParser.create().parse_override(text)
        key = override.key_or_group + (f"@{override.package}" if override.package else "")
        value = override.value()
        if override.is_delete():
            value = None
        return key, value if isinstance(value, (int, float, str, bool, type(None))) else str(override.get_value_element_as_str())
    except Exception:  # noqa: BLE001 -- unusual syntax: keep the raw text rather than lose the job
        key, _, value = text.partition("=")
        return key.lstrip("+~"), value


def _read_yaml_list(path: Path) -> list[str]:
    from omegaconf import OmegaConf

    try:
        return [str(x) for x in OmegaConf.to_container(OmegaConf.load(path))]
    except Exception:  # noqa: BLE001
        return []


def planned_jobs(sweep_dir: Path) -> list[list[str]] | int | None:
    """What the sweep meant to run, from ``multirun.yaml``: the override lists of a basic-sweeper grid (job number =
    index), a trial count for other sweepers (optuna's ``n_trials``), or None when it cannot be told."""
    from omegaconf import OmegaConf

    path = Path(sweep_dir) / "multirun.yaml"
    try:
        if path.is_file():
            cfg = OmegaConf.load(path)
        else:  # only the basic sweeper writes multirun.yaml; others: a job's own config + hydra config
            jobs = job_dirs(Path(sweep_dir)) if Path(sweep_dir).is_dir() else []
            first = next((j / ".hydra" for j in jobs if (j / ".hydra" / "hydra.yaml").is_file()), None)
            if first is None:
                return None
            cfg = OmegaConf.merge(OmegaConf.load(first / "config.yaml"), OmegaConf.load(first / "hydra.yaml"))
        sweeper = cfg.hydra.sweeper
        target = str(sweeper.get("_target_", ""))
        if not target.endswith("BasicSweeper"):
            n = sweeper.get("n_trials")
            return int(n) if n is not None else None
        if not path.is_file():
            return None
        params = sweeper.get("params") or {}
        texts = [f"{k}={v}" for k, v in params.items()]
        texts += [str(x) for x in cfg.hydra.overrides.task]
        return expand_grid(texts)
    except Exception as err:  # noqa: BLE001 -- a glob sweep or an unresolvable value: unknown, not fatal
        log.debug("cannot expand the planned jobs of %s: %s", sweep_dir, err)
        return None


def expand_grid(texts: list[str]) -> list[list[str]]:
    """The jobs of a basic-sweeper grid, in its order (the cartesian product of the overrides' values, later keys
    varying fastest; a key given twice keeps its last value, at its first place), from Hydra's public override
    parser alone."""
    import itertools

    from hydra.core.override_parser.overrides_parser import OverridesParser

    lists: dict[str, list[str]] = {}
    for override in OverridesParser.create().parse_overrides(texts):
        key = override.get_key_element()
        if override.is_sweep_override():
            if not override.is_discrete_sweep():
                raise ValueError(f"{key}: not a discrete sweep (range or interval)")
            lists[key] = [f"{key}={value}" for value in override.sweep_string_iterator()]
        else:
            lists[key] = [f"{key}={override.get_value_element_as_str()}"]
    return [list(job) for job in itertools.product(*lists.values())]


def _study_keys(job_dir: Path) -> dict[str, Any]:
    """The resolved ``study`` node of a job's config (presets record the varied axis and its value there)."""
    from omegaconf import OmegaConf

    path = job_dir / ".hydra" / "config.yaml"
    if not path.is_file():
        return {}
    try:
        cfg = OmegaConf.load(path)
        node = OmegaConf.select(cfg, "study")
        if node is None:
            return {}
        study = OmegaConf.to_container(node, resolve=True)
        return {f"study.{k}": v for k, v in study.items() if not isinstance(v, (dict, list))}
    except Exception:  # noqa: BLE001
        return {}


def _row_from_overrides(overrides: list[str]) -> dict[str, Any]:
    return dict(parse_override(o) for o in overrides)


def collect(sweep_dir: str | Path):
    """One pandas row per job (planned, started or finished): see the module docstring for the columns."""
    import pandas as pd

    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"{sweep_dir}: no such sweep folder")
    rows = []
    seen = set()
    for job_dir in job_dirs(sweep_dir):
        seen.add(job_dir.name)
        row = {"job": job_dir.name, "job_dir": job_dir.name}
        row.update(_row_from_overrides(_read_yaml_list(job_dir / ".hydra" / "overrides.yaml")))
        row.update(_study_keys(job_dir))
        metrics_path = job_dir / "metrics.json"
        if metrics_path.is_file():
            try:
                metrics = json.loads(metrics_path.read_text())
            except (OSError, ValueError) as err:
                metrics = {"status": "failed", "reason": f"unreadable metrics.json: {err}"}
            status = metrics.pop("status", "failed")
            reason = metrics.pop("reason", None)
            row.update({"status": "ok" if status == "ok" else "failed", "reason": reason})
            for k, v in metrics.items():  # an override of the same name (e.g. case) keeps its column
                if not isinstance(v, (dict, list)):
                    row.setdefault(k, v)
        else:
            row.update({"status": "missing",
                        "reason": "no metrics.json (the job crashed, had a config error, or is still running)"})
        rows.append(row)
    # planned jobs are matched by job number: only when the job folders are numbered (hydra.sweep.subdir's default)
    planned = planned_jobs(sweep_dir) if all(name.isdigit() for name in seen) else None
    if isinstance(planned, list):
        for num, overrides in enumerate(planned):
            if str(num) not in seen:
                rows.append({"job": str(num), "job_dir": None, **_row_from_overrides(overrides), "status": "missing",
                             "reason": "planned but never launched (the sweep stopped early)"})
    elif isinstance(planned, int):
        for num in range(planned):
            if str(num) not in seen:
                rows.append({"job": str(num), "job_dir": None, "status": "missing",
                             "reason": "planned trial never launched (the sweep stopped early)"})
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=list(META_COLUMNS))
    frame = frame.sort_values("job", key=lambda s: s.map(lambda j: _job_sort_key(Path(str(j)))), kind="stable")
    first = [c for c in ("job", "status", "reason") if c in frame]
    rest = [c for c in frame.columns if c not in first and c != "job_dir"]
    return frame[first + rest + ["job_dir"]].reset_index(drop=True)


# ------------------------------------------------------------------------------------------------------ grouping
def override_columns(frame) -> list[str]:
    """Columns that came from overrides or study keys (not metrics): the keys a sweep can vary."""
    metric_like = {"case", "epochs", "wall_time_s", "train_time_s"}
    cols = []
    for c in frame.columns:
        if c in META_COLUMNS or c in metric_like:
            continue
        if "." in c or "/" in c or c == SEED_KEY or c in ("case", "init_from", "ckpt_path", "objective", "scale"):
            cols.append(c)
    return cols


def swept_keys(frame) -> list[str]:
    """Override columns with more than one distinct value across the sweep's jobs."""
    out = []
    for c in override_columns(frame):
        values = frame[c].dropna().astype(str).unique()
        if len(values) > 1:
            out.append(c)
    # the override key "case" and the metric "case" share a name; the override wins
    if "case" in frame and "case" not in out and frame["case"].dropna().astype(str).nunique() > 1:
        out.append("case")
    return out


def setting_keys(frame) -> list[str]:
    """Swept keys that define a setting (seeds are repeats of one setting)."""
    return [k for k in swept_keys(frame) if k != SEED_KEY]


def metric_columns(frame) -> list[str]:
    import pandas as pd

    skip = set(override_columns(frame)) | set(META_COLUMNS)
    return [c for c in frame.columns if c not in skip and pd.api.types.is_numeric_dtype(frame[c])
            and not pd.api.types.is_bool_dtype(frame[c])]


def by_setting(frame):
    """Mean / std / count of every metric over the ok jobs of each setting (seeds grouped)."""
    import pandas as pd

    ok = frame[frame["status"] == "ok"]
    metrics = metric_columns(frame)
    keys = setting_keys(frame)
    if ok.empty or not metrics:
        return pd.DataFrame()
    if not keys:
        stats = ok[metrics].agg(["mean", "std", "count"]).T.reset_index().rename(columns={"index": "metric"})
        return stats
    grouped = ok.groupby([ok[k].astype(str) for k in keys], dropna=False, sort=False)[metrics]
    table = grouped.agg(["mean", "std", "count"])
    table.columns = [f"{m}_{s}" for m, s in table.columns]
    return table.reset_index()


def select_restarts(frame):
    """Per setting, the ok seed with the lowest holdout_loss (see the module docstring); empty when seeds are not
    swept or the jobs do not report it."""
    import pandas as pd

    ok = frame[frame["status"] == "ok"] if len(frame) else frame
    if SEED_KEY not in swept_keys(frame) or SELECT_BY not in ok or ok[SELECT_BY].isna().all():
        return pd.DataFrame()
    ok = ok[ok[SELECT_BY].notna()]
    keys = setting_keys(frame)
    groups = ok.groupby([ok[k].astype(str) for k in keys], dropna=False, sort=False) if keys else [((), ok)]
    rows = []
    for _, sub in groups:
        best = sub.loc[sub[SELECT_BY].idxmin()].to_dict()
        best["n_restarts"] = len(sub)
        best["seeds"] = " ".join(str(v) for v in sub[SEED_KEY])
        if "train_time_s" in sub:
            best["restarts_train_time_s"] = float(sub["train_time_s"].sum())
        rows.append(best)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------------------- figures
def _numeric(values) -> bool:
    import pandas as pd

    return pd.to_numeric(pd.Series(values), errors="coerce").notna().all()


def _x_values(series):
    import pandas as pd

    return pd.to_numeric(series, errors="coerce") if _numeric(series.dropna()) else series.astype(str)


def _errors_present(frame) -> list[str]:
    import numpy as np

    out = []
    for m in ERROR_METRICS:
        if m in frame and np.isfinite(frame[m].astype(float)).any():
            out.append(m)
    return out


def _mean_std(sub, x_col: str, metric: str):
    import pandas as pd

    data = pd.DataFrame({"x": _x_values(sub[x_col]), "y": pd.to_numeric(sub[metric], errors="coerce")}).dropna()
    if data.empty:
        return None
    g = data.groupby("x", sort=True)["y"]
    return g.mean().index.to_numpy(), g.mean().to_numpy(), g.std(ddof=1).fillna(0.0).to_numpy(), data


def _axis_scale(ax, xs) -> None:
    import numpy as np

    try:
        xs = np.asarray(xs, dtype=float)
    except (TypeError, ValueError):
        return
    if len(xs) and (xs > 0).all() and xs.max() / xs.min() >= 20:
        ax.set_xscale("log")


def sensitivity_axes(frame) -> list[tuple[str, str, Any]]:
    """(axis name, x column, row mask) per figure row: a one-at-a-time study (``study.axis``) gives one row per axis
    with its own jobs; a grid gives one row per swept key."""
    if "study.axis" in frame and "study.value" in frame and frame["study.axis"].notna().any():
        return [(str(a), "study.value", frame["study.axis"] == a) for a in frame["study.axis"].dropna().unique()]
    keys = [k for k in setting_keys(frame) if k != "case" and not k.startswith("study.")]
    return [(k, k, frame[k].notna()) for k in keys]


def _line_keys(sub, x_col: str, name: str) -> list[str]:
    """The swept keys that split one sensitivity row into lines: those that vary within the row and are not just
    another label of its x value (e.g. a level index, or the axis file's name)."""
    x = sub[x_col].astype(str)
    out = []
    for k in setting_keys(sub):
        if k in (x_col, name) or k.startswith("study."):
            continue
        values = sub[k].astype(str)
        if values.nunique() < 2:
            continue
        if (x.groupby(values).nunique() < 2).all():  # each value of k has one x: k only relabels x
            continue
        out.append(k)
    return out


def _setting_labels(frame) -> list[str]:
    """A short label per row naming its setting (``case=..., lr=0.01``); seeds are not part of a setting."""
    def text(series):
        return series.map(lambda v: f"{v:g}" if isinstance(v, float) else str(v))

    if "study.axis" in frame and frame["study.axis"].notna().any():
        parts = [text(frame["case"])] if "case" in setting_keys(frame) else []
        parts.append(text(frame["study.axis"]) + "=" + text(frame["study.value"]))
    else:
        parts = [k.rsplit(".", 1)[-1] + "=" + text(frame[k]) for k in setting_keys(frame)]
    if not parts:
        return ["all"] * len(frame)
    label = parts[0]
    for p in parts[1:]:
        label = label + ", " + p
    return list(label)


def figure_sensitivity(frame, title: str = ""):
    """Rows: swept keys; columns: error metrics (mean +- std over seeds) and wall time. Lines: the other swept keys'
    settings (e.g. the case)."""
    import matplotlib.pyplot as plt

    ok = frame[frame["status"] == "ok"]
    axes_spec = sensitivity_axes(ok)
    errors = _errors_present(ok)
    if not axes_spec or not errors:
        return None
    ncol = 1 + (TIME_METRIC in ok)
    fig, axs = plt.subplots(len(axes_spec), ncol, figsize=(5.2 * ncol, 2.8 * len(axes_spec)), squeeze=False)
    markers = "osD^v<>"
    for r, (name, x_col, mask) in enumerate(axes_spec):
        sub = ok[mask]
        others = _line_keys(sub, x_col, name)
        groups = list(sub.groupby([sub[k].astype(str) for k in others], sort=True)) if others else [("", sub)]
        style = {}
        if len(groups) > 6:  # not a grid (e.g. an Optuna search): one cloud of points, no lines
            groups, style = [("", sub)], {"ls": "none"}
        for label, part in groups:
            label = label if isinstance(label, str) else ", ".join(map(str, label))
            for i, metric in enumerate(errors):
                stats = _mean_std(part, x_col, metric)
                if stats is None:
                    continue
                xs, mean, std, _ = stats
                axs[r, 0].errorbar(xs, mean, yerr=std, marker=markers[i % len(markers)], capsize=3,
                                   label=f"{metric} {label}".strip(), **style)
                _axis_scale(axs[r, 0], xs)
            if ncol == 2:
                stats = _mean_std(part, x_col, TIME_METRIC)
                if stats is not None:
                    xs, mean, std, _ = stats
                    axs[r, 1].errorbar(xs, mean, yerr=std, marker="o", capsize=3, label=label or None, **style)
                    _axis_scale(axs[r, 1], xs)
        axs[r, 0].set_xlabel(name)
        axs[r, 0].set_ylabel("error (mean ± std)")
        axs[r, 0].legend(fontsize=7)
        if ncol == 2:
            axs[r, 1].set_xlabel(name)
            axs[r, 1].set_ylabel("wall time (s)")
            if any(h.get_label() and not h.get_label().startswith("_") for h in axs[r, 1].get_lines()):
                axs[r, 1].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_rmse_vs_n(frame):
    """Minimum-data study: error against N points per profile (2N in total), every seed and mean +- std."""
    import matplotlib.pyplot as plt

    ok = frame[frame["status"] == "ok"]
    errors = _errors_present(ok)
    if N_KEY not in ok or not errors:
        return None
    fig, axs = plt.subplots(1, len(errors), figsize=(5 * len(errors), 3.6), squeeze=False)
    for ax, metric in zip(axs[0], errors):
        stats = _mean_std(ok, N_KEY, metric)
        if stats is None:
            continue
        xs, mean, std, data = stats
        ax.scatter(data["x"], data["y"], s=12, alpha=0.5, color="grey", label="runs")
        ax.errorbar(xs, mean, yerr=std, marker="o", capsize=3, label="mean ± std over seeds")
        ax.set_xlabel("N points per profile (2N in total)")
        ax.set_ylabel(metric)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def figure_seed_spread(frame):
    """Repeatability: each metric's value per seed (dots) and mean +- std, per setting of the other swept keys."""
    import matplotlib.pyplot as plt
    import numpy as np

    ok = frame[frame["status"] == "ok"]
    metrics = _errors_present(ok) + ([TIME_METRIC] if TIME_METRIC in ok else [])
    if SEED_KEY not in ok or ok[SEED_KEY].nunique() < 2 or not metrics:
        return None
    labels = np.asarray(_setting_labels(ok))
    settings = list(dict.fromkeys(labels))
    fig, axs = plt.subplots(1, len(metrics), figsize=(max(3.2, 0.6 * len(settings) + 2) * len(metrics) / 1.4, 3.6),
                            squeeze=False)
    for ax, metric in zip(axs[0], metrics):
        values = ok[metric].astype(float).to_numpy()
        for i, s in enumerate(settings):
            v = values[labels == s]
            v = v[np.isfinite(v)]
            if not len(v):
                continue
            ax.scatter(np.full(len(v), i), v, s=16, alpha=0.7)
            ax.errorbar([i + 0.15], [v.mean()], yerr=[v.std(ddof=1) if len(v) > 1 else 0], marker="_", ms=14,
                        capsize=4, color="k")
        ax.set_xlim(-0.5, len(settings) - 0.5)
        ax.set_xticks(range(len(settings)), settings, rotation=30 if len(settings) > 1 else 0, fontsize=7, ha="right")
        ax.set_ylabel(metric)
        ax.set_title(f"spread over {ok[SEED_KEY].nunique()} seeds", fontsize=8)
    fig.tight_layout()
    return fig


def _profile_times(t, n: int = 4):
    import numpy as np

    return sorted({int(i) for i in np.linspace(0, len(t) - 1, n).round()})


def figure_profiles_across_seeds(frame, sweep_dir: Path):
    """Repeatability: the runs' h profiles overlaid at a few times (1D: h(x); 2D: centreline y = 0 and cross-slope
    x = 0), with the exact (1D) or reference (2D, ``reference.npz``) solution dashed. Only for a sweep whose jobs
    differ by seed alone."""
    import matplotlib.pyplot as plt
    import numpy as np

    ok = frame[(frame["status"] == "ok") & frame["job_dir"].notna()]
    if SEED_KEY not in ok or ok[SEED_KEY].nunique() < 2 or setting_keys(ok):
        return None
    runs = []
    for _, row in ok.iterrows():
        path = Path(sweep_dir) / str(row["job_dir"]) / "fields.npz"
        if path.is_file():
            with np.load(path) as f:
                runs.append((row[SEED_KEY], {k: f[k] for k in f.files}, path.parent))
    if len(runs) < 2 or "h" not in runs[0][1]:
        return None
    first = runs[0][1]
    t = first["t"]
    times = _profile_times(t)
    two_d = first["h"].ndim == 3
    nrow = 2 if two_d else 1
    fig, axs = plt.subplots(nrow, len(times), figsize=(3.3 * len(times), 2.8 * nrow), squeeze=False)
    for seed, f, job in runs:
        for c, it in enumerate(times):
            if two_d:
                iy = int(np.abs(f["y"]).argmin())
                ix = int(np.abs(f["x"]).argmin())
                axs[0, c].plot(f["x"], f["h"][it, :, iy], lw=1, label=f"seed {seed}")
                axs[1, c].plot(f["y"], f["h"][it, ix, :], lw=1, label=f"seed {seed}")
            else:
                axs[0, c].plot(f["x"], f["h"][it], lw=1, label=f"seed {seed}")
    ref = None
    if two_d:
        ref_path = runs[0][2] / "reference.npz"
        if ref_path.is_file():
            with np.load(ref_path) as r:
                ref = {k: r[k] for k in r.files}
    for c, it in enumerate(times):
        if two_d and ref is not None and ref["h"].ndim == 3:
            jt = int(np.abs(ref["t"] - t[it]).argmin())
            axs[0, c].plot(ref["x"], ref["h"][jt, :, int(np.abs(ref["y"]).argmin())], "r--", lw=1, label="reference")
            axs[1, c].plot(ref["y"], ref["h"][jt, int(np.abs(ref["x"]).argmin()), :], "r--", lw=1, label="reference")
        elif not two_d and "h_exact" in first:
            axs[0, c].plot(first["x"], first["h_exact"][it], "r--", lw=1, label="exact")
        axs[0, c].set_title(f"t = {t[it]:.3g}", fontsize=9)
        axs[0, c].set_xlabel("x (centreline)" if two_d else "x")
        if two_d:
            axs[1, c].set_xlabel("y (cross-slope)")
    axs[0, 0].set_ylabel("h")
    axs[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def draw_figures(frame, sweep_dir: str | Path) -> list[Path]:
    """Every study figure the sweep's table supports, as PNG under ``<sweep dir>/figures``; returns their paths."""
    from .evaluation import figures as figs
    from . import io

    sweep_dir = Path(sweep_dir)
    out = []
    if frame.empty or not (frame["status"] == "ok").any():
        return out
    fig_dir = sweep_dir / FIGURES
    candidates = []
    ok = frame[frame["status"] == "ok"]
    if "case" in swept_keys(ok) and sensitivity_axes(ok):
        for case, part in ok.groupby(ok["case"].astype(str), sort=False):
            candidates.append((f"sensitivity_{case}.png", lambda p=part, c=case: figure_sensitivity(p, c)))
    else:
        candidates.append(("sensitivity.png", lambda: figure_sensitivity(ok)))
    if N_KEY in swept_keys(ok):
        candidates.append(("rmse_vs_N.png", lambda: figure_rmse_vs_n(ok)))
    candidates.append(("seed_spread.png", lambda: figure_seed_spread(ok)))
    candidates.append(("profiles_across_seeds.png", lambda: figure_profiles_across_seeds(ok, sweep_dir)))
    for name, make in candidates:
        try:
            fig = make()
        except Exception as err:  # noqa: BLE001 -- one bad figure must not lose the table or the others
            log.warning("figure %s failed: %s", name, err)
            continue
        if fig is not None:
            out.append(io.save_figure(fig_dir / name, fig))
            figs.close(fig)
    return out


# ------------------------------------------------------------------------------------------------ for notebooks
def repo_root(start: str | Path | None = None) -> Path:
    """The project folder (holding conf/config.yaml) at or above ``start`` (default: the working directory)."""
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / "conf" / "config.yaml").is_file():
            return folder
    return here


def find_sweep(study: str, scale: str = "smoke", explicit: str | Path | None = None, root: str | Path | None = None) -> Path:
    """The sweep folder a study notebook shows: ``explicit`` (e.g. $SWEEP_DIR) if given, else the newest timestamped
    folder of ``multirun/<study>_<scale>/`` (the presets' ``sweep_dir``)."""
    if explicit:
        return Path(explicit)
    parent = repo_root(root) / "multirun" / f"{study}_{scale}"
    found = sorted(p for p in parent.glob("*") if p.is_dir() and p.name[:1].isdigit()) if parent.is_dir() else []
    if not found:
        raise FileNotFoundError(f"no sweep under {parent}: run `python train.py -m experiment={study} scale={scale}` "
                                "first, or set SWEEP_DIR")
    return found[-1]


def load_summary(sweep_dir: str | Path):
    """A sweep's summary.csv (aggregating the sweep first, figures included, when the file is absent)."""
    import pandas as pd

    path = Path(sweep_dir) / SUMMARY
    if not path.is_file():
        aggregate(sweep_dir)
    return pd.read_csv(path)


# ---------------------------------------------------------------------------------------------------- entry point
def aggregate(sweep_dir: str | Path, figures: bool = True, frame=None):
    """Collect the sweep into ``summary.csv`` (+ ``summary_by_setting.csv``), draw the figures, log failed/missing
    jobs. Returns the table (`frame`: one already collected)."""
    from . import io

    sweep_dir = Path(sweep_dir)
    if is_run_dir(sweep_dir):
        raise ValueError(f"{sweep_dir} is a single run's folder, not a multirun folder")
    frame = collect(sweep_dir) if frame is None else frame
    io.write_csv(sweep_dir / SUMMARY, frame)
    stats = by_setting(frame) if len(frame) else None
    if stats is not None and len(stats):
        io.write_csv(sweep_dir / BY_SETTING, stats)
    selected = select_restarts(frame) if len(frame) else None
    if selected is not None and len(selected):
        io.write_csv(sweep_dir / SELECTED, selected)
    bad = frame[frame["status"] != "ok"] if len(frame) else frame
    n_ok = int((frame["status"] == "ok").sum()) if len(frame) else 0
    log.info("sweep %s: %d job(s), %d ok, %d failed/missing -> %s", sweep_dir, len(frame), n_ok, len(bad),
             sweep_dir / SUMMARY)
    for _, row in bad.iterrows():
        log.warning("job %s %s: %s", row["job"], row["status"], row.get("reason"))
    if figures:
        draw_figures(frame, sweep_dir)
    ensemble_of_seeds(frame, sweep_dir, figures=figures)
    return frame


def ensemble_of_seeds(frame, sweep_dir: Path, figures: bool = True) -> dict | None:
    """A seeds-only sweep of finished 2D runs: their ensemble in <sweep>/ensemble/ (its scalars); else None."""
    from .evaluation import ensemble

    jobs = frame[frame["status"] == "ok"] if len(frame) else frame
    if swept_keys(frame) != [SEED_KEY] or len(jobs) < 2:
        return None
    if len(jobs) < len(frame):
        log.warning("no ensemble of %s: %d of its %d jobs did not finish", sweep_dir, len(frame) - len(jobs), len(frame))
        return None
    if "iou_mean" not in jobs or jobs["iou_mean"].isna().any():  # not 2D runs: no reference to score an ensemble
        return None
    run_dirs = [sweep_dir / str(d) for d in jobs["job_dir"]]
    try:
        scalars = ensemble.evaluate(run_dirs, sweep_dir / ENSEMBLE, draw_figures=figures)
    except ensemble.EnsembleError as err:
        log.warning("no ensemble of %s: %s", sweep_dir, err)
        return None
    log.info("ensemble of %d seeds: mean IoU %.1f %% (members %.1f %% on average) -> %s", len(run_dirs),
             100 * scalars["iou_mean"], 100 * scalars["member_iou_mean_mean"], sweep_dir / ENSEMBLE)
    return scalars


def _preload() -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot  # noqa: F401
    import pandas  # noqa: F401
    from hydra.core.override_parser.overrides_parser import OverridesParser  # noqa: F401

    from . import io  # noqa: F401
    from .evaluation import figures  # noqa: F401


class AggregateSweep(Callback):
    """Hydra callback: aggregate the sweep folder when the multirun ends, or when the process exits after an
    aborted sweep (a job that exits or raises stops Hydra's basic launcher before ``on_multirun_end``)."""

    def __init__(self, figures: bool = True, jobs: tuple[str, ...] | list[str] | None = ("train",)) -> None:
        self.figures = bool(figures)
        # the Hydra job names (entry-point scripts) whose sweeps are aggregated; None: all. reference.py shares
        # conf/hydra/default.yaml but writes no metrics.json.
        self.jobs = None if jobs is None else {str(j) for j in jobs}
        self._sweep_dir: Path | None = None
        self._done = True

    def _wanted(self, config) -> bool:
        return self.jobs is None or str(config.hydra.job.name) in self.jobs

    def on_multirun_start(self, config, **kwargs) -> None:
        if not self._wanted(config):
            return
        self._sweep_dir = Path(str(config.hydra.sweep.dir))
        self._done = False
        _preload()  # importing at interpreter shutdown can fail ("can't register atexit after shutdown")
        atexit.register(self._at_exit)

    def on_multirun_end(self, config, **kwargs) -> None:
        if not self._wanted(config):
            return
        self._sweep_dir = Path(str(config.hydra.sweep.dir))
        self._run()

    def _at_exit(self) -> None:
        if not self._done and self._sweep_dir is not None and self._sweep_dir.is_dir():
            print(f"multirun ended with an error (a job failed, or the sweep aborted): aggregating what "
                  f"{self._sweep_dir} holds", file=sys.stderr)
            self._run()

    def _run(self) -> None:
        self._done = True
        try:
            atexit.unregister(self._at_exit)
            frame = aggregate(self._sweep_dir, figures=self.figures)
            print("\n".join(summary_lines(self._sweep_dir, frame)), file=sys.stderr)
        except Exception as err:  # noqa: BLE001 -- the sweep's results stay on disk; say why the summary is absent
            log.error("aggregating %s failed: %s (rerun: python -m avalanche_pinn.report %s)",
                      self._sweep_dir, err, self._sweep_dir)


def summary_lines(sweep_dir: Path, frame) -> list[str]:
    """What a sweep prints when it ends (3-6 lines, the shape of a single run's): the summary table with its job
    counts, the headline metric's mean over the ok jobs per case beside the paper's bar, the figures folder and the
    TensorBoard command over every job."""
    from .scenes.paper_bars import headline

    sweep_dir = Path(sweep_dir)
    bad = frame[frame["status"] != "ok"] if len(frame) else frame
    lines = [f"summary: {sweep_dir / SUMMARY} ({len(frame)} jobs, {len(bad)} failed or missing)"]
    ok = frame[frame["status"] == "ok"] if len(frame) else frame
    if len(ok) and "case" in ok:
        for case, part in list(ok.groupby(ok["case"].astype(str), sort=False))[:3]:
            means = {c: float(part[c].astype(float).mean()) for c in ERROR_METRICS + ("volume_ratio_final",)
                     if c in part and part[c].notna().any()}
            dimension = 1 if "rmse_h_mean" in means else 2
            lines.append(f"  {case} (mean of {len(part)} ok job(s)): {headline(case, means, dimension)}")
    if (sweep_dir / FIGURES).is_dir():
        lines.append(f"  figures: {sweep_dir / FIGURES}/")
    lines.append(f"  TensorBoard: tensorboard --logdir {sweep_dir}")
    return lines[:6]


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m avalanche_pinn.report", description=__doc__.split("\n")[0])
    parser.add_argument("sweep_dir", help="a multirun folder, e.g. multirun/2026-01-31/12-00-00")
    parser.add_argument("--no-figures", action="store_true", help="write the tables only")
    args = parser.parse_args(argv)
    sweep_dir = Path(args.sweep_dir)
    if not sweep_dir.is_dir():
        print(f"error: {sweep_dir}: no such sweep folder", file=sys.stderr)
        return 2
    if is_run_dir(sweep_dir):  # its summary.csv is the run's own: never overwrite it with a sweep table
        print(f"error: {sweep_dir} is a single run's folder (it holds its own metrics.json / .hydra), not a multirun "
              "folder: nothing written", file=sys.stderr)
        return 2
    frame = collect(sweep_dir)
    if frame.empty:
        print(f"error: {sweep_dir}: no job folders (expected <job>/.hydra/overrides.yaml or <job>/metrics.json): "
              "nothing written", file=sys.stderr)
        return 1
    frame = aggregate(sweep_dir, figures=not args.no_figures, frame=frame)
    n_ok = int((frame["status"] == "ok").sum())
    print(f"{sweep_dir / SUMMARY}: {len(frame)} jobs, {n_ok} ok")
    bad = frame[frame["status"] != "ok"]
    if len(bad):
        print(f"{len(bad)} failed or missing:")
        for _, row in bad.iterrows():
            print(f"  job {row['job']}: {row['status']}: {row.get('reason')}")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    sys.exit(main())
