"""The calibration's side studies: both engines on the twin study's trials (calibration/pinn_twins.py) and the
reference map's smoothness in the angles (calibration/roughness.py)."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import compose

pytest.importorskip("lightning")

from avalanche_pinn.calibration import forward, pinn_twins, roughness  # noqa: E402
from avalanche_pinn.calibration.forward import Run  # noqa: E402
from avalanche_pinn.calibration.spec import spec_from_config  # noqa: E402
from avalanche_pinn.calibration.twins import draw_truths  # noqa: E402

TINY_PINN = ['calibrate.pinn.overrides=["trainer.epochs=12","data.n_collocation=64","model.width=8","model.depth=1"]',
             "calibrate.pinn.seeds=[0,1]", "calibrate.pinn.warmup_steps=4", "calibrate.workers=1"]


def test_pinn_twins_uses_the_twin_studys_truths_and_writes_a_row_per_engine_and_angle(tmp_path):
    args = ["--out", str(tmp_path), "--trials", "1", "--override", "reference.dx=0.04", "--override",
            "calibrate.workers=1"] + sum((["--pinn-override", o] for o in TINY_PINN), [])
    assert pinn_twins.main(args) == 0
    df = pd.read_csv(tmp_path / "pinn_twins_c4.csv")
    assert sorted(df.engine.unique()) == ["fv", "pinn"] and len(df) == 4
    twin = compose(["experiment=calibration_twins", "case=c4"], config_name="calibrate")
    truth = draw_truths(spec_from_config(twin.calibrate), dict(twin.calibrate.twins))[0]
    for i, p in enumerate(["delta_deg", "phi_deg"]):
        assert np.allclose(df[df.param == p].truth, truth[i])
    assert np.allclose(df.error, df.estimate - df.truth, atol=1e-3)  # the CSV keeps 6 digits
    assert (df.covered == ((df.q05 <= df.truth) & (df.truth <= df.q95)).astype(int)).all()
    assert (df[df.engine == "pinn"].pinn_runs == 2).all() and (df[df.engine == "fv"].solver_runs > 0).all()


def test_pinn_twins_refuses_bad_arguments_before_any_work(tmp_path, capsys):
    assert pinn_twins.main(["--out", str(tmp_path / "o"), "--engines", "fv,titan"]) == 2
    assert pinn_twins.main(["--out", str(tmp_path / "o"), "--trials", "21"]) == 2
    assert "unknown engine" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _fake_solver(monkeypatch, f):
    """forward.solve_batch replaced by a map f(delta, phi) -> (nx, ny)."""
    def solve(case, ref, thetas, workers=2):
        return [Run(theta=t, h=f(t["delta_deg"], t["phi_deg"]), x=np.arange(4.0), y=np.arange(3.0), t=1.0, wall_s=0.0,
                    from_cache=False, hash="x") for t in thetas]
    monkeypatch.setattr(forward, "solve_batch", solve)


A = np.linspace(-1.0, 1.0, 12).reshape(4, 3) * 1e-3  # m per degree
B = np.cos(np.arange(12.0)).reshape(4, 3) * 1e-3


def test_roughness_of_a_linear_map_is_zero_and_the_apparent_offset_exact(monkeypatch):
    _fake_solver(monkeypatch, lambda d, p: 0.02 + A * (d - 26) + B * (p - 27))
    rows = roughness.scan([], np.array([26.3, 27.1]), workers=1)
    assert len(rows) == 2 * len(roughness.OFFSETS)
    for r in rows:
        assert r["norm_remainder"] < 1e-9 and abs(r["apparent_error_sd"]) < 1e-6
        assert r["norm_change"] == pytest.approx(r["norm_linear"], rel=1e-9)
    r = next(r for r in rows if r["param"] == "phi_deg" and r["offset_deg"] == 0.1)
    assert r["apparent_phi_deg"] == pytest.approx(0.1) and abs(r["apparent_delta_deg"]) < 1e-9
    # the bound's sd of a linear map: (J^T J)^-1 with J = [A, B] / 1 mm
    J = np.c_[A.ravel(), B.ravel()] / 1e-3
    assert r["crb_sd_phi_deg"] == pytest.approx(np.sqrt(np.linalg.inv(J.T @ J)[1, 1]))


def test_roughness_sees_a_step_the_slopes_do_not_explain(monkeypatch):
    # a jump of the map along phi between 27.1 and 27.12 (a front cell switching): invisible in the 0.5 deg
    # slope's prediction at small offsets, so the remainder is the jump's size and the apparent offset is wrong
    step = np.zeros((4, 3))
    step[0, 0] = 3e-3
    _fake_solver(monkeypatch, lambda d, p: 0.02 + A * (d - 26) + B * (p - 27) + step * (p > 27.11))
    rows = {(r["param"], r["offset_deg"]): r for r in roughness.scan([], np.array([26.3, 27.1]), workers=1)}
    assert rows[("phi_deg", 0.02)]["norm_remainder"] > 1.0
    assert rows[("phi_deg", -0.02)]["norm_remainder"] < 0.1  # the step inside the slope: 0.02 x 3
    assert abs(rows[("phi_deg", 0.02)]["apparent_error_sd"]) > 1.0
    assert rows[("delta_deg", 0.1)]["norm_remainder"] < 1e-6


def test_engine_summary_counts_coverage_and_bias_per_engine_and_angle(tmp_path):
    from avalanche_pinn.calibration.report import clopper_pearson, engine_summary, write_report

    rows = []
    for t, (e_fv, e_pinn) in enumerate([(0.1, 2.0), (-0.3, 3.0), (0.2, 1.0)]):
        for engine, err, cov in (("fv", e_fv, 1), ("pinn", e_pinn, int(t == 0))):
            rows.append({"engine": engine, "param": "delta_deg", "error": err, "covered": cov, "width_90": 2.0,
                         "identifiable": 1, "wall_s": 60.0 if engine == "fv" else 600.0})
    s = {r["engine"]: r for r in engine_summary(rows)}
    assert s["fv"]["covered"] == "3/3" and s["pinn"]["covered"] == "1/3"
    assert s["pinn"]["error_mean"] == pytest.approx(2.0) and s["fv"]["abs_error_median"] == pytest.approx(0.2)
    assert (s["pinn"]["coverage_ci_lo"], s["pinn"]["coverage_ci_hi"]) == pytest.approx(clopper_pearson(1, 3))
    cols = ["case", "trial", "engine", "param", "truth", "estimate", "q05", "q95", "error", "covered",
            "identifiable", "misfit_rms_mm", "wall_s", "members", "load_1min", "width_90"]
    pd.DataFrame([{c: r.get(c, 0) for c in cols} for r in rows]).to_csv(tmp_path / "pinn_twins_c4.csv", index=False)
    text = write_report(tmp_path).read_text()
    assert "Engines side by side on the twin study's trials" in text and "| pinn | delta_deg | 3 |" in text


def test_gauss_newton_on_a_linear_map_is_least_squares_in_one_step_and_laplace_is_its_gaussian():
    from avalanche_pinn.calibration import posterior as post

    rng = np.random.default_rng(0)
    A = rng.standard_normal((200, 2)) * np.array([5.0, 1.0])  # whitened values per degree
    b = rng.standard_normal(200)
    f = lambda th: A @ np.asarray(th, float) + b  # noqa: E731
    truth = np.array([27.0, 25.0])
    obs = f(truth) + rng.standard_normal(200)
    calls = []

    def solve(thetas):
        calls.append(len(thetas))
        return [np.asarray(t, float) for t in thetas]  # a "run" is its angles; extract_w applies the map

    gn = post.gauss_newton(solve, obs, f, truth + np.array([0.3, -1.0]), [24, 20], [32, 32], 0.5)
    ls = np.linalg.lstsq(A, obs - b, rcond=None)[0]
    assert np.allclose(gn["theta"], ls, atol=1e-9) and gn["converged"] and gn["iterations"] == 1
    assert np.allclose(gn["cov"], np.linalg.inv(A.T @ A))
    assert gn["solves"] == 5 + 1 and calls == [5, 1]  # the estimate and its 4 neighbours, then one step
    assert gn["chi2_per_value_end"] <= gn["chi2_per_value_start"]
    assert np.allclose(gn["remainder_cov"], 0.0, atol=1e-18)  # a linear map is read without error
    summ, samples = post.laplace_summary(gn["theta"], gn["cov"], ["delta_deg", "phi_deg"],
                                         {"delta_deg": (24.0, 32.0), "phi_deg": (20.0, 32.0)}, seed=0)
    for i, p in enumerate(["delta_deg", "phi_deg"]):
        sd = np.sqrt(gn["cov"][i, i])
        assert summ[p]["estimate"] == pytest.approx(gn["theta"][i], abs=0.03 * sd)
        assert summ[p]["width_90"] == pytest.approx(2 * 1.6449 * sd, rel=0.03)
        assert summ[p]["identifiable"]
    assert samples.shape[1] == 2


def test_gauss_newton_stops_where_the_step_raises_the_misfit():
    from avalanche_pinn.calibration import posterior as post

    # the slopes say "go up", the map (a step at 27.05) says every step up is worse: no descent, it stops
    f = lambda th: np.array([10.0 * (th[0] - 27.0) + 50.0 * (th[0] > 27.05), th[1] - 25.0])  # noqa: E731
    obs = np.array([20.0, 0.0])  # slope 60 per degree over +-0.5: a step of 0.33, halved to 0.17, both past 27.05
    gn = post.gauss_newton(lambda ts: [np.asarray(t, float) for t in ts], obs, f, np.array([27.0, 25.0]),
                           [24, 20], [32, 32], 0.5)
    assert not gn["converged"] and gn["iterations"] == 1
    # both tries cross the jump at 27.05, which the 0.5 deg slope spreads over a degree: delta is misread, phi not
    R = np.array(gn["reading_errors"])
    assert R.shape == (2, 2) and np.all(np.abs(R[:, 1]) < 1e-12) and np.all(np.abs(R[:, 0]) > 0.1)
    assert gn["remainder_cov"][0, 0] == pytest.approx(np.mean(R[:, 0] ** 2))
    assert gn["theta"] == pytest.approx([27.0, 25.0])  # the start kept


def test_the_study_scripts_refuse_a_bad_config_in_one_line_before_any_file(tmp_path, capsys):
    from avalanche_pinn.calibration import local_fit

    assert local_fit.main(["--out", str(tmp_path / "lf"), "--case", "c9", "--trials", "1"]) == 2
    assert roughness.main(["--out", str(tmp_path / "ro"), "--setting", "reference.cfl=abc"]) == 2
    assert pinn_twins.main(["--out", str(tmp_path / "pt"), "--override", "reference.dx=-1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and "case/c9" in err[0] and "reference.cfl" in err[1] and "reference.dx" in err[2]
    assert not any((tmp_path / d).exists() for d in ("lf", "ro", "pt"))
