"""Stress: the finite-volume reference (1D and 2D) under the conditions that break such solvers.

Accelerating slopes (zeta > delta: 30, 35 deg), frictionless beds (delta -> 0), very thin (H0 = 1e-4 m) and tall
piles, coarse and fine grids, CFL at its limit, stopping for zeta < delta; property-based over (zeta, delta, phi, H0,
R0). Every run must keep h >= 0, stay finite, and conserve volume + outflow to round-off. Blow-up detection: a NaN
injected into a stage, a forced time step past the CFL limit and a sudden speed jump must each raise SolverBlowUp
naming the time, the step and the cell. The heavy variants are marked `slow` (run by `make stress`, not by CI).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from avalanche_pinn.reference import ReferenceSettings  # noqa: E402
from avalanche_pinn.reference import solver1d, solver2d  # noqa: E402
from avalanche_pinn.reference.numerics import earth_pressure_coefficients  # noqa: E402
from avalanche_pinn.reference.solver1d import solve_1d  # noqa: E402
from avalanche_pinn.reference.solver2d import Grid2D, SolverBlowUp, solve_2d  # noqa: E402
from avalanche_pinn.scenes.scene2d import build_scene2d  # noqa: E402

pytestmark = pytest.mark.stress

VOLUME_TOL = 1e-12  # relative; measured ~1e-16
EPS_1D = 0.8942173862677666  # conf/case/sh1d_coupled.yaml


# ---------------------------------------------------------------------------------------------------- scenes
def pile(**over):
    """A Maeno-type cylinder (C4's constants unless overridden) on the C1-C4 domain, released at rest."""
    c = dict(name="stress", kind="pile2d", zeta_deg=15.0, delta_deg=28.0, phi_deg=24.0, g_m_s2=9.81,
             rho_kg_m3=1481.0, H0_m=0.215, R0_m=0.05, x_min=-0.4, x_max=0.8, y_min=-0.4, y_max=0.4, t_max=0.4)
    c.update(over)
    return build_scene2d(c)


def ref(**over):
    base = dict(dx=0.02, progress=False, cache=False, n_snapshots=5)
    base.update(over)
    return ReferenceSettings.from_config(base)


def scene1d(zeta=35.0, delta=30.0, H0=1.0, R0=1.0, t_max=1.0, friction="downslope", shape="parabola",
            x_min=-8.0, x_max=10.0, eps=EPS_1D):
    """The non-dimensional 1D scene: a parabolic cap H0 (1 - (x/R0)^2)_+ (the similarity IC for H0 = R0 = 1) or a
    box H0 on |x| < R0 (a dam break on both sides)."""
    if shape == "parabola":
        def h0(x):
            return H0 * np.clip(1.0 - (x / R0) ** 2, 0.0, None)
    else:
        def h0(x):
            return H0 * (np.abs(x) < R0) + 0.0 * x
    return SimpleNamespace(zeta=math.radians(zeta), delta=math.radians(delta), eps=eps, x_min=x_min, x_max=x_max,
                           t_max=t_max, friction_direction=friction, initial_depth=h0, H0=H0, dimension=1)


def ref1d(**over):
    base = dict(dx_1d=0.04, progress=False, cache=False, n_snapshots=5)
    base.update(over)
    return ReferenceSettings.from_config(base)


# ---------------------------------------------------------------------------------------------------- invariants
def check_2d(r, label=""):
    """h >= 0, finite fields and stats, volume + outflow conserved to round-off at every diagnostics row."""
    assert np.isfinite(r.h).all() and np.isfinite(r.u).all() and np.isfinite(r.v).all(), label
    assert r.h.min() >= 0.0, label
    d = r.diagnostics
    for k, col in d.items():  # runout, rear_x and centroid_x too, also once everything has left
        assert np.isfinite(col).all(), (label, k)
    v0 = r.stats["volume_initial_m3"]
    assert v0 > 0
    assert np.max(np.abs(d["volume"] + d["outflow"] - v0)) <= VOLUME_TOL * v0, label
    assert abs(r.stats["volume_error_rel"]) <= VOLUME_TOL, label
    assert d["outflow"].min() >= -VOLUME_TOL * v0, label  # open boundaries only let mass out
    assert math.isfinite(r.stats["courant_post_max"]) and r.stats["courant_max"] <= 1.0 + 1e-12, label


def check_1d(r, label=""):
    assert np.isfinite(r.h).all() and np.isfinite(r.u).all(), label
    assert r.h.min() >= 0.0, label
    d = r.diagnostics
    v0 = r.stats["volume_initial"]
    assert v0 > 0
    assert np.max(np.abs(d["volume"] + d["outflow"] - v0)) <= VOLUME_TOL * v0, label
    assert abs(r.stats["volume_error_rel"]) <= VOLUME_TOL, label
    assert math.isfinite(r.stats["courant_post_max"]) and r.stats["courant_max"] <= 1.0 + 1e-12, label


def check_rest_2d(r):
    """The deposit has come exactly to rest: nothing moves, the last snapshots are identical to the last bit."""
    assert r.stats["stationary_at_end"]
    assert np.all(r.u[-1] == 0.0) and np.all(r.v[-1] == 0.0)
    assert np.array_equal(r.h[-1], r.h[-2])
    assert r.diagnostics["mean_speed"][-1] == 0.0


def speed_2d(r, k=-1):
    return float(np.sqrt(r.u[k] ** 2 + r.v[k] ** 2).max())


# ---------------------------------------------------------------------------------------------------- 2D conditions
CONDITIONS_2D = {
    # name: (scene overrides, settings overrides)
    "accelerating_30": (dict(zeta_deg=30.0), {}),
    "accelerating_35": (dict(zeta_deg=35.0), {}),
    "frictionless_30": (dict(zeta_deg=30.0, delta_deg=0.0), {}),
    "nearly_frictionless_35": (dict(zeta_deg=35.0, delta_deg=1e-3), {}),
    "frictionless_flat": (dict(zeta_deg=0.0, delta_deg=0.0, phi_deg=0.0), {}),
    "thin_H0_1e-4": (dict(zeta_deg=35.0, H0_m=1e-4), {}),
    "thin_H0_1e-4_frictionless": (dict(zeta_deg=35.0, delta_deg=0.0, H0_m=1e-4), {}),
    "tall_H0_1m": (dict(zeta_deg=35.0, H0_m=1.0), {}),
    "tall_H0_3m_frictionless": (dict(zeta_deg=30.0, delta_deg=0.0, H0_m=3.0, t_max=0.2), {}),
    "coarse_dx_5cm": (dict(zeta_deg=35.0), dict(dx=0.05)),
    "fine_dx_5mm": (dict(zeta_deg=35.0, t_max=0.1), dict(dx=0.005)),
    "cfl_1": (dict(zeta_deg=35.0), dict(cfl=1.0)),
    "cfl_1_first_order": (dict(zeta_deg=35.0, delta_deg=0.0), dict(cfl=1.0, order=1)),
    "cfl_1_vanleer_frictionless": (dict(zeta_deg=35.0, delta_deg=0.0), dict(cfl=1.0, limiter="vanleer")),
    "cfl_1_titan2d_like": (dict(zeta_deg=35.0), dict(cfl=1.0, order=1, earth_pressure="active_passive",
                                                      stopping="none", sign_dead_zone=0.01)),
}


@pytest.mark.parametrize("name", list(CONDITIONS_2D))
def test_2d_positive_finite_conservative_under_stress(name):
    scene_over, set_over = CONDITIONS_2D[name]
    r = solve_2d(pile(**scene_over), ref(**set_over))
    check_2d(r, name)
    if scene_over.get("zeta_deg", 15.0) > scene_over.get("delta_deg", 28.0) and scene_over.get("zeta_deg", 15.0) > 0:
        # accelerating: still moving at t_max (mean speed of what is left in the domain > 0)
        assert not r.stats["stationary_at_end"] and r.diagnostics["mean_speed"][-1] > 0.0, name


def test_2d_steep_slope_empties_the_domain_with_finite_diagnostics():
    """At 60 deg the pile leaves through the downslope boundary: the rows after it has gone keep finite runout,
    rear_x and centroid_x (the domain's downslope edge), as the diagnostics promise."""
    scene = pile(zeta_deg=60.0, t_max=1.0)
    r = solve_2d(scene, ref(dx=0.02, diag_dt=0.02))
    check_2d(r, "60 deg")
    d = r.diagnostics
    gone = d["wetted_area"] == 0
    assert gone.any() and d["outflow"][-1] > 0.99 * r.stats["volume_initial_m3"]
    for key in ("runout", "rear_x", "centroid_x"):  # inside the domain, defined from what is left
        assert ((d[key] >= scene.x_min) & (d[key] <= scene.x_max + 1e-12)).all(), key
    assert d["runout"][-1] == pytest.approx(scene.x_max) and d["rear_x"][-1] == pytest.approx(scene.x_max)


def test_2d_frictionless_pile_accelerates_at_g_sin_zeta():
    """delta = 0, phi = 0: the centre of mass moves like a free body, x_c'' = g sin(zeta) (the pressure forces cancel
    in the volume integral while nothing has left the domain). Discretely only to ~0.3 %: the HLL mass flux is not
    the cells' hu, and cells below h_dry drop their momentum."""
    scene = pile(zeta_deg=30.0, delta_deg=0.0, phi_deg=0.0, t_max=0.2, x_max=1.2, y_min=-0.6, y_max=0.6)
    r = solve_2d(scene, ref(dx=0.01))
    check_2d(r)
    d = r.diagnostics
    assert d["outflow"][-1] == 0.0
    x0 = d["centroid_x"][0]
    expected = x0 + 0.5 * scene.g_x * d["time"] ** 2
    assert np.max(np.abs(d["centroid_x"] - expected)) < 0.01 * (expected[-1] - x0)  # measured 0.30 %


def test_2d_flat_frictionless_pile_stays_symmetric_and_centred():
    """zeta = 0, delta = 0: no preferred direction: the centroid stays put, the pile stays symmetric in x and y."""
    scene = pile(zeta_deg=0.0, delta_deg=0.0, phi_deg=0.0, x_min=-0.4, x_max=0.4, t_max=0.15)
    r = solve_2d(scene, ref(dx=0.02))
    check_2d(r)
    assert np.max(np.abs(r.diagnostics["centroid_x"])) < 1e-12
    assert np.max(np.abs(r.h - r.h[:, ::-1, :])) <= 1e-14
    assert np.max(np.abs(r.h - r.h[:, :, ::-1])) <= 1e-14


@pytest.mark.parametrize("over", [dict(zeta_deg=10.0, delta_deg=28.0), dict(zeta_deg=20.0, delta_deg=28.0, H0_m=0.5),
                                  dict(zeta_deg=15.0, delta_deg=28.0, H0_m=1e-4),
                                  dict(zeta_deg=25.0, delta_deg=35.0, phi_deg=40.0)])
def test_2d_deposit_comes_exactly_to_rest_below_the_friction_angle(over):
    r = solve_2d(pile(t_max=1.5, **over), ref(dx=0.02))
    check_2d(r)
    check_rest_2d(r)


def test_2d_resting_deposit_stays_put_at_cfl_1():
    r = solve_2d(pile(zeta_deg=10.0, t_max=1.0), ref(dx=0.02, cfl=1.0))
    check_2d(r)
    check_rest_2d(r)


# ---------------------------------------------------------------------------------------------------- 1D conditions
CONDITIONS_1D = {
    "accelerating_30": (dict(zeta=30.0, delta=20.0), {}),
    "accelerating_35": (dict(zeta=35.0, delta=30.0, t_max=4.0), {}),
    "accelerating_35_local": (dict(zeta=35.0, delta=30.0, friction="local", t_max=4.0), {}),
    "frictionless_35": (dict(zeta=35.0, delta=0.0, t_max=3.0), {}),
    "frictionless_flat_dam_break": (dict(zeta=0.0, delta=0.0, shape="box", t_max=3.0), {}),
    "thin_H0_1e-4": (dict(zeta=35.0, delta=0.0, H0=1e-4, t_max=3.0), {}),
    "thin_H0_1e-4_dam_break": (dict(zeta=30.0, delta=0.0, H0=1e-4, shape="box", t_max=3.0), {}),
    "tall_H0_100": (dict(zeta=35.0, delta=30.0, H0=100.0, t_max=0.5), {}),
    "coarse_dx_0.5": (dict(zeta=35.0, delta=30.0, t_max=4.0), dict(dx_1d=0.5)),
    "fine_dx_0.0025": (dict(zeta=35.0, delta=30.0, t_max=1.0), dict(dx_1d=0.0025)),
    "cfl_1": (dict(zeta=35.0, delta=0.0, shape="box", t_max=3.0), dict(cfl=1.0)),
    "cfl_1_first_order_local": (dict(zeta=30.0, delta=10.0, shape="box", friction="local", t_max=3.0),
                                dict(cfl=1.0, order=1)),
    "cfl_1_mc": (dict(zeta=35.0, delta=30.0, t_max=4.0), dict(cfl=1.0, limiter="mc")),
}


@pytest.mark.parametrize("name", list(CONDITIONS_1D))
def test_1d_positive_finite_conservative_under_stress(name):
    scene_over, set_over = CONDITIONS_1D[name]
    r = solve_1d(scene1d(**scene_over), ref1d(**set_over))
    check_1d(r, name)


@pytest.mark.parametrize("zeta, delta, H0, shape", [(20.0, 30.0, 1.0, "parabola"), (10.0, 30.0, 1e-4, "box"),
                                                    (0.0, 20.0, 5.0, "box"), (25.0, 30.0, 1.0, "parabola")])
def test_1d_local_friction_comes_exactly_to_rest_below_the_friction_angle(zeta, delta, H0, shape):
    """(25, 30): decelerates at only sin(delta - zeta) / cos(delta) = 0.10 and stops at t = 16.7 (measured)."""
    r = solve_1d(scene1d(zeta=zeta, delta=delta, H0=H0, shape=shape, friction="local", t_max=20.0, x_max=15.0),
                 ref1d(n_snapshots=11))
    check_1d(r)
    assert np.all(r.u[-1] == 0.0) and np.array_equal(r.h[-1], r.h[-2])
    assert r.diagnostics["mean_speed"][-1] == 0.0


# ---------------------------------------------------------------------------------------------------- property-based
ANGLE = st.floats(0.0, 45.0)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(zeta=ANGLE, delta=st.floats(0.0, 40.0), phi=st.floats(0.0, 45.0), H0=st.floats(1e-4, 1.0),
       R0=st.floats(0.03, 0.12), cfl=st.sampled_from([0.45, 0.9, 1.0]),
       mode=st.sampled_from(["unity", "titan2d_like"]))
def test_2d_invariants_for_any_physical_scene(zeta, delta, phi, H0, R0, cfl, mode):
    over = dict(cfl=cfl)
    if mode == "titan2d_like":
        # k_act <= 0 where delta exceeds phi by ~13-27 deg: see the test below
        assume(earth_pressure_coefficients(math.radians(phi), math.radians(delta))[0] > 0.0)
        over.update(earth_pressure="active_passive", stopping="none", order=1, sign_dead_zone=0.01)
    r = solve_2d(pile(zeta_deg=zeta, delta_deg=delta, phi_deg=phi, H0_m=H0, R0_m=R0, t_max=0.25), ref(**over))
    check_2d(r, (zeta, delta, phi, H0, R0, cfl, mode))


@pytest.mark.parametrize("phi, delta", [(0.0, 27.0), (20.0, 36.0), (24.0, 40.0)])
def test_2d_titan2d_like_negative_active_coefficient_is_refused_up_front(phi, delta):
    """Found by the property test above: TITAN2D's |.| variant of the Savage-Hutter k_act/pass
    (numerics.earth_pressure_coefficients, needed because delta > phi) gives k_act <= 0 once delta exceeds phi by
    ~13-27 deg (phi = 24: delta >= 38). c = sqrt(k g_z h) would be NaN in the first expanding cell, so the solver
    refuses the setting before any step with a one-line reason."""
    assert earth_pressure_coefficients(math.radians(phi), math.radians(delta))[0] <= 0.0
    scene = pile(zeta_deg=10.0, delta_deg=delta, phi_deg=phi, t_max=0.2)
    with pytest.raises(ValueError, match=r"k_act=.*<= 0.*earth_pressure=unity"):
        solve_2d(scene, ref(earth_pressure="active_passive", stopping="none", order=1))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(zeta=st.floats(0.0, 25.0), gap=st.floats(5.0, 15.0), phi=st.floats(10.0, 45.0), H0=st.floats(1e-4, 0.5),
       R0=st.floats(0.03, 0.1))
def test_2d_deposit_stops_for_any_scene_below_the_friction_angle(zeta, gap, phi, H0, R0):
    """zeta <= delta - 5 deg: whatever the pile, it comes exactly to rest within 2 s."""
    r = solve_2d(pile(zeta_deg=zeta, delta_deg=zeta + gap, phi_deg=phi, H0_m=H0, R0_m=R0, t_max=2.0), ref())
    check_2d(r)
    check_rest_2d(r)


def test_2d_pile_that_never_moves_is_reported_at_rest():
    """Found by the property test above: a thin pile on a flat bed whose rim the centred-slope yield test calls unheld
    while the scheme's friction holds it. It never moves; the solver must say so (stationary_at_end) after one step
    instead of stepping to t_max."""
    r = solve_2d(pile(zeta_deg=0.0, delta_deg=12.0, phi_deg=10.0, H0_m=0.0078125, R0_m=0.05078125, t_max=2.0), ref())
    check_2d(r)
    check_rest_2d(r)
    assert np.array_equal(r.h[-1], r.h[0])
    assert r.stats["steps"] == 1


@settings(max_examples=20, deadline=None)
@given(zeta=ANGLE, delta=st.floats(0.0, 40.0), H0=st.floats(1e-4, 10.0), R0=st.floats(0.3, 2.0),
       friction=st.sampled_from(["downslope", "local"]), shape=st.sampled_from(["parabola", "box"]),
       cfl=st.sampled_from([0.45, 0.9, 1.0]))
def test_1d_invariants_for_any_physical_scene(zeta, delta, H0, R0, friction, shape, cfl):
    r = solve_1d(scene1d(zeta=zeta, delta=delta, H0=H0, R0=R0, friction=friction, shape=shape, t_max=1.0),
                 ref1d(dx_1d=0.05, cfl=cfl))
    check_1d(r, (zeta, delta, H0, R0, friction, shape, cfl))


@settings(max_examples=8, deadline=None)
@given(zeta=st.floats(0.0, 25.0), gap=st.floats(8.0, 20.0), H0=st.floats(1e-4, 2.0), R0=st.floats(0.3, 2.0),
       shape=st.sampled_from(["parabola", "box"]))
def test_1d_local_friction_stops_for_any_scene_below_the_friction_angle(zeta, gap, H0, R0, shape):
    """zeta <= delta - 8 deg (a deceleration >= 0.13 in units of g): every pile stops within t = 30."""
    r = solve_1d(scene1d(zeta=zeta, delta=zeta + gap, H0=H0, R0=R0, friction="local", shape=shape, t_max=30.0,
                         x_min=-20.0, x_max=30.0), ref1d(dx_1d=0.05, n_snapshots=11))
    check_1d(r)
    assert np.all(r.u[-1] == 0.0) and np.array_equal(r.h[-1], r.h[-2])


# ---------------------------------------------------------------------------------------------------- detection
def _inject_2d(monkeypatch, at_call, field, cell, value, persistent=False):
    """Wrap solver2d.explicit_stage: on its `at_call`-th call (1-based; 2 calls per step, the 2nd is the RK2
    average's stage; with `persistent`, on every call from then on) set the output `field` ('h' | 'hu' | 'hv') at
    box cell `cell` to `value` (or multiply if value is a ('x', factor) pair) and mark the cell as not held by
    friction."""
    real = solver2d.explicit_stage
    calls = {"n": 0}
    k = {"h": 0, "hu": 1, "hv": 2}[field]

    def stage(*args, **kwargs):
        out = list(real(*args, **kwargs))
        calls["n"] += 1
        if calls["n"] == at_call or (persistent and calls["n"] > at_call):
            a = out[k].copy()
            a[cell] = a[cell] * value[1] if isinstance(value, tuple) else value
            out[k] = a
            if out[4] is not None:
                held = out[4].copy()
                held[cell] = False
                out[4] = held
        return tuple(out)

    monkeypatch.setattr(solver2d, "explicit_stage", stage)
    return calls


def _c4_scene():
    return pile(zeta_deg=35.0, t_max=0.2)


@pytest.mark.parametrize("field, value", [("h", np.nan), ("hu", np.inf), ("hv", -np.inf)])
def test_2d_non_finite_state_is_reported_with_time_step_and_cell(monkeypatch, field, value):
    scene = _c4_scene()
    s = ref(wet_box=False)  # the working box is the whole domain: box cell == grid cell
    grid = Grid2D.for_scene(scene, s.dx)
    i, j = int(np.argmin(np.abs(grid.x - 0.02))), int(np.argmin(np.abs(grid.y - 0.01)))
    step = 7
    _inject_2d(monkeypatch, 2 * step, field, (i, j), value)
    with pytest.raises(SolverBlowUp) as e:
        solve_2d(scene, s)
    err = e.value
    assert isinstance(err, FloatingPointError)  # the old contract
    assert err.reason == "non-finite" and err.quantity == field and err.step == step
    assert err.cell == (i, j) and err.position == (pytest.approx(grid.x[i]), pytest.approx(grid.y[j]))
    assert 0.0 < err.t_start < err.t < scene.t_max
    msg = str(err)
    assert f"step {step}" in msg and f"cell (i, j) = ({i}, {j})" in msg and f"t={err.t:.6g} s" in msg
    assert f"{grid.x[i]:.6g}" in msg and f"{grid.y[j]:.6g}" in msg
    assert ("non-finite depth" if field == "h" else f"non-finite {field}") in msg


def test_2d_non_finite_state_is_found_in_the_active_box(monkeypatch):
    """Same with the active box on: the reported cell is the grid cell, not the box-relative index."""
    scene = _c4_scene()
    s = ref()
    grid = Grid2D.for_scene(scene, s.dx)
    real_stage, real_bbox = solver2d.explicit_stage, solver2d.active_bbox
    seen = {"calls": 0}

    def bbox(*args, **kwargs):
        b = real_bbox(*args, **kwargs)
        if b is not None:
            seen["offset"] = (b[0], b[2])
        return b

    def stage(*args, **kwargs):
        out = list(real_stage(*args, **kwargs))
        seen["calls"] += 1
        if seen["calls"] == 10:  # step 5, second stage
            a = out[0].copy()
            a[3, 2] = np.nan  # box cell (3, 2)
            out[0] = a
            seen["target"] = (seen["offset"][0] + 3, seen["offset"][1] + 2)
        return tuple(out)

    monkeypatch.setattr(solver2d, "explicit_stage", stage)
    monkeypatch.setattr(solver2d, "active_bbox", bbox)
    with pytest.raises(SolverBlowUp) as e:
        solve_2d(scene, s)
    assert min(seen["offset"]) > 0  # the box really is a sub-box
    i, j = seen["target"]
    assert e.value.cell == (i, j) and e.value.step == 5
    assert e.value.position == (pytest.approx(grid.x[i]), pytest.approx(grid.y[j]))


def test_2d_non_finite_initial_depth_is_reported_before_the_first_step():
    scene = _c4_scene()
    s = ref()
    grid = Grid2D.for_scene(scene, s.dx)
    h0 = solver2d.cell_average_initial_depth(scene, grid, 2)
    h0[40, 7] = np.nan  # in the dry region: no step would ever touch it
    with pytest.raises(SolverBlowUp) as e:
        solve_2d(scene, s, h0=h0)
    assert e.value.cell == (40, 7) and e.value.step == 0 and e.value.t == 0.0 and e.value.quantity == "h"


def test_2d_forced_time_step_past_the_cfl_limit_is_reported():
    """ReferenceSettings built directly skips validation: cfl = 3 forces dt 3x past the limit. The solver refuses
    before the first step, naming the fastest cell (a pile at rest: the deepest, c = sqrt(g_z H0))."""
    scene = _c4_scene()
    # (diag_dt and n_snapshots wide: the step is not cut short by an output time)
    s = ReferenceSettings(dx=0.02, cfl=3.0, progress=False, cache=False, n_snapshots=2, diag_dt=1.0)
    with pytest.raises(SolverBlowUp) as e:
        solve_2d(scene, s)
    err = e.value
    assert err.reason == "cfl" and err.step == 1 and err.t == 0.0
    assert err.courant == pytest.approx(3.0)
    grid = Grid2D.for_scene(scene, s.dx)
    i, j = err.cell
    assert math.hypot(grid.x[i], grid.y[j]) < scene.R0  # inside the pile
    assert err.value == pytest.approx(2 * math.sqrt(scene.g_z * scene.H0) / s.dx, rel=0.05)
    assert "CFL violation" in str(err) and "reference.cfl=3" in str(err) and f"cell (i, j) = ({i}, {j})" in str(err)


@pytest.mark.parametrize("last", [False, True])
def test_2d_sudden_speed_jump_is_reported_as_a_blow_up(monkeypatch, last):
    """A finite but absurd momentum (x 1e4 in one cell: speeds grow 1e4-fold within a step) is caught by the
    check on the state the step produced: once, the step is redone with a smaller dt (STEP_RETRIES) and the run goes
    on; every time, it is reported at the next step, or after the loop when it is the last step."""
    scene = _c4_scene()
    s = ref(wet_box=False)
    healthy = solve_2d(scene, s).stats
    n_steps = healthy["steps"]
    assert healthy["retried_steps"] == 0
    grid = Grid2D.for_scene(scene, s.dx)
    i, j = int(np.argmin(np.abs(grid.x - 0.1))), int(np.argmin(np.abs(grid.y)))
    step = n_steps if last else 9
    with monkeypatch.context() as once:
        _inject_2d(once, 2 * step, "hu", (i, j), ("x", 1e4))
        assert solve_2d(scene, s).stats["retried_steps"] == 1
    _inject_2d(monkeypatch, 2 * step, "hu", (i, j), ("x", 1e4), persistent=True)
    with pytest.raises(SolverBlowUp) as e:
        solve_2d(scene, s)
    err = e.value
    assert err.reason == "cfl" and err.step == step and err.cell == (i, j)
    assert err.courant > solver2d.BLOWUP_COURANT
    assert "blow-up" in str(err) and f"step {step}" in str(err)


def test_2d_blow_up_threshold_is_live(monkeypatch):
    """With the threshold below what a healthy run reaches, the same healthy run must be stopped: the check runs."""
    scene = _c4_scene()
    r = solve_2d(scene, ref())
    monkeypatch.setattr(solver2d, "BLOWUP_COURANT", 0.5 * r.stats["courant_post_max"])
    monkeypatch.setattr(solver2d, "STEP_RETRIES", 0)  # a redone step would pass the lowered threshold
    with pytest.raises(SolverBlowUp, match="blow-up"):
        solve_2d(scene, ref())


def test_2d_thin_pile_whose_rim_starts_late_comes_to_rest():
    """Found by the property test below it (the seed of a clean clone's CI run): a 16 mm pile on a 6 deg slope whose
    upslope rim starts moving in the second step put ~16 m/s into a 1e-6 m cell at a dt within the CFL limit of the
    state it started from (Courant 33 on the state it produced): the step is redone at a smaller dt and the deposit
    comes to rest."""
    r = solve_2d(pile(zeta_deg=6.0, delta_deg=12.0, phi_deg=10.0, H0_m=0.015625, R0_m=0.09765625, t_max=2.0), ref())
    check_2d(r)
    check_rest_2d(r)
    assert r.stats["retried_steps"] >= 1
    assert r.stats["courant_post_max"] <= solver2d.BLOWUP_COURANT


def test_1d_non_finite_state_is_reported_with_time_step_and_cell(monkeypatch):
    sc = scene1d(zeta=35.0, delta=30.0, t_max=1.0)
    s = ref1d()
    real = solver1d._stage
    calls = {"n": 0}
    step, i = 6, 205  # x = 0.22: inside the pile

    def stage(*args):
        h, hu, b, held = real(*args)
        calls["n"] += 1
        if calls["n"] == 2 * step:
            hu = hu.copy()
            hu[i] = np.nan
            if held is not None:
                held = held.copy()
                held[i] = False
        return h, hu, b, held

    monkeypatch.setattr(solver1d, "_stage", stage)
    with pytest.raises(SolverBlowUp) as e:
        solve_1d(sc, s)
    err = e.value
    x = sc.x_min + (i + 0.5) * s.dx_1d
    assert err.reason == "non-finite" and err.quantity == "hu" and err.step == step and err.cell == (i,)
    assert err.position == (pytest.approx(x),) and 0.0 < err.t < sc.t_max
    assert f"cell i = {i}" in str(err) and f"x = {x:.6g}" in str(err) and f"step {step}" in str(err)


def test_1d_non_finite_initial_depth_and_forced_time_step_are_reported():
    sc = scene1d()
    h0 = np.zeros(450)
    h0[200:250] = 1.0
    h0[400] = np.inf
    with pytest.raises(SolverBlowUp) as e:
        solve_1d(sc, ref1d(), h0=h0)
    assert e.value.cell == (400,) and e.value.step == 0 and e.value.reason == "non-finite"
    with pytest.raises(SolverBlowUp) as e:
        solve_1d(sc, ReferenceSettings(dx_1d=0.04, cfl=1.5, progress=False, cache=False, n_snapshots=2, diag_dt=5.0))
    err = e.value
    assert err.reason == "cfl" and err.step == 1 and err.courant == pytest.approx(1.5) and err.t == 0.0
    assert abs(err.position[0]) < 0.04  # the parabola's crest, where c is largest


def test_1d_sudden_speed_jump_is_reported_as_a_blow_up(monkeypatch):
    sc = scene1d(zeta=35.0, delta=30.0, t_max=1.0)
    s = ref1d()
    real = solver1d._stage
    calls = {"n": 0}
    step, i = 12, 195  # x = -0.18

    def stage(*args):
        h, hu, b, held = real(*args)
        calls["n"] += 1
        if calls["n"] == 2 * step:
            hu = hu.copy()
            hu[i] *= 1e4
        return h, hu, b, held

    monkeypatch.setattr(solver1d, "_stage", stage)
    with pytest.raises(SolverBlowUp) as e:
        solve_1d(sc, s)
    assert e.value.reason == "cfl" and e.value.step == step and e.value.cell == (i,)


# ---------------------------------------------------------------------------------------------------- heavy variants
@pytest.mark.slow
@pytest.mark.parametrize("over, set_over", [
    (dict(zeta_deg=35.0, delta_deg=0.0, t_max=0.3), dict(dx=0.0025, cfl=1.0)),
    (dict(zeta_deg=35.0, H0_m=1e-4, t_max=0.6), dict(dx=0.0025)),
    (dict(zeta_deg=30.0, H0_m=1.0, t_max=0.5), dict(dx=0.005, cfl=1.0)),
    (dict(zeta_deg=35.0, delta_deg=28.0, t_max=0.95), dict(dx=0.005, cfl=0.99, limiter="mc")),
])
def test_2d_fine_grid_stress(over, set_over):
    check_2d(solve_2d(pile(**over), ref(**set_over)))


@pytest.mark.slow
def test_2d_fine_grid_deposit_comes_to_rest():
    r = solve_2d(pile(zeta_deg=15.0, t_max=1.2), ref(dx=0.005))
    check_2d(r)
    check_rest_2d(r)


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(zeta=ANGLE, delta=st.floats(0.0, 40.0), phi=st.floats(0.0, 45.0), H0=st.floats(1e-4, 3.0),
       R0=st.floats(0.02, 0.15), cfl=st.floats(0.1, 1.0), order=st.sampled_from([1, 2]),
       limiter=st.sampled_from(["minmod", "mc", "vanleer"]))
def test_2d_invariants_for_any_physical_scene_many(zeta, delta, phi, H0, R0, cfl, order, limiter):
    r = solve_2d(pile(zeta_deg=zeta, delta_deg=delta, phi_deg=phi, H0_m=H0, R0_m=R0, t_max=0.4),
                 ref(dx=0.01, cfl=cfl, order=order, limiter=limiter))
    check_2d(r, (zeta, delta, phi, H0, R0, cfl, order, limiter))


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(zeta=ANGLE, delta=st.floats(0.0, 40.0), H0=st.floats(1e-4, 100.0), R0=st.floats(0.1, 3.0),
       friction=st.sampled_from(["downslope", "local"]), shape=st.sampled_from(["parabola", "box"]),
       cfl=st.floats(0.1, 1.0), dx=st.sampled_from([0.2, 0.05, 0.01]))
def test_1d_invariants_for_any_physical_scene_many(zeta, delta, H0, R0, friction, shape, cfl, dx):
    r = solve_1d(scene1d(zeta=zeta, delta=delta, H0=H0, R0=R0, friction=friction, shape=shape, t_max=2.0),
                 ref1d(dx_1d=dx, cfl=cfl))
    check_1d(r, (zeta, delta, H0, R0, friction, shape, cfl, dx))
