"""The 2D diagnosis's residual evaluator (studies/diagnose2d.py) on manufactured fields with known residuals."""
import math

import numpy as np
import pandas as pd
import pytest

from avalanche_pinn.physics.sh2d import Constants2D
from avalanche_pinn.studies import diagnose2d as d

G = 9.81
ZETA, DELTA, PHI = math.radians(15.0), math.radians(28.0), math.radians(24.0)


def constants(law: str, w_u: float = 1e-3) -> Constants2D:
    return Constants2D(G * math.sin(ZETA), 0.0, G * math.cos(ZETA), math.tan(DELTA), math.sin(PHI), w_u, 1e-2, law)


def grid(nt=5, nx=9, ny=7):
    return np.linspace(0.0, 0.4, nt), np.linspace(-0.1, 0.1, nx), np.linspace(-0.05, 0.05, ny)


def fields(h, u, v):
    t, x, y = grid()
    tt, xx, yy = np.meshgrid(t, x, y, indexing="ij")
    return d.grid_fields(h(tt, xx, yy), u(tt, xx, yy), v(tt, xx, yy), t, x, y)


@pytest.mark.parametrize("frame", ["eulerian", "flow_map"])
def test_rest_state_held_by_friction(frame):
    # h = 0.02 + 0.1 x at rest: the driving force per unit mass g_x - g_z h_x = g_z (tan 15 deg - 0.1) is within
    # the friction limit g_z tan 28 deg, so Coulomb holds it: the projection residual is 0; the regularised one is
    # the whole driving force (friction vanishes at U = 0)
    f = fields(lambda t, x, y: 0.02 + 0.1 * x, lambda t, x, y: 0 * x, lambda t, x, y: 0 * x)
    held = d.per_unit_mass(f, constants("projection"), frame)
    assert np.abs(held["x"]).max() < 1e-12 and np.abs(held["y"]).max() < 1e-12
    free = d.per_unit_mass(f, constants("regularized"), frame)
    c = constants("regularized")
    expected = -(c.g_x - c.g_z * 0.1) / G  # R_x / (h g) = (g_z h_x - g_x) / g
    np.testing.assert_allclose(free["x"], expected, rtol=1e-10)
    assert abs(expected) > 0.1  # the rest state is far from a solution of the regularised law
    if frame == "eulerian":
        assert np.abs(held["mass"]).max() < 1e-12


def test_rest_state_beyond_friction_limit_is_not_held():
    # a slope steeper than friction can hold (h_x = -0.5: driving g_z (0.27 + 0.5) > g_z 0.53): the projection
    # residual is what friction cannot supply, |F| - r per unit mass, along F
    f = fields(lambda t, x, y: 0.06 - 0.5 * x, lambda t, x, y: 0 * x, lambda t, x, y: 0 * x)
    c = constants("projection")
    r = d.per_unit_mass(f, c, "eulerian")
    excess = (c.g_x + c.g_z * 0.5 - c.g_z * c.tan_delta) / G
    np.testing.assert_allclose(-r["x"], excess, rtol=1e-10)


def test_sliding_layer_and_growing_depth():
    # a uniform layer sliding at U = 0.5 m/s: g_x - tan(delta) g_z times U / |U| per unit mass, regularised (|U| ~
    # sqrt(U^2 + w_U^2)) or, for Coulomb's projection, exactly 1 (the whole limit r opposes the motion)
    speed = 0.5
    f = fields(lambda t, x, y: 0.01 + 0 * x, lambda t, x, y: speed + 0 * x, lambda t, x, y: 0 * x)
    for law in ("regularized", "projection"):
        c = constants(law)
        direction = 1.0 if law == "projection" else speed / math.sqrt(speed**2 + c.velocity_smoothing**2)
        expected = -(c.g_x - c.tan_delta * c.g_z * direction) / G
        for frame in ("eulerian", "flow_map"):
            r = d.per_unit_mass(f, c, frame)
            np.testing.assert_allclose(r["x"], expected, rtol=1e-10)
            np.testing.assert_allclose(r["y"], 0.0, atol=1e-12)
    # h = H (1 + a t) at rest: the mass residual per unit mass is a / (1 + a t), central differences exact in t
    a = 2.0
    f = fields(lambda t, x, y: 0.01 * (1 + a * t), lambda t, x, y: 0 * x, lambda t, x, y: 0 * x)
    r = d.per_unit_mass(f, constants("projection"), "eulerian")
    t = grid()[0]
    np.testing.assert_allclose(r["mass"], (a / (1 + a * t))[:, None, None] * np.ones_like(r["mass"]), rtol=1e-10)


