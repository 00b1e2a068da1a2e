"""Finite-volume reference: positivity, conservation, symmetry, stopping, bad input, cache, observations."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from avalanche_pinn.reference import (  # noqa: E402
    ReferenceSettings,
    load_observations,
    load_or_compute,
    reference_hash,
    write_outputs,
)
from avalanche_pinn.reference.numerics import earth_pressure_coefficients  # noqa: E402
from avalanche_pinn.reference.solver2d import Grid2D, solve_2d  # noqa: E402
from avalanche_pinn.scenes.scene2d import build_scene2d  # noqa: E402
from conftest import run_cli  # noqa: E402


def pile_case(**over):
    c = dict(
        name="c4", kind="pile2d", zeta_deg=15.0, delta_deg=28.0, phi_deg=24.0, g_m_s2=9.81, mass_kg=2.5,
        rho_kg_m3=1481.0, H0_m=0.215, R0_m=0.05, x_min=-0.4, x_max=0.8, y_min=-0.4, y_max=0.4, t_max=0.95,
        profile_times_s=[0.0, 0.23, 0.47, 0.95], contour_times_s=[0.0, 0.23, 0.47, 0.95], observations=None,
        observation_points_m=[[-0.10, 0.0], [-0.05, 0.0], [0.05, 0.0], [0.10, 0.0], [0.25, 0.0], [0.0, -0.17],
                              [0.0, -0.07], [0.0, -0.01], [0.0, 0.09], [0.0, 0.13]],
    )
    c.update(over)
    return c


def settings(**over):
    base = dict(dx=0.02, progress=False, cache=False, n_snapshots=6)
    base.update(over)
    return ReferenceSettings.from_config(base)


@pytest.fixture(scope="module")
def c4_coarse():
    """C4 on a 2 cm grid (60 x 40 cells): the full window, fast."""
    scene = build_scene2d(pile_case())
    return scene, solve_2d(scene, settings(dx=0.02, n_snapshots=20))


@pytest.fixture(scope="module")
def c2_fine():
    scene = build_scene2d(pile_case(name="c2", mass_kg=1.0, H0_m=0.085, t_max=0.7, profile_times_s=[0.0, 0.7],
                                    contour_times_s=[0.7]))
    return scene, solve_2d(scene, settings(dx=0.01, n_snapshots=8))


# ---------------------------------------------------------------- scene
def test_scene_constants_and_initial_condition():
    scene = build_scene2d(pile_case())
    assert scene.g_x == pytest.approx(9.81 * math.sin(math.radians(15)))
    assert scene.g_z == pytest.approx(9.81 * math.cos(math.radians(15)))
    assert scene.wet_threshold == pytest.approx(0.215 / 50)
    assert scene.mass == 2.5
    assert scene.rho * scene.volume == pytest.approx(2.5, rel=0.01)  # the table's (M, H0, R0) are consistent
    x = np.array([0.0, 0.049, 0.051, 0.3])
    assert np.allclose(scene.initial_depth(x, np.zeros(4)), [0.215, 0.215, 0.0, 0.0])
    torch = pytest.importorskip("torch")
    ht = scene.initial_depth(torch.tensor([0.0, 0.051]), torch.tensor([0.0, 0.0]))
    assert torch.allclose(ht, torch.tensor([0.215, 0.0]))


def test_strip_scene_is_a_ridge_uniform_in_y():
    from conftest import compose

    scene = build_scene2d(compose(["case=pseudo2d_15"]).case)
    assert scene.kind == "strip2d" and scene.x_c == 0.40 and scene.H0 == 0.085 and scene.t_max == 0.55
    x = np.linspace(scene.x_min, scene.x_max, 201)[:, None]
    y = np.linspace(scene.y_min, scene.y_max, 5)[None, :]
    h = scene.initial_depth(x, y)
    assert h.shape == (201, 5) and np.all(h == h[:, :1])
    assert h.max() == pytest.approx(0.085, rel=1e-3)
    assert scene.initial_depth(np.array(0.4), np.array(0.3)) == pytest.approx(0.085)


# ---------------------------------------------------------------- solver properties
def test_positive_finite_and_conservative(c4_coarse):
    scene, r = c4_coarse
    assert np.isfinite(r.h).all() and np.isfinite(r.u).all() and np.isfinite(r.v).all()
    assert r.h.min() >= 0.0
    d = r.diagnostics
    v0 = d["volume"][0]
    # volume in the domain + what left through the open boundaries = initial volume, to round-off
    assert np.max(np.abs(d["volume"] + d["outflow"] - v0)) <= 1e-12 * v0
    assert abs(r.stats["volume_error_rel"]) < 1e-12
    assert r.stats["volume_initial_m3"] == pytest.approx(scene.volume, rel=0.02)


def test_y_symmetry_to_round_off(c4_coarse):
    _, r = c4_coarse
    assert np.max(np.abs(r.h - r.h[:, :, ::-1])) <= 1e-14
    assert np.max(np.abs(r.u - r.u[:, :, ::-1])) <= 1e-12
    assert np.max(np.abs(r.v + r.v[:, :, ::-1])) <= 1e-12


def test_deposit_comes_exactly_to_rest(c2_fine):
    """zeta < delta: the deposit stops, and stays put to the last bit (no numerical creep)."""
    scene, r = c2_fine
    assert r.stats["stationary_at_end"]
    assert np.all(r.u[-1] == 0.0) and np.all(r.v[-1] == 0.0)
    assert np.array_equal(r.h[-1], r.h[-2])
    assert r.diagnostics["mean_speed"][-1] == 0.0


def test_resting_mound_does_not_creep():
    """A gentle mound at rest on a 10 deg slope (its surface slope is far below the friction limit) never moves."""
    scene = build_scene2d(pile_case(zeta_deg=10.0, t_max=0.3, profile_times_s=[], contour_times_s=[]))
    s = settings(dx=0.01, wet_box=True)
    grid = Grid2D.for_scene(scene, s.dx)
    X, Y = np.meshgrid(grid.x, grid.y, indexing="ij")
    h0 = np.clip(0.01 * (1.0 - (X**2 + Y**2) / 0.15**2), 0.0, None)  # 1 cm high, 15 cm radius
    r = solve_2d(scene, s, h0=h0)
    assert np.array_equal(r.h[-1], h0)
    assert np.all(r.u == 0.0) and np.all(r.v == 0.0)


def test_wet_box_equals_whole_domain():
    scene = build_scene2d(pile_case(t_max=0.3, profile_times_s=[], contour_times_s=[]))
    a = solve_2d(scene, settings(dx=0.02, wet_box=True))
    b = solve_2d(scene, settings(dx=0.02, wet_box=False))
    assert np.array_equal(a.h, b.h) and np.array_equal(a.u, b.u)
    assert a.stats["cells_updated"] < b.stats["cells_updated"]
    c = solve_2d(scene, settings(dx=0.02, threads=2))
    assert np.array_equal(a.h, c.h) and np.array_equal(a.v, c.v)


@pytest.mark.parametrize("over", [dict(order=1), dict(earth_pressure="active_passive", stopping="none", order=1,
                                                       cfl=0.25, sign_dead_zone=0.01), dict(limiter="mc"),
                                  dict(limiter="vanleer", cfl=1.0)])
def test_switches_stay_positive_and_conservative(over):
    scene = build_scene2d(pile_case(t_max=0.4, profile_times_s=[], contour_times_s=[]))
    r = solve_2d(scene, settings(dx=0.02, **over))
    assert r.h.min() >= 0.0 and np.isfinite(r.h).all() and np.isfinite(r.u).all()
    assert abs(r.stats["volume_error_rel"]) < 1e-12
    assert np.max(np.abs(r.h - r.h[:, :, ::-1])) <= 1e-14


def test_earth_pressure_coefficients_match_titan2d():
    ka, kp, _ = earth_pressure_coefficients(math.radians(24), math.radians(28))
    assert ka == pytest.approx(0.760, abs=2e-3) and kp == pytest.approx(2.033, abs=2e-3)


def test_open_boundary_outflow_is_reported():
    """A fast pile on a steep slope leaves through the downslope edge; the outflow balances the volume."""
    scene = build_scene2d(pile_case(zeta_deg=40.0, x_max=0.3, t_max=0.5, profile_times_s=[], contour_times_s=[]))
    r = solve_2d(scene, settings(dx=0.02))
    d = r.diagnostics
    assert d["outflow"][-1] > 0.1 * d["volume"][0]
    assert np.max(np.abs(d["volume"] + d["outflow"] - d["volume"][0])) <= 1e-12 * d["volume"][0]


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "over, match",
    [(dict(cfl=0.0), "cfl"), (dict(cfl=1.5), "cfl"), (dict(dx=0.0), "dx"), (dict(dx=-0.01), "dx"),
     (dict(order=3), "order"), (dict(limiter="superbee"), "limiter"), (dict(earth_pressure="k"), "earth_pressure")],
)
def test_bad_solver_settings(over, match):
    with pytest.raises(ValueError, match=match):
        settings(**over)


@pytest.mark.parametrize(
    "over, match",
    [(dict(H0_m=0.0), "H0"), (dict(H0_m=-1.0), "H0"), (dict(t_max=0.0), "t_max"), (dict(x_min=0.1), "outside"),
     (dict(y_max=0.02), "outside"), (dict(R0_m=0.0), "R0")],
)
def test_bad_scene(over, match):
    with pytest.raises(ValueError, match=match):
        build_scene2d(pile_case(**over))


def test_cli_bad_input_exits_nonzero_with_one_line(tmp_path):
    run_dir = tmp_path / "run"
    p = run_cli("reference.py", ["case=c1", "reference.cfl=1.5", f"hydra.run.dir={run_dir}"])
    assert p.returncode != 0
    assert "cfl" in p.stderr.strip().splitlines()[-1]
    assert not (run_dir / "reference.npz").exists() and not (run_dir / "diagnostics.csv").exists()


def test_cli_writes_outputs(tmp_path):
    run_dir = tmp_path / "run"
    p = run_cli("reference.py", ["case=c2", "reference.dx=0.02", "reference.cache=false", f"hydra.run.dir={run_dir}"])
    assert p.returncode == 0, p.stderr
    z = np.load(run_dir / "reference.npz")
    nt, nx, ny = len(z["t"]), len(z["x"]), len(z["y"])
    assert z["h"].shape == (nt, nx, ny) and z["u"].shape == z["v"].shape == (nt, nx, ny)
    import pandas as pd

    d = pd.read_csv(run_dir / "diagnostics.csv")
    for col in ("time", "volume", "h_max", "mean_speed", "centroid_x", "wetted_area", "runout", "outflow"):
        assert col in d.columns
    obs = pd.read_csv(run_dir / "observations.csv")
    assert list(obs.columns) == ["x", "y", "t", "h"] and len(obs) == 10 and (obs["h"] >= 0).all()
    assert not list(run_dir.glob("*.tmp"))


# ---------------------------------------------------------------- cache
def test_cache_hit_miss_and_bypass(tmp_path, monkeypatch):
    monkeypatch.setenv("AVALANCHE_PINN_CACHE", str(tmp_path / "cache"))
    scene = build_scene2d(pile_case(t_max=0.1, profile_times_s=[], contour_times_s=[]))
    cfg = dict(dx=0.02, progress=False, n_snapshots=3)
    a = load_or_compute(scene, cfg)
    assert a.meta["from_cache"] is False
    files = list((tmp_path / "cache").glob("*.npz"))
    assert len(files) == 1 and files[0].stem == a.meta["hash"]
    b = load_or_compute(scene, cfg)
    assert b.meta["from_cache"] is True
    assert np.array_equal(a.h, b.h) and np.array_equal(a.v, b.v) and np.array_equal(a.t, b.t)
    assert np.array_equal(a.diagnostics["volume"], b.diagnostics["volume"])
    # another setting -> another hash -> a miss
    c = load_or_compute(scene, dict(cfg, cfl=0.3))
    assert c.meta["from_cache"] is False and c.meta["hash"] != a.meta["hash"]
    # the wet-box switch and progress do not change the result, nor the hash
    assert reference_hash(scene, ReferenceSettings.from_config(dict(cfg, wet_box=False, progress=True))) == a.meta["hash"]
    # bypass: neither read nor written
    d = load_or_compute(scene, dict(cfg, cache=False, cfl=0.2))
    assert d.meta["from_cache"] is False and len(list((tmp_path / "cache").glob("*.npz"))) == 2
    # explicit cache_dir wins over the environment
    e = load_or_compute(scene, dict(cfg, cache_dir=str(tmp_path / "other")))
    assert e.meta["from_cache"] is False and (tmp_path / "other" / f"{e.meta['hash']}.npz").is_file()


# ---------------------------------------------------------------- observations
def _write(tmp_path, text, name="obs.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_observations_sampled_from_the_final_deposit(c4_coarse, tmp_path):
    from avalanche_pinn.reference.api import ReferenceResult

    scene, r = c4_coarse
    res = ReferenceResult(x=r.grid.x, y=r.grid.y, t=r.t, h=r.h, u=r.u, v=r.v, diagnostics=r.diagnostics)
    paths = write_outputs(res, tmp_path / "out", scene)
    obs = load_observations(paths["observations.csv"], scene)
    assert len(obs["h"]) == 10 and np.all(obs["t"] == scene.t_max) and np.all(obs["h"] >= 0)
    assert obs["h"][7] > 0  # P8 (0, -1 cm) lies in the deposit
    assert np.allclose(obs["x"][:5], [-0.10, -0.05, 0.05, 0.10, 0.25])


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty"),
        ("x,y,t\n0,0,0.9\n", "missing column.*h"),
        ("x,y,t,h\n", "no data rows"),
        ("x,y,t,h\n0,0,0.9,0.01\n0,abc,0.9,0.01\n", "row 2 .*y"),
        ("x,y,t,h\n0,0,0.9,nan\n", "row 1 .*not finite"),
        ("x,y,t,h\n0,0,0.9,0.01\n0,0,0.9,0.01\n0,0,0.9,-0.001\n", "row 3 .*negative"),
        ("x,y,t,h\n2.0,0,0.9,0.01\n", "row 1 .*x = 2.0.*outside"),
        ("x,y,t,h\n0,0.5,0.9,0.01\n", "row 1 .*y = 0.5.*outside"),
        ("x,y,t,h\n0,0,1.5,0.01\n", "row 1 .*time window"),
        ("x,y,t,h\n0,0,,0.01\n", "row 1 .*column t"),
    ],
)
def test_observation_validator_errors(tmp_path, text, match):
    scene = build_scene2d(pile_case())
    p = _write(tmp_path, text)
    with pytest.raises(ValueError, match=match) as e:
        load_observations(p, scene)
    assert str(p) in str(e.value)


def test_observation_validator_missing_file(tmp_path):
    scene = build_scene2d(pile_case())
    with pytest.raises(ValueError, match="not found"):
        load_observations(tmp_path / "nope.csv", scene)


def test_observation_validator_accepts_a_good_file(tmp_path):
    scene = build_scene2d(pile_case())
    p = _write(tmp_path, "x,y,t,h,point\n-0.1,0,0.95,0.012,P1\n0.25,0.0,0.95,0.0,P5\n")
    obs = load_observations(p, scene)
    assert np.allclose(obs["h"], [0.012, 0.0])


# ---------------------------------------------------------------- configs
NEW_CASES = ["c1", "c2", "c3", "c4", "pseudo2d_15", "pseudo2d_20", "pseudo2d_30"]


@pytest.mark.parametrize("case", NEW_CASES)
def test_case_configs_compose(case):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="reference", overrides=[f"case={case}"])
    assert cfg.case.name == case
    scene = build_scene2d(cfg.case)
    assert scene.kind == ("pile2d" if case.startswith("c") else "strip2d")
    assert ReferenceSettings.from_config(cfg.reference).earth_pressure == "unity"
    assert cfg.model.width == 64 and cfg.model.depth == 5
    GlobalHydra.instance().clear()


@pytest.mark.parametrize("case", ["c1", "c4", "pseudo2d_20"])
def test_case_configs_compose_with_the_training_config(case):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if not (ROOT / "conf/config.yaml").is_file():
        pytest.skip("no training config")
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"case={case}"])
    assert cfg.case.name == case and build_scene2d(cfg.case).t_max > 0
    GlobalHydra.instance().clear()


def test_titan2d_preset_composes():
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="reference", overrides=["case=c1", "reference=titan2d_like"])
    s = ReferenceSettings.from_config(cfg.reference)
    assert (s.earth_pressure, s.order, s.cfl, s.stopping) == ("active_passive", 1, 0.25, "none")
    assert s.dx == 0.005  # the rest from the default
    GlobalHydra.instance().clear()


PAPER_TABLES = ROOT.parent / "shared" / "paper" / "tables"


@pytest.mark.skipif(not (PAPER_TABLES / "cases_2d.csv").is_file(), reason="paper tables (../shared) not available")
def test_case_configs_match_the_paper_table():
    import pandas as pd
    from omegaconf import OmegaConf

    from conftest import compose

    table = pd.read_csv(PAPER_TABLES / "cases_2d.csv")
    pts = pd.read_csv(PAPER_TABLES / "data_points_c4.csv")
    for _, row in table.iterrows():
        c = OmegaConf.to_container(compose([f"case={row['case'].lower()}"]).case)
        assert c["mass_kg"] == row["mass_kg"] and c["zeta_deg"] == row["zeta_deg"] and c["H0_m"] == row["H0_m"]
        assert c["t_max"] == row["t_max_s"] and c["R0_m"] == row["R0_m"] and c["rho_kg_m3"] == row["rho_kg_m3"]
        assert c["phi_deg"] == row["phi_deg"] and c["delta_deg"] == row["delta_deg"]
        assert c["profile_times_s"] == [float(v) for v in row["profile_times_s"].split(";")]
        assert c["contour_times_s"] == [float(v) for v in row["contour_times_s"].split(";")]
        assert np.allclose(np.array(c["observation_points_m"]), pts[["x_cm", "y_cm"]].to_numpy() / 100.0)


def test_strip_matches_the_1d_solver():
    """The strip is uniform in y, so the 2D solver must reproduce the 1D solver run on the same dimensional
    equations (eps = 1 and time in units of 1/sqrt(g): t' = t sqrt(g), u' = u / sqrt(g); local friction)."""
    from types import SimpleNamespace

    from avalanche_pinn.reference.solver1d import solve_1d
    from conftest import compose

    scene = build_scene2d(compose(["case=pseudo2d_20"]).case)
    r2 = solve_2d(scene, settings(dx=0.01, n_snapshots=2))
    assert np.all(r2.h == r2.h[:, :, :1])  # uniform in y to the last bit
    sg = math.sqrt(scene.g)
    s1 = SimpleNamespace(zeta=scene.zeta, delta=scene.delta, eps=1.0, x_min=scene.x_min, x_max=scene.x_max,
                         t_max=scene.t_max * sg, friction_direction="local", H0=scene.H0,
                         initial_depth=lambda x: scene.initial_depth(x, 0.0 * x))
    r1 = solve_1d(s1, ReferenceSettings.from_config(dict(dx_1d=0.01, progress=False, n_snapshots=2)))
    h2 = r2.h[-1][:, 0]
    assert np.allclose(r1.x, r2.grid.x)
    err = np.abs(h2 - r1.h[-1]).sum() / np.abs(r1.h[-1]).sum()
    assert err < 0.01, err  # measured 0.26 %: only the time steps differ (2D: CFL on (|u|+c)/dx + c/dy)
    wet = r1.h[-1] > scene.wet_threshold
    assert np.abs(r2.u[-1][:, 0] - r1.u[-1] * sg)[wet].max() < 0.02  # m/s; measured 0.003
