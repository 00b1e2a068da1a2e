"""Do two runs end with the same metrics? (a refactoring's check: the same preset and seed on two commits)

    python -m avalanche_pinn.studies.compare RUN_A RUN_B                  # two run folders (their metrics.json)
    python -m avalanche_pinn.studies.compare BASE_DIR NEW_DIR --digits 4  # every run folder the two share by name
    python -m avalanche_pinn.studies.compare BASE_DIR NEW_DIR --csv runs.csv  # + one row per run

Each numeric metric is compared to the given significant digits (default: exactly). Timings (`*_time_s`) are
listed apart, never compared. A key present in only one run is named. The exit status is 1 where a compared metric
differs, a run is missing or has not finished (`status` other than ok), so the command can stand in a script.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

METRICS = "metrics.json"
TIMING_SUFFIX = "_time_s"


def _numeric(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def same(a: float, b: float, digits: int | None) -> bool:
    """a and b agree exactly (digits None) or to `digits` significant digits; two NaNs agree."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if digits is None or a == b:
        return a == b
    scale = max(abs(a), abs(b))
    return abs(a - b) <= 0.5 * 10 ** (math.floor(math.log10(scale)) - digits + 1)


def compare_metrics(a: dict, b: dict, digits: int | None = None) -> dict:
    """Numeric keys of two metrics dicts: `differ` [(key, a, b)], `only_a`, `only_b`, `timings` [(key, a, b)] and
    `compared` (the number of numeric keys both have, timings excluded)."""
    num_a = {k: v for k, v in a.items() if _numeric(v)}
    num_b = {k: v for k, v in b.items() if _numeric(v)}
    shared = sorted(set(num_a) & set(num_b))
    timings = [(k, num_a[k], num_b[k]) for k in shared if k.endswith(TIMING_SUFFIX)]
    compared = [k for k in shared if not k.endswith(TIMING_SUFFIX)]
    return {"compared": len(compared),
            "differ": [(k, num_a[k], num_b[k]) for k in compared if not same(float(num_a[k]), float(num_b[k]), digits)],
            "only_a": sorted(set(num_a) - set(num_b)), "only_b": sorted(set(num_b) - set(num_a)), "timings": timings}


def run_pairs(a: Path, b: Path) -> list[tuple[str, Path | None, Path | None]]:
    """(name, run_a, run_b): the two folders themselves when both hold metrics.json, else their subfolders by name."""
    if (a / METRICS).is_file() and (b / METRICS).is_file():
        return [(a.name, a, b)]
    names_a = {p.parent.name: p.parent for p in a.glob(f"*/{METRICS}")}
    names_b = {p.parent.name: p.parent for p in b.glob(f"*/{METRICS}")}
    return [(n, names_a.get(n), names_b.get(n)) for n in sorted(set(names_a) | set(names_b))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--digits", type=int, default=None, help="significant digits (default: exact)")
    parser.add_argument("--csv", type=Path, default=None, help="write one row per run here")
    args = parser.parse_args(argv)
    for path in (args.a, args.b):
        if not path.is_dir():
            print(f"error: {path} is not a folder", file=sys.stderr)
            return 2
    pairs = run_pairs(args.a, args.b)
    if not pairs:
        print(f"error: no run folder (with {METRICS}) in {args.a} or {args.b}", file=sys.stderr)
        return 2
    failed, rows = False, []
    for name, run_a, run_b in pairs:
        if run_a is None or run_b is None:
            print(f"{name}: only in {args.a if run_b is None else args.b}")
            failed = True
            continue
        metrics_a, metrics_b = (json.loads((r / METRICS).read_text()) for r in (run_a, run_b))
        status_a, status_b = metrics_a.get("status", "ok"), metrics_b.get("status", "ok")  # older runs had none
        if status_a != "ok" or status_b != "ok":
            print(f"{name}: not both finished (status {status_a} / {status_b})")
            failed = True
            continue
        result = compare_metrics(metrics_a, metrics_b, args.digits)
        verdict = "identical" if args.digits is None else f"the same to {args.digits} digits"
        status = f"{len(result['differ'])} of {result['compared']} differ" if result["differ"] else verdict
        print(f"{name}: {result['compared']} metrics compared, {status}")
        for key, va, vb in result["differ"]:
            print(f"  {key}: {va!r} -> {vb!r}")
        for label, keys in (("only in A", result["only_a"]), ("only in B", result["only_b"])):
            if keys:
                print(f"  {label}: {', '.join(keys)}")
        if result["timings"]:
            print("  timings (not compared): " + ", ".join(f"{k} {va:g} -> {vb:g}" for k, va, vb in result["timings"]))
        failed = failed or bool(result["differ"]) or result["compared"] == 0
        timing = {k: (va, vb) for k, va, vb in result["timings"]}
        rows.append({"run": name, "metrics_compared": result["compared"], "metrics_differing": len(result["differ"]),
                     "digits": "exact" if args.digits is None else args.digits,
                     "differing": "; ".join(f"{k} {va!r} -> {vb!r}" for k, va, vb in result["differ"]),
                     "only_in_a": " ".join(result["only_a"]), "only_in_b": " ".join(result["only_b"]),
                     "train_time_s_a": timing.get("train_time_s", (None, None))[0],
                     "train_time_s_b": timing.get("train_time_s", (None, None))[1]})
    if args.csv is not None:
        import pandas as pd

        pd.DataFrame(rows).to_csv(args.csv, index=False)
        print(f"wrote {args.csv}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