def test_weighted_rms_and_regions():
    values = np.array([1.0, 3.0, 100.0])
    weight = np.array([1.0, 1.0, 2.0])
    assert d.weighted_rms(values, weight, np.array([True, True, False])) == pytest.approx(math.sqrt(5.0))
    assert math.isnan(d.weighted_rms(values, weight, np.zeros(3, bool)))
    h = np.array([0.01, 0.01, 0.01, 0.0])
    h_ref = np.array([0.01, 0.01, 0.0, 0.01])
    speed = np.array([0.0, 0.2, 0.0, 0.0])
    masks = d.region_masks(h, h_ref, speed, H0=0.2)
    assert masks["ref_rest"].tolist() == [True, False, False, False]
    assert masks["ref_moving"].tolist() == [False, True, False, False]
    assert masks["ref_dry"].tolist() == [False, False, True, False]


def test_report_from_residual_rows(tmp_path):
    # rows from the evaluator itself, then the summary and the rendered report.md
    f = fields(lambda t, x, y: 0.02 + 0.1 * x, lambda t, x, y: 0 * x, lambda t, x, y: 0 * x)
    t = grid()[0]
    h = f.h.numpy()
    rows = d.residual_rows("reference", "central_differences", f, t, h, np.zeros_like(h),
                           {"regularized": constants("regularized"), "projection": constants("projection")}, 0.2)
    pd.DataFrame(rows).assign(case="c4").to_csv(tmp_path / "residuals.csv", index=False)
    text = d.report(tmp_path)
    summary = pd.read_csv(tmp_path / "residual_summary.csv")
    rest = summary[(summary.region == "ref_rest") & (summary.frame == "eulerian")
                   & (summary.phase == "0.05 < t < 0.47 s")].set_index("friction_law")
    assert rest.loc["projection", "snapshots"] == 4  # t = 0.1, 0.2, 0.3, 0.4 of the five
    assert rest.loc["projection", "rms_momentum_g"] < 1e-12 < rest.loc["regularized", "rms_momentum_g"]
    assert "RMS momentum (g)" in text and (tmp_path / "manifest.json").is_file()


def test_bad_input_exits_2_before_work(tmp_path, capsys):
    out = tmp_path / "out"
    assert d.main(["fixed-point", "--settings", "bogus", "--out", str(out)]) == 2
    assert d.main(["fixed-point", "--steps", "0", "--out", str(out)]) == 2
    assert d.main(["yardstick", "--run", str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert d.main(["report", "--out", str(out)]) == 2
    assert d.main(["yardstick", "--case", "nope", "--out", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all(line.startswith("error: ") for line in err)


def test_creep_landscape_of_a_held_slope():
    # a held slope creeping at speed s along its driving force F: the projection residual is 0 at s = 0, and for
    # s >> w_U both laws tend to the sliding residual |r - |F|| per unit mass, whatever s (a flat landscape)
    from types import SimpleNamespace

    from avalanche_pinn.reference.api import ReferenceResult

    t, x, y = grid()
    tt, xx, yy = np.meshgrid(t, x, y, indexing="ij")
    h = 0.02 + 0.1 * xx
    ref = ReferenceResult(x=x, y=y, t=t, h=h, u=0 * h, v=0 * h)
    scene = SimpleNamespace(H0=0.2, g_x=G * math.sin(ZETA), g_y=0.0, g_z=G * math.cos(ZETA), delta=DELTA, phi=PHI)
    rows = pd.DataFrame(d.creep_rows(ref, scene, {"velocity_smoothing": 1e-3, "shear_smoothing": 1e-2}, 0.4))
    rows = rows[rows.velocity_smoothing == 1e-3].set_index(["friction_law", "creep_speed_m_s"])
    c = constants("regularized")
    driving = (c.g_x - c.g_z * 0.1) / G
    sliding = (c.g_z * c.tan_delta - (c.g_x - c.g_z * 0.1)) / G
    assert rows.loc[("projection", 0.0), "rms_momentum_g"] == pytest.approx(0.0, abs=1e-12)
    assert rows.loc[("regularized", 0.0), "rms_momentum_g"] == pytest.approx(driving, rel=1e-9)
    for law in ("regularized", "projection"):
        assert rows.loc[(law, 0.3), "rms_momentum_g"] == pytest.approx(sliding, rel=1e-4)
        assert rows.loc[(law, 0.03), "rms_momentum_g"] == pytest.approx(sliding, rel=1e-3)


def test_score_refuses_unfinished_runs(tmp_path, capsys):
    out = tmp_path / "out"
    assert d.main(["score", "--runs", str(tmp_path), "--label", "x", "--out", str(out)]) == 2
    assert not out.exists()
    assert capsys.readouterr().err.startswith("error: --runs")


def test_fit_cache_is_read_back_without_fitting(tmp_path):
    # a cached fit of the same case, seed, steps, batch and overrides is returned as saved: no network, no reference
    import torch

    saved = {"state": {"w": torch.ones(2)}, "history": [{"step": 0, "loss_h": 1.0}], "fit_time_s": 12.5}
    torch.save(saved, tmp_path / "fit_c4_seed3_40x64_data.n_collocation-500.pt")
    state, history, seconds = d.fitted_state("c4", 3, 40, 64, ["data.n_collocation=500"], None, tmp_path)
    assert torch.equal(state["w"], torch.ones(2)) and history == saved["history"] and seconds == 12.5
