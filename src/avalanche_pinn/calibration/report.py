"""Tables and report.md of the calibration studies, from their CSVs: `python -m avalanche_pinn.calibration.report
[DIR]` (default results/calibration) rewrites DIR/twins_summary.csv (from twins.csv) and DIR/report.md."""
from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from typing import Iterable

import numpy as np

# the bar: |delta - truth| <= 0.25 deg and |phi - truth| <= 1 deg (full deposit map, 1 mm noise)
ERROR_BAR = {"delta_deg": 0.25, "phi_deg": 1.0}
SEQ_SUMMARY_EXTRA = ("stage1_abs_error_median", "stage1_width_median", "stage1_width_over_crb_median", "stage1_coverage",
                     "stage1_crb_factor_pca_median", "stage1_crb_factor_emulator_median", "crb_factor_pca_median",
                     "crb_factor_emulator_median", "box_width_median", "box_edge_mass_max")
SUMMARY_COLUMNS = ("case", "data", "noise_mm", "param", "trials", "abs_error_median", "abs_error_p90",
                   "within_bar", "width_median", "crb_width_median", "crb_width_conditional_median",
                   "width_over_crb_median", "coverage", "coverage_ci_lo", "coverage_ci_hi", "identifiable_share",
                   "posterior_wall_s_median")


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial confidence interval of a proportion k / n."""
    from scipy.stats import beta

    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def _f(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def twin_summary(rows: Iterable[dict]) -> list:
    """One row per (case, data kind, noise, parameter): errors, widths against the Cramer-Rao bound, coverage of
    the 90 % intervals with its exact 95 % binomial interval."""
    groups: dict = {}
    for r in rows:
        key = (str(r["case"]), str(r["data"]), _f(r["noise_mm"]), str(r["param"]))
        groups.setdefault(key, []).append(r)
    out = []
    for (case, data, noise, param), g in sorted(groups.items()):
        err = np.abs([_f(r["error"]) for r in g])
        cov = [int(_f(r["covered"])) for r in g]
        k, n = sum(cov), len(cov)
        lo, hi = clopper_pearson(k, n)
        ratio = np.array([_f(r["width_over_crb"]) for r in g])
        ratio = ratio[np.isfinite(ratio)]
        out.append({"case": case, "data": data, "noise_mm": noise, "param": param, "trials": n,
                    "abs_error_median": float(np.median(err)), "abs_error_p90": float(np.quantile(err, 0.9)),
                    "within_bar": float(np.mean(err <= ERROR_BAR.get(param, math.inf))),
                    "width_median": float(np.median([_f(r["width_90"]) for r in g])),
                    "crb_width_median": float(np.median([_f(r["crb_width_90"]) for r in g])),
                    "crb_width_conditional_median": float(np.median([_f(r["crb_width_90_conditional"]) for r in g])),
                    "width_over_crb_median": float(np.median(ratio)) if ratio.size else float("nan"),
                    "coverage": k / n, "coverage_ci_lo": lo, "coverage_ci_hi": hi,
                    "identifiable_share": float(np.mean([int(_f(r["identifiable"])) for r in g])),
                    "posterior_wall_s_median": float(np.median([_f(r["posterior_wall_s"]) for r in g]))})
        if "stage1_width_90" in g[0]:  # the two-stage study
            tv = np.array([_f(r["truth"]) for r in g])
            q1 = np.array([[_f(r["stage1_q05"]), _f(r["stage1_q95"])] for r in g])
            w1 = q1[:, 1] - q1[:, 0]
            crb = np.array([_f(r["crb_width_90"]) for r in g])
            ok = (crb > 0) & np.isfinite(crb)
            med = lambda c: float(np.nanmedian([_f(r[c]) for r in g]))  # noqa: E731
            out[-1].update({
                "stage1_abs_error_median": float(np.median(np.abs([_f(r["stage1_estimate"]) for r in g] - tv))),
                "stage1_width_median": float(np.median(w1)),
                "stage1_width_over_crb_median": float(np.median(w1[ok] / crb[ok])) if ok.any() else float("nan"),
                "stage1_coverage": float(np.mean((q1[:, 0] <= tv) & (tv <= q1[:, 1]))),
                "stage1_crb_factor_pca_median": med("stage1_crb_factor_pca"),
                "stage1_crb_factor_emulator_median": med("stage1_crb_factor_emulator"),
                "crb_factor_pca_median": med("crb_factor_pca"), "crb_factor_emulator_median": med("crb_factor_emulator"),
                "box_width_median": float(np.median([_f(r["box_hi"]) - _f(r["box_lo"]) for r in g])),
                "box_edge_mass_max": float(np.nanmax([_f(r["box_edge_mass"]) for r in g]))})
    return out


ENGINE_SUMMARY = ("engine", "param", "trials", "abs_error_median", "error_mean", "covered", "coverage",
                  "coverage_ci_lo", "coverage_ci_hi", "width_median", "identifiable_share", "wall_s_median")


def engine_summary(rows: Iterable[dict]) -> list:
    """One row per (engine, parameter) of pinn_twins' rows: |error| median, mean error (a bias shows here), covered
    count and coverage with its exact 95 % interval, median width, the share flagged identifiable, median wall."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((str(r["engine"]), str(r["param"])), []).append(r)
    out = []
    for (engine, param), g in sorted(groups.items()):
        err = np.array([_f(r["error"]) for r in g])
        k, n = sum(int(_f(r["covered"])) for r in g), len(g)
        lo, hi = clopper_pearson(k, n)
        out.append({"engine": engine, "param": param, "trials": n, "abs_error_median": float(np.median(np.abs(err))),
                    "error_mean": float(np.mean(err)), "covered": f"{k}/{n}", "coverage": k / n,
                    "coverage_ci_lo": lo, "coverage_ci_hi": hi,
                    "width_median": float(np.median([_f(r["width_90"]) for r in g])),
                    "identifiable_share": float(np.mean([int(_f(r["identifiable"])) for r in g])),
                    "wall_s_median": float(np.median([_f(r["wall_s"]) for r in g]))})
    return out


