"""Forward runs of the finite-volume reference at many angle sets: a process pool, each run through the cache."""
from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Sequence

import numpy as np

from .spec import _plain


@dataclass
class Run:
    """The final deposit of one solve: depth h (nx, ny) at time t on cell centres x, y (m)."""

    theta: dict
    h: np.ndarray
    x: np.ndarray
    y: np.ndarray
    t: float
    wall_s: float
    from_cache: bool
    hash: str


def case_with(case_cfg: Any, theta: dict) -> dict:
    """The case node (plain dict) with the angles in `theta` (degrees, names from PARAMS) replaced."""
    c = dict(_plain(case_cfg))
    for k, v in theta.items():
        c[k] = float(v)
    return c


def scene_for(case_cfg: Any, theta: dict):
    from ..scenes.scene2d import build_scene2d

    return build_scene2d(case_with(case_cfg, theta))


def grid_for(case_cfg: Any, ref_cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres (x, y) of the reference grid of the case at the configured dx (validates the grid)."""
    from ..reference import ReferenceSettings
    from ..reference.solver2d import Grid2D

    s = ReferenceSettings.from_config(_plain(ref_cfg))
    g = Grid2D.for_scene(scene_for(case_cfg, {}), s.dx)
    return g.x, g.y


def _solve(args: tuple) -> Run:
    case_cfg, ref_cfg, theta = args
    from ..reference import ReferenceSettings, load_or_compute

    s = ReferenceSettings.from_config(ref_cfg, progress=False)
    t0 = time.perf_counter()
    res = load_or_compute(scene_for(case_cfg, theta), s)
    return Run(theta=dict(theta), h=np.asarray(res.h[-1], dtype=float), x=res.x, y=res.y, t=float(res.t[-1]),
               wall_s=time.perf_counter() - t0, from_cache=bool(res.meta.get("from_cache")),
               hash=str(res.meta.get("hash")))


def _init_worker() -> None:
    # one solver per core: keep numpy's own threads out of the way of the pool
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def solve_batch(case_cfg: Any, ref_cfg: Any, thetas: Sequence[dict], workers: int = 2) -> list[Run]:
    """Solve every angle set (in order) with `workers` processes; results come from the content-hash cache when
    the same scene and settings were solved before (reference.cache, reference.cache_dir are honoured)."""
    case_plain, ref_plain = _plain(case_cfg), dict(_plain(ref_cfg) or {})
    jobs = [(case_plain, ref_plain, dict(t)) for t in thetas]
    if not jobs:
        return []
    if workers <= 1 or len(jobs) == 1:
        return [_solve(j) for j in jobs]
    # longest first (a lower bed friction flows longer), so no worker is left with a long solve at the end
    order = sorted(range(len(jobs)), key=lambda k: float(jobs[k][2].get("delta_deg", 0.0)))
    out: list = [None] * len(jobs)
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("fork"),
                             initializer=_init_worker) as pool:
        for k, r in zip(order, pool.map(_solve, [jobs[k] for k in order])):
            out[k] = r
    return out


def design_points(bounds: dict, params: Sequence[str], n: int, kind: str = "sobol", seed: int = 0) -> np.ndarray:
    """A space-filling design of n points (n, len(params)) inside the bounds (degrees), scrambled and seeded."""
    from scipy.stats import qmc

    d = len(params)
    if kind == "lhs":
        u = qmc.LatinHypercube(d=d, seed=seed).random(n)
    else:
        import warnings

        with warnings.catch_warnings():  # n not a power of 2 only loses balance properties
            warnings.simplefilter("ignore")
            u = qmc.Sobol(d=d, scramble=True, seed=seed).random(n)
    lo = np.array([bounds[p][0] for p in params])
    hi = np.array([bounds[p][1] for p in params])
    return lo + u * (hi - lo)
