"""Nothing silently wrong: bad scene numbers, bad observation files, sizes beyond the machine and folders that hold
another run's results are refused before any work, with one line naming what is wrong (issue: the inputs that
passed as "ok")."""
import json
import math
import os
import sys
import warnings

import numpy as np
import pytest

from avalanche_pinn import io
from avalanche_pinn.config import ConfigError
from avalanche_pinn.reference.diagnostics import diagnostics_row, diagnostics_row_1d
from avalanche_pinn.reference.observations import load_observations
from avalanche_pinn.scenes import build_scene
from avalanche_pinn.validation import check_config_values
from conftest import BACKGROUND, ROOT, compose, run_cli


# ------------------------------------------------------------------------------------------- scene numbers
@pytest.mark.parametrize("overrides, key", [
    (["case=c4", "case.g_m_s2=nan"], "case.g_m_s2"),
    (["case=c4", "case.rho_kg_m3=nan"], "case.rho_kg_m3"),
    (["case=c4", "case.rho_kg_m3=-1"], "case.rho_kg_m3"),
    (["case=c4", "case.H0_m=inf"], "case.H0_m"),
    (["case=c4", "case.R0_m=nan"], "case.R0_m"),
    (["case=c4", "case.t_max=inf"], "case.t_max"),
    (["case=sh1d_coupled", "case.t_max=0"], "case.t_max"),
    (["case=sh1d_coupled", "case.t_max=inf"], "case.t_max"),
    (["case=sh1d_coupled", "case.eps=inf"], "case.eps"),
    (["case=sh1d_coupled", "case.eps=nan"], "case.eps"),
    (["case=sh1d_coupled", "case.delta_deg=40"], "case.delta_deg"),  # zeta = 35: the pile would slide uphill
    (["case=sh1d_coupled", "case.delta_deg=35"], "case.delta_deg"),
])
def test_scene_numbers_are_finite_and_physical(overrides, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        build_scene(compose(overrides).case)


def test_every_shipped_case_builds():
    for case in ("c1", "c2", "c3", "c4", "pseudo2d_15", "pseudo2d_20", "pseudo2d_30", "sh1d_coupled",
                 "sh1d_decoupled_h", "sh1d_decoupled_u"):
        assert build_scene(compose([f"case={case}"]).case).name == case


# ------------------------------------------------------------------------------------------ config values
@pytest.mark.parametrize("override, key", [
    ("model.hard_ic_time=abc", "model.hard_ic_time"),
    ("optim.plateau_factor=abc", "optim.plateau_factor"),
    ("optim.lr=inf", "optim.lr"),
    ("case.t_max=inf", "case.t_max"),
    ("case.eps=inf", "case.eps"),
    ("loss.w_pde=inf", "loss.w_pde"),
    ("loss.w_data=nan", "loss.w_data"),
    ("seed=-1", "seed"),
    ("seed=4294967296", "seed"),
    ("model.width=200000", "model.width"),
    ("reference.dx=abc", "reference.dx"),
])
def test_bad_numeric_values_name_their_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as err:
        check_config_values(compose(["case=sh1d_coupled", override]))
    assert "\n" not in str(err.value)


def test_a_reference_grid_beyond_memory_is_refused_with_its_estimate():
    with pytest.raises(ConfigError, match=r"reference\.dx=1e-05.*GiB"):
        check_config_values(compose(["case=c4", "reference.dx=1e-5"]))
    check_config_values(compose(["case=c4"]))  # the shipped grid fits


def test_the_grid_is_sized_before_it_is_allocated():
    from avalanche_pinn.reference.solver2d import Grid2D

    scene = build_scene(compose(["case=c4"]).case)
    with pytest.raises(ValueError, match="GiB"):
        Grid2D.for_scene(scene, 1e-5, n_snapshots=20)
    assert Grid2D.for_scene(scene, 0.005).nx == 240


# ------------------------------------------------------------------------------------------- observations
def _obs(tmp_path, text):
    path = tmp_path / "obs.csv"
    path.write_text(text)
    return path


@pytest.fixture
def c4():
    return build_scene(compose(["case=c4"]).case)


@pytest.mark.parametrize("text, match", [
    ("x,y,t,h\n0,0,0.95,0.01,7\n", r"\(line 2\): 5 fields, the header has 4"),  # pandas took 0 as an index
    ("x,y,t,h\n0,0,0.95,0.01,\n", r"trailing comma"),  # was a misleading "h = nan"
    ("x,y,t,h,\n0,0,0.95,0.01,\n", r"empty or repeated column"),
    ("x,y,t,h\n0,0,0.95,0.01\n0,0,0.95,0.02\n", r"\(line 3\): the point .* also on line 2 with a different depth"),
    ("x,y,t,h\n0,0,0.95,1e300\n", r"h = 1e\+300 m exceeds"),
])
def test_observations_are_parsed_strictly(tmp_path, c4, text, match):
    with pytest.raises(ValueError, match=match):
        load_observations(_obs(tmp_path, text), c4)


def test_a_repeated_point_with_the_same_depth_is_reported(tmp_path, c4):
    with pytest.warns(UserWarning, match="repeats line 2"):
        obs = load_observations(_obs(tmp_path, "x,y,t,h\n0,0,0.95,0.01\n0,0,0.95,0.01\n"), c4)
    assert len(obs["h"]) == 2


def test_synthetic_observations_outside_the_domain_are_refused(c4):
    from avalanche_pinn.data.observations import build_observations

    small = build_scene(compose(["case=c4", "case.x_max=0.2"]).case)  # P5 lies at x = 0.25 m
    with pytest.raises(ValueError, match=r"observation_points_m\[4\] = \(0\.25"):
        build_observations(small, None, None, None)


def test_an_unused_observations_file_is_named_in_a_warning(tmp_path, caplog):
    from avalanche_pinn.pipeline import _observations

    path = _obs(tmp_path, "x,y,t,h\n0,0,0.95,0.01\n")
    cfg = compose(["case=sh1d_coupled", f"+data.observations={path}"])
    with caplog.at_level("WARNING"):
        table, info = _observations(build_scene(cfg.case), cfg, None)
    assert table is None and info["origin"] == "none"
    assert str(path) in caplog.text and "not used" in caplog.text


# ------------------------------------------------------------------------------------------- diagnostics
def test_diagnostics_stay_finite_once_the_pile_has_left():
    x, y = np.linspace(0.0, 1.0, 11), np.linspace(-0.5, 0.5, 5)
    empty = np.zeros((11, 5))
    row = diagnostics_row(1.0, empty, empty, empty, x, y, 0.1, 0.2, 0.01, outflow=1.0, h_dry=1e-6)
    assert all(math.isfinite(v) for v in row.values()), row
    assert row["runout"] == row["rear_x"] == pytest.approx(1.05)  # the downslope edge: all of it has passed
    thin = empty.copy()
    thin[3, 2] = 1e-4  # below the wetted threshold, but material: its extent
    row = diagnostics_row(1.0, thin, empty, empty, x, y, 0.1, 0.2, 0.01, outflow=1.0, h_dry=1e-6)
    assert (row["rear_x"], row["runout"]) == pytest.approx((0.25, 0.35))
    row1 = diagnostics_row_1d(1.0, np.zeros(11), np.zeros(11), x, 0.1, 0.02, 1.0, 1e-6)
    assert all(math.isfinite(v) for v in row1.values()), row1


# ---------------------------------------------------------------------------------------------- files
def test_result_files_respect_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        paths = [io.write_json(tmp_path / "m.json", {"a": 1}), io.write_npz(tmp_path / "f.npz", a=np.zeros(2)),
                 io.write_text(tmp_path / "t.txt", "x")]
    finally:
        os.umask(old)
    assert [oct(p.stat().st_mode & 0o777) for p in paths] == ["0o644"] * 3  # mkstemp alone gives 0o600


def test_a_second_run_into_a_held_folder_is_refused(tmp_path):
    with io.RunLock(tmp_path):
        with pytest.raises(io.RunFolderError, match="in use by another run"):
            with io.RunLock(tmp_path):
                pass
    with io.RunLock(tmp_path):  # released when the first ends
        pass


def test_unwritable_run_folders_are_named():
    assert "not a folder" in io.check_output_argv(["hydra.run.dir=/etc/passwd/run"], "outputs")
    assert io.check_output_argv(["hydra.run.dir=/tmp/some/new/run"], "outputs") is None


# ------------------------------------------------------------------------------- entry points, end to end
REFUSALS = [
    ("reference.py", ["case=c4", "case.g_m_s2=nan"], "case.g_m_s2"),
    ("reference.py", ["case=sh1d_coupled", "case.t_max=0"], "case.t_max"),
    ("reference.py", ["case=c4", "reference.dx=1e-5"], "reference.dx"),
    ("train.py", ["case=sh1d_coupled", "seed=-1"], "seed"),
    ("train.py", ["case=sh1d_coupled", "case.delta_deg=40"], "case.delta_deg"),
]


def _assert_refused_with_one_line(out, key, tmp_path):
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and key in last
    assert not (tmp_path / "run").exists()  # no folder holding only .hydra/ and an empty log
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").iterdir())


@pytest.mark.parametrize("script, args, key", REFUSALS)
def test_entry_points_refuse_with_one_line_and_leave_nothing(tmp_path, monkeypatch, script, args, key):
    """Through the script's command line (its cli(), Hydra's run folder included), in this process."""
    monkeypatch.setenv("AVALANCHE_PINN_CACHE", str(tmp_path / "cache"))
    out = run_cli(script, [f"hydra.run.dir={tmp_path / 'run'}", *args])
    _assert_refused_with_one_line(out, key, tmp_path)


# the real interpreter, once per entry point: the script's own wiring (imports, __main__, the exit status); in a
# process of its own, started with the session (conftest.Background)
SCRIPT_REFUSALS = {"reference.py": REFUSALS[0], "train.py": REFUSALS[3]}


def _script_refusal(script, folder):
    _, args, _ = SCRIPT_REFUSALS[script]
    out = BACKGROUND.run([sys.executable, str(ROOT / script), f"hydra.run.dir={folder / 'run'}", *args], cwd=ROOT,
                         timeout=180, env={**os.environ, "AVALANCHE_PINN_CACHE": str(folder / "cache")})
    return out, folder


@BACKGROUND.job(__file__, "test_the_scripts_refuse_with_one_line_and_leave_nothing")
def reference_py_refusal(folder):
    return _script_refusal("reference.py", folder)


@BACKGROUND.job(__file__, "test_the_scripts_refuse_with_one_line_and_leave_nothing")
def train_py_refusal(folder):
    return _script_refusal("train.py", folder)


@pytest.mark.parametrize("script", list(SCRIPT_REFUSALS))
def test_the_scripts_refuse_with_one_line_and_leave_nothing(script):
    out, folder = BACKGROUND.result(f"{script.replace('.', '_')}_refusal")
    _assert_refused_with_one_line(out, SCRIPT_REFUSALS[script][2], folder)


def test_an_unwritable_run_folder_is_one_line():
    out = run_cli("reference.py", ["case=c4", "hydra.run.dir=/etc/passwd/run"])
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == ["error: cannot write the run folder /etc/passwd/run: /etc/passwd is "
                                               "not a folder"]


def test_a_read_only_folder_is_named(tmp_path, monkeypatch):
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(tmp_path) else real(p, mode))
    assert io.unwritable_reason(tmp_path / "outputs" / "run") == f"{tmp_path} is not writable"