def in_bar_probability(n: int, p: float = 0.9, lo: float = 0.80, hi: float = 0.97) -> float:
    """Probability that k ~ Binomial(n, p) covered trials give a coverage k / n inside [lo, hi]: how often a
    perfectly calibrated 90 % interval meets the coverage bar over n trials."""
    from scipy.stats import binom

    ks = [k for k in range(n + 1) if lo - 1e-12 <= k / n <= hi + 1e-12]
    return float(sum(binom.pmf(k, n, p) for k in ks))


def chance_line(summ: list) -> str:
    """The binomial reading of the coverage count: the settings a calibrated interval would miss by chance."""
    ns = sorted({int(s["trials"]) for s in summ})
    probs = {n: in_bar_probability(n) for n in ns}
    expected = sum(1 - probs[int(s["trials"])] for s in summ)
    each = ", ".join(f"{100 * probs[n]:.1f} % with {n} trials" for n in ns)
    return (f"By chance alone: a perfectly calibrated 90 % interval lands inside 80-97 % with probability {each} "
            f"(binomial), so about {expected:.1f} of {len(summ)} settings would miss the bar even then.")


def coverage_line(summ: list) -> str:
    """How many settings cover inside 80-97 %, and which miss (case, data, noise, angle: coverage)."""
    ok = [s for s in summ if 0.80 <= s["coverage"] <= 0.97]
    miss = [s for s in summ if not 0.80 <= s["coverage"] <= 0.97]
    text = f"Coverage inside 80-97 %: {len(ok)} of {len(summ)} settings"
    if miss:
        text += "; outside: " + ", ".join(f"{s['case']} {s['data']} {s['noise_mm']:g} mm {s['param']} "
                                          f"{100 * s['coverage']:.0f} % ({s['trials']} trials)" for s in miss)
    return text + "."


