"""1D reference: grid convergence to the exact similarity solution, and the local-friction (stopping) mode."""
from __future__ import annotations

import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from avalanche_pinn.physics.exact import similarity_solution  # noqa: E402
from avalanche_pinn.reference import ReferenceSettings, load_or_compute  # noqa: E402
from avalanche_pinn.reference.solver1d import solve_1d  # noqa: E402

EPS = 0.8942173862677666  # conf/case/sh1d_coupled.yaml


def scene(t_max=1.0, friction_direction="downslope", zeta=35.0, delta=30.0):
    return SimpleNamespace(
        zeta=math.radians(zeta), delta=math.radians(delta), eps=EPS, x_min=-8.0, x_max=10.0, t_max=t_max,
        friction_direction=friction_direction, initial_depth=lambda x: np.clip(1.0 - x * x, 0.0, None), H0=1.0,
        dimension=1,
    )


def l1_error(dx, limiter="mc", t_max=4.0):
    sc = scene(t_max)
    r = solve_1d(sc, ReferenceSettings.from_config(dict(dx_1d=dx, limiter=limiter, progress=False, n_snapshots=2)))
    he, _ = similarity_solution(r.x, r.t[-1], sc.zeta, sc.delta, sc.eps)
    return float(np.abs(r.h[-1] - he).sum() * r.stats["dx"]), r


def test_converges_to_the_exact_similarity_solution():
    dxs = [0.08, 0.04, 0.02]
    errs = []
    for dx in dxs:
        e, r = l1_error(dx)
        errs.append(e)
        assert abs(r.stats["volume_error_rel"]) < 1e-13 and r.h.min() >= 0.0
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    print(f"\n1D L1(h) errors at t=4 at dx={dxs}: {errs}; observed orders {orders}")
    assert errs[-1] < 1e-3
    assert min(orders) > 1.8  # measured 2.10, 1.97 (MC limiter, t = 4, the scene's whole window)


def test_velocity_converges_on_the_support():
    sc = scene(1.0)
    errs = []
    for dx in (0.04, 0.02):
        r = solve_1d(sc, ReferenceSettings.from_config(dict(dx_1d=dx, limiter="mc", progress=False, n_snapshots=2)))
        he, ue = similarity_solution(r.x, r.t[-1], sc.zeta, sc.delta, sc.eps)
        inner = he > 0.05
        errs.append(float(np.abs(r.u[-1] - ue)[inner].max()))
    assert errs[1] < errs[0] and errs[1] < 0.02


def test_local_friction_mode_stops_below_the_friction_angle():
    """friction_direction=local with zeta < delta: the pile spreads, then stops exactly, no creep."""
    sc = scene(t_max=15.0, friction_direction="local", zeta=20.0, delta=30.0)
    r = solve_1d(sc, ReferenceSettings.from_config(dict(dx_1d=0.04, progress=False, n_snapshots=4)))
    assert np.all(r.u[-1] == 0.0)
    assert np.array_equal(r.h[-1], r.h[-2])
    assert abs(r.stats["volume_error_rel"]) < 1e-13 and r.h.min() >= 0.0


def test_local_mode_matches_downslope_ahead_of_the_rear():
    """With zeta > delta the front half moves downslope (u > 0): both friction modes agree there; the rear, which
    first moves uphill (u < 0), is held back by the local friction and lags behind."""
    s = ReferenceSettings.from_config(dict(dx_1d=0.04, progress=False, n_snapshots=2))
    a = solve_1d(scene(0.5, "downslope"), s)
    b = solve_1d(scene(0.5, "local"), s)
    front = a.x > 0.5
    assert np.abs(a.h[-1] - b.h[-1])[front].max() < 5e-3
    assert a.diagnostics["runout"][-1] == b.diagnostics["runout"][-1]
    assert b.diagnostics["rear_x"][-1] > a.diagnostics["rear_x"][-1]


def test_1d_scene_through_the_cache(tmp_path):
    sys_scene = pytest.importorskip("avalanche_pinn.scenes.sh1d")
    from conftest import compose

    sc = sys_scene.SimilarityScene1D.from_config(compose(["case=sh1d_coupled"]).case)  # the case file over its base
    cfg = dict(dx_1d=0.05, progress=False, n_snapshots=3, cache_dir=str(tmp_path))
    a = load_or_compute(sc, cfg)
    b = load_or_compute(sc, cfg)
    assert a.meta["from_cache"] is False and b.meta["from_cache"] is True
    assert a.y is None and a.v is None and a.h.shape == (3, len(a.x))
    assert np.array_equal(a.h, b.h)