def _scale_note(v: dict) -> str:
    s = v.get("param_scale_loo")
    return f", variance x {s:.2f} from the angles' LOO" if s is not None else ""


def _read_csv(path: Path) -> list:
    import pandas as pd

    return pd.read_csv(path).to_dict("records")


def _write_csv(path: Path, rows: list, columns: Iterable[str]) -> None:
    from ..io import write_text

    cols = list(columns)
    lines = [",".join(cols)]
    for r in rows:
        lines.append(",".join(f"{r[c]:.6g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    write_text(path, "\n".join(lines) + "\n")


# a twin sweep's per-case files -> the results folder's tables: one-stage and two-stage (sequential) studies
TWIN_TABLES = {"twins": ("twins.csv", "twins_summary.csv"),
               "twins_seq": ("twins_sequential.csv", "twins_sequential_summary.csv")}


def _case_files(sweep_dir: Path, stem: str) -> list:
    pat = re.compile(rf"^{stem}_(?!summary|seq)[A-Za-z0-9]+\.csv$")
    return sorted(p for p in Path(sweep_dir).rglob(f"{stem}_*.csv") if pat.match(p.name))


def merge_twin_metas(metas: list) -> dict:
    """One twins_<case>.json from several sweeps of the same case (e.g. trials 0-19, then 20-39 with
    calibrate.twins.first_trial): counts and wall times summed, truths concatenated in trial order, the design and
    emulators (the same in every sweep: same design) from the first; the originals under `parts`."""
    metas = sorted(metas, key=lambda m: int(m.get("first_trial", 0)))
    out = dict(metas[0])
    for k in ("trials", "solver_runs", "solver_runs_from_cache", "wall_time_s", "solve_wall_s", "emulator_fit_s",
              "posterior_wall_s"):
        if all(k in m for m in metas):
            out[k] = sum(m[k] for m in metas)
    out["truths"] = [t for m in metas for t in m.get("truths", [])]
    out["first_trial"] = int(metas[0].get("first_trial", 0))
    out["parts"] = metas
    return out


def collect_twins(sweep_dir: Path, out_dir: Path) -> list:
    """Merge the twins_<case>.csv (one stage) and twins_seq_<case>.csv (two stages) files found under sweep_dir into
    out_dir/twins.csv and out_dir/twins_sequential.csv: a case's rows are replaced, other cases' kept (a sweep of C2
    alone leaves C4's rows as they were). Each job's twins[_seq]_<case>.json comes along; the summaries are
    rewritten."""
    import json
    import shutil

    from ..io import write_text

    out_dir = Path(out_dir)
    written = []
    for stem, (table, summary) in TWIN_TABLES.items():
        files = _case_files(sweep_dir, stem)
        if not files:
            continue
        header = files[0].read_text().splitlines()[0]
        new_rows, cases, metas = [], set(), {}
        for f in files:
            lines = f.read_text().splitlines()
            if lines[0] != header:
                raise ValueError(f"{f}: its columns differ from {files[0]}'s")
            new_rows += lines[1:]
            cases.add(f.stem[len(stem) + 1:])
            meta = f.with_suffix(".json")
            if meta.is_file():
                metas.setdefault(meta.name, []).append(meta)
        out_dir.mkdir(parents=True, exist_ok=True)
        for name, paths in metas.items():
            if len(paths) == 1:
                shutil.copyfile(paths[0], out_dir / name)
            else:
                write_text(out_dir / name, json.dumps(merge_twin_metas([json.loads(p.read_text()) for p in paths]),
                                                      indent=2) + "\n")
        kept = []
        old = out_dir / table
        if old.is_file():
            lines = old.read_text().splitlines()
            if lines and lines[0] == header:
                kept = [ln for ln in lines[1:] if ln.split(",", 1)[0] not in cases]
        out_dir.mkdir(parents=True, exist_ok=True)
        write_text(out_dir / table, "\n".join([header] + kept + new_rows) + "\n")
        _write_csv(out_dir / summary, twin_summary(_read_csv(out_dir / table)),
                   SUMMARY_COLUMNS + (SEQ_SUMMARY_EXTRA if stem == "twins_seq" else ()))
        written.append(out_dir / table)
    if not written:
        raise ValueError(f"no twins_<case>.csv or twins_seq_<case>.csv under {sweep_dir}")
    return written


def _md_table(rows: list, cols: list, fmt: dict | None = None) -> str:
    fmt = fmt or {}
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    body = ""
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            if isinstance(v, float):
                cells.append(fmt.get(c, "{:.3g}").format(v) if math.isfinite(v) else ("inf" if v > 0 else "n/a"))
            else:
                cells.append(str(v))
        body += "| " + " | ".join(cells) + " |\n"
    return head + body


def write_report(d: Path) -> Path:
    """report.md of the calibration results in d, from its CSVs (and manifest.json when present)."""
    import json

    from ..io import write_text

    d = Path(d)
    parts = ["# Back-analysis of the friction angles (fv and pinn engines)\n",
             "Generated by `python -m avalanche_pinn.calibration.report` from the CSVs in this folder; how they were "
             "made: manifest.json and docs/calibration.md.\n"]
    man = d / "manifest.json"
    if man.is_file():
        m = json.loads(man.read_text())
        c = m.get("commit", "?")
        c = ", ".join(f"{k} `{v}`" for k, v in c.items()) if isinstance(c, dict) else f"`{c}`"
        parts.append(f"Code: {c}; machine: {m.get('machine', '?')}.\n")
    tw = d / "twins.csv"
    if tw.is_file():
        summ = twin_summary(_read_csv(tw))
        _write_csv(d / "twins_summary.csv", summ, SUMMARY_COLUMNS)
        parts.append("## Twin study\n")
        parts.append("Per case, data kind, noise and parameter, over the trials: median |estimate - truth| (deg), "
                     "share within the bar (0.25 deg for delta, 1 deg for phi), median 90 % interval width and "
                     "the Cramer-Rao bound's 90 % width (joint; conditional: the other angle known), coverage of the "
                     "90 % intervals with its exact 95 % binomial interval, share flagged identifiable, median "
                     "posterior wall time per trial (s). A 0 mm noise has a 0 bound: width / CR is n/a.\n")
        cols = ["case", "data", "noise_mm", "param", "trials", "abs_error_median", "within_bar", "width_median",
                "crb_width_median", "crb_width_conditional_median", "width_over_crb_median", "coverage",
                "coverage_ci_lo", "coverage_ci_hi", "identifiable_share", "posterior_wall_s_median"]
        parts.append(_md_table(summ, cols, {"noise_mm": "{:g}", "coverage": "{:.2f}", "within_bar": "{:.2f}",
                                            "coverage_ci_lo": "{:.2f}", "coverage_ci_hi": "{:.2f}",
                                            "identifiable_share": "{:.2f}"}))
        parts.append("\n" + coverage_line(summ) + "\n")
        parts.append(chance_line(summ) + "\n")
        rows = _read_csv(tw)
        if any(int(r["trial"]) >= 20 for r in rows):  # more trials than the bar's 20: the first 20 alone too
            first = twin_summary([r for r in rows if int(r["trial"]) < 20])
            parts.append("Trials 0-19 alone (the bar's 20 trials): " + coverage_line(first) + " "
                         + chance_line(first) + "\n")
        for f in sorted(p for p in d.glob("twins_*.json") if not p.name.startswith("twins_seq_")):
            mm = json.loads(f.read_text())
            parts.append(f"- {mm['case']}: {mm['solver_runs']} solver runs ({mm['design_runs']} design), "
                         f"{mm['wall_time_s']:.0f} s wall in all ({mm['solve_wall_s']:.0f} s solving, "
                         f"{mm['posterior_wall_s']:.0f} s of posteriors) on {mm['workers']} "
                         f"worker{'s' if mm['workers'] != 1 else ''}; emulator "
                         f"leave-one-out RMS: " + ", ".join(f"{k} {v['loo_rmse_mm']:.3g} mm ({v['components']} "
                                                             f"components{_scale_note(v)})"
                                                             for k, v in mm["emulators"].items())
                         + "\n")
    sq = d / "twins_sequential.csv"
    if sq.is_file():
        summ = twin_summary(_read_csv(sq))
        _write_csv(d / "twins_sequential_summary.csv", summ, SUMMARY_COLUMNS + SEQ_SUMMARY_EXTRA)
        parts.append("\n## Two-stage twin study (the default calibration)\n")
        parts.append("Per trial: the first stage's posterior on a shared 16-run Sobol design, then the trial's own "
                     "8 solves (its first estimate, the +-0.5 deg neighbours, 3 Sobol points in the box around the "
                     "first posterior) and the posterior from a local emulator on the box. The Cramer-Rao bound is "
                     "the calibration's own, from the solves at the first estimate. Columns as above, plus the first "
                     "stage's median error, width, width / bound and coverage, and the two factors by which the "
                     "emulated likelihood's bound exceeds the data's at each stage (median): `pca` (sensitivity "
                     "outside the emulated components, lost) and `emulator` (the emulator's variance added to the "
                     "noise); the box's median width and the largest posterior mass at a cut edge of the box.\n")
        cols = ["case", "data", "noise_mm", "param", "trials", "abs_error_median", "within_bar", "width_median",
                "crb_width_median", "width_over_crb_median", "coverage", "coverage_ci_lo", "coverage_ci_hi",
                "identifiable_share", "stage1_abs_error_median", "stage1_width_median", "stage1_width_over_crb_median",
                "stage1_coverage", "stage1_crb_factor_pca_median", "stage1_crb_factor_emulator_median",
                "crb_factor_pca_median", "crb_factor_emulator_median", "box_width_median", "box_edge_mass_max"]
        parts.append(_md_table(summ, cols, {"noise_mm": "{:g}", "coverage": "{:.2f}", "within_bar": "{:.2f}",
                                            "coverage_ci_lo": "{:.2f}", "coverage_ci_hi": "{:.2f}",
                                            "identifiable_share": "{:.2f}", "stage1_coverage": "{:.2f}"}))
        for f in sorted(d.glob("twins_seq_*.json")):
            mm = json.loads(f.read_text())
            parts.append(f"\n- {mm['case']}: {mm['solver_runs']} solver runs ({mm['design_runs']} first-stage design), "
                         f"{mm['wall_time_s']:.0f} s wall in all ({mm['solve_wall_s']:.0f} s solving, "
                         f"{mm['posterior_wall_s']:.0f} s of posteriors) on {mm['workers']} workers\n")
    ta = d / "titan2d_area_delta.csv"
    if ta.is_file():
        parts.append("\n## delta reproducing TITAN2D's final wetted area (k_ap = 1, phi at the case value)\n")
        parts.append(_md_table(_read_csv(ta), list(_read_csv(ta)[0].keys())))
    sh = sorted(d.glob("sharpness_*.csv"))
    if sh:
        rows = [r for f in sh for r in _read_csv(f)]
        parts.append("\n## Why the map's intervals exceed the bound (C4, full map, 1 mm, 20 trials)\n")
        parts.append("`python -m avalanche_pinn.calibration.sharpness`: the two-stage study's trials and noise draws on "
                     "other emulators; the bound at the first stage's estimate (the calibration's own). Per variant "
                     "and angle, medians over the trials: width / bound, the two factors of the emulated likelihood's "
                     "bound over the data's (pca: sensitivity outside the emulated components; emulator: its variance "
                     "beside the noise), |error|, and the coverage of the 90 % intervals.\n")
        out = []
        for v in dict.fromkeys(r["variant"] for r in rows):
            for p in ("delta_deg", "phi_deg"):
                g = [r for r in rows if r["variant"] == v and r["param"] == p]
                if not g:
                    continue
                med = lambda c: float(np.nanmedian([_f(r[c]) for r in g]))  # noqa: E731
                out.append({"variant": v, "param": p, "trials": len(g), "width_over_crb_median": med("width_over_crb"),
                            "crb_factor_pca_median": med("crb_factor_pca"),
                            "crb_factor_emulator_median": med("crb_factor_emulator"),
                            "abs_error_median": float(np.median(np.abs([_f(r["error"]) for r in g]))),
                            "coverage": float(np.mean([_f(r["covered"]) for r in g])),
                            "design_runs_median": med("design_runs")})
        studies = []
        if sq.is_file():  # the two-stage calibration as shipped, and its first stage, on the same trials
            studies += [(sq, "two-stage as shipped (twins_sequential.csv)", "", None),
                        (sq, "its first stage (16 runs)", "stage1_", 16.0)]
        s64 = d / "twins_sequential_n64_map_c4.csv"
        if s64.is_file():  # the same two stages from a 64-run first stage (10 trials, their own noise draws)
            studies += [(s64, "two-stage from 64 runs (10 trials, own noise)", "", None),
                        (s64, "its first stage (64 runs)", "stage1_", 64.0)]
        for path, label, pre, n_first in studies:
            seq = [r for r in _read_csv(path) if r["data"] == "map" and _f(r["noise_mm"]) == 1.0]
            if True:
                for p in ("delta_deg", "phi_deg"):
                    g = [r for r in seq if r["param"] == p]
                    if not g:
                        continue
                    w = np.array([_f(r[f"{pre}q95"]) - _f(r[f"{pre}q05"]) for r in g])
                    crb = np.array([_f(r["crb_width_90"]) for r in g])
                    tv = np.array([_f(r["truth"]) for r in g])
                    est = np.array([_f(r[f"{pre}estimate"]) for r in g])
                    cov = np.mean([(_f(r[f"{pre}q05"]) <= t <= _f(r[f"{pre}q95"])) for r, t in zip(g, tv)])
                    out.append({"variant": label, "param": p, "trials": len(g),
                                "width_over_crb_median": float(np.median(w / crb)),
                                "crb_factor_pca_median": float(np.nanmedian([_f(r[f"{pre}crb_factor_pca"]) for r in g])),
                                "crb_factor_emulator_median": float(np.nanmedian(
                                    [_f(r[f"{pre}crb_factor_emulator"]) for r in g])),
                                "abs_error_median": float(np.median(np.abs(est - tv))), "coverage": float(cov),
                                "design_runs_median": float(np.median([_f(r["local_design_runs"]) for r in g]))
                                if n_first is None else n_first})
        parts.append(_md_table(out, list(out[0].keys()), {"coverage": "{:.2f}", "design_runs_median": "{:.0f}"}))
    pt = d / "pinn_twins_c4.csv"
    if pt.is_file():
        parts.append("\n## Engines side by side on the twin study's trials (C4, P1-P10 at 1 mm, both angles)\n")
        parts.append("`python -m avalanche_pinn.calibration.pinn_twins`: the one-stage twin study's truths and P1-P10 "
                     "noise draws (clipped at 0); fv: the two-stage calibration as `calibrate.py` runs it; pinn: "
                     "`calibrate.engine=pinn` (lagrangian_data, seeds 0-4). Bounds = the twin prior. Per engine and "
                     "angle over the trials:\n")
        parts.append(_md_table(engine_summary(_read_csv(pt)), list(ENGINE_SUMMARY),
                               {"coverage": "{:.2f}", "identifiable_share": "{:.2f}"}))
        parts.append("\nEvery trial:\n")
        cols = ["trial", "engine", "param", "truth", "estimate", "q05", "q95", "error", "covered", "identifiable",
                "misfit_rms_mm", "wall_s", "members", "load_1min"]
        parts.append(_md_table(_read_csv(pt), cols))
    for lf in sorted(d.glob("local_fit_map_*.csv")):
        parts.append(f"\n## Gauss-Newton on the solver for the full map ({lf.name})\n")
        parts.append("`python -m avalanche_pinn.calibration.local_fit`: per reference setting, the one-stage twin "
                     "study's first trials, their first estimate from the 64-run emulator, then Gauss-Newton on the "
                     "solver's map with the 0.5 deg slopes at that estimate and the Laplace posterior; the bound at "
                     "the truth (as the twin study's). Per setting, noise and angle:\n")
        rows = _read_csv(lf)
        out = []
        label = lambda r: r["setting"] + (f" / {r['variant']}" if r.get("variant") else "")  # noqa: E731
        for setting in dict.fromkeys(label(r) for r in rows):
            g = [r for r in rows if label(r) == setting]
            for s in twin_summary(g):
                sub = [r for r in g if _f(r["noise_mm"]) == s["noise_mm"] and r["param"] == s["param"]]
                covered1 = sum(int(_f(r["stage1_covered"])) for r in sub)
                out.append({"setting": setting, **{k: s[k] for k in ("noise_mm", "param", "trials",
                                                                       "abs_error_median", "within_bar",
                                                                       "width_over_crb_median", "coverage",
                                                                       "coverage_ci_lo", "coverage_ci_hi")},
                            "stage1_coverage": covered1 / len(sub),
                            "converged_share": float(np.mean([_f(r["converged"]) for r in sub])),
                            "reading_error_rms_sd_median": float(np.median([_f(r.get("reading_error_rms_sd"))
                                                                            for r in sub])),
                            "solves_median": float(np.median([_f(r["solves"]) for r in sub]))})
        parts.append(_md_table(out, list(out[0].keys()), {"coverage": "{:.2f}", "stage1_coverage": "{:.2f}",
                                                          "within_bar": "{:.2f}", "converged_share": "{:.2f}",
                                                          "solves_median": "{:.0f}"}))
    ro = d / "solver_roughness_c4.csv"
    if ro.is_file():
        parts.append("\n## The reference map's smoothness in the angles (C4, delta 26.3, phi 27.1 deg)\n")
        parts.append("`python -m avalanche_pinn.calibration.roughness`: per reference setting, solves at small "
                     "offsets of one angle; norms of the final map whitened by 1 mm. change: how far the map moved; "
                     "linear: what the 0.5 deg central-difference slope (the bound's) predicts; remainder: the part "
                     "the slope does not explain; apparent error: the offset a smooth model with that slope reads, "
                     "minus the true offset, in the bound's sd (1 mm, joint).\n")
        rows = _read_csv(ro)
        parts.append(_md_table(rows, ["setting", "param", "offset_deg", "norm_change", "norm_linear", "norm_remainder",
                                      "apparent_error_sd", "crb_sd_delta_deg", "crb_sd_phi_deg", "solve_wall_s"]))
    bm = d / "benchmark.csv"
    if bm.is_file():
        parts.append("\n## Benchmark\n")
        parts.append(_md_table(_read_csv(bm), list(_read_csv(bm)[0].keys())))
    path = d / "report.md"
    write_text(path, "\n".join(parts))
    return path


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.report", description=__doc__)
    ap.add_argument("dir", nargs="?", default="results/calibration")
    ap.add_argument("--collect", metavar="SWEEP_DIR", help="first gather a twin sweep's twins_<case>.csv into DIR")
    a = ap.parse_args(argv)
    d = Path(a.dir)
    if a.collect and not Path(a.collect).is_dir():
        print(f"error: {a.collect} is not a folder", file=sys.stderr)
        return 2
    if not a.collect and not d.is_dir():
        print(f"error: {d} is not a folder", file=sys.stderr)
        return 2
    try:
        if a.collect:
            collect_twins(Path(a.collect), d)
        print(write_report(d))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
