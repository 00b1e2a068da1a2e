"""The friction-angle back-analysis (calibrate.py, avalanche_pinn.calibration): input checks, the statistics
against analytic answers, and tiny end-to-end calibrations on a coarse C4 grid."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, compose

pytest.importorskip("emcee")
pytest.importorskip("sklearn")
pytest.importorskip("SALib")

from avalanche_pinn.calibration import posterior as post  # noqa: E402
from avalanche_pinn.calibration.forward import design_points  # noqa: E402
from avalanche_pinn.calibration.report import clopper_pearson, twin_summary, write_report  # noqa: E402
from avalanche_pinn.calibration.spec import spec_from_config  # noqa: E402
from avalanche_pinn.calibration.surrogate import BlockLikelihood, fit_emulator  # noqa: E402

COARSE = ["reference.dx=0.04", "calibrate.n_design=12", "calibrate.n_steps=600", "calibrate.n_burn=200",
          "calibrate.n_walkers=16", "calibrate.profile_points=41", "calibrate.sensitivity_n=64"]


def _points_csv(path: Path, rows) -> Path:
    path.write_text("x,y,t,h\n" + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    return path


# ---- bad input: one line, exit 2, nothing written, before any solve ------------------------------------------
def _entry():
    """calibrate.py as a module (its run_checked is what the Hydra entry point calls)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("calibrate_entry", ROOT / "calibrate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    from avalanche_pinn.calibration.forward import grid_for

    good_t = 0.95
    outside = _points_csv(tmp_path / "outside.csv", [(0.0, 0.0, good_t, 0.01), (2.5, 0.0, good_t, 0.01)])
    wrong_t = _points_csv(tmp_path / "wrong_t.csv", [(0.0, 0.0, 0.5, 0.01)])
    cfg0 = compose(["case=c4"], config_name="calibrate")
    x, y = grid_for(cfg0.case, cfg0.reference)
    np.savez(tmp_path / "map.npz", h=np.zeros((len(x), len(y))))
    cases = {
        "unknown": (["calibrate.params=[delta_deg,zeta_deg]"], "unknown parameter 'zeta_deg'"),
        "inverted": (["calibrate.bounds.delta_deg=[30,25]"], "empty or inverted"),
        "empty": (["calibrate.bounds.phi_deg=[24,24]"], "empty or inverted"),
        "slope": (["calibrate.bounds.delta_deg=[14,30]"], "reaches the slope angle"),
        "outside": ([f"data.observations={outside}"], "outside the domain"),
        "wrong_t": ([f"data.observations={wrong_t}"], "is not the case's t_max"),
        "missing": ([f"data.observations={tmp_path / 'nope.csv'}"], "not found"),
        "engine": (["calibrate.engine=fem"], "expected one of fv, pinn"),
        "pinn_map": (["calibrate.engine=pinn", f"data.observations={tmp_path / 'map.npz'}"], "fits depth points"),
        "pinn_preset": (["calibrate.engine=pinn", "calibrate.pinn.preset=nope"], "cannot compose the training config"),
        "pinn_seeds": (["calibrate.engine=pinn", "calibrate.pinn.seeds=[1,1]"], "distinct seeds"),
    }
    entry = _entry()
    for name, (ov, expected) in cases.items():
        run_dir = tmp_path / f"run_{name}"
        cfg = compose(["case=c4", f"reference.cache_dir={tmp_path / 'cache'}"] + ov, config_name="calibrate")
        capsys.readouterr()
        code = entry.run_checked(cfg, run_dir)
        err = capsys.readouterr().err
        assert code == 2, (name, err)
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), (name, err)
        assert expected in lines[0], (name, lines[0])
        assert not run_dir.exists()
    assert not (tmp_path / "cache").exists()  # no solve ran


def test_entry_point_exits_2_on_bad_input(tmp_path):
    """The Hydra command itself: one line on stderr, exit status 2, no calibration.json."""
    run_dir = tmp_path / "run"
    p = subprocess.run([sys.executable, str(ROOT / "calibrate.py"), "case=c4", f"hydra.run.dir={run_dir}",
                        "calibrate.params=[delta_deg,zeta_deg]"], capture_output=True, text=True, cwd=tmp_path,
                       timeout=120)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "unknown parameter 'zeta_deg'" in lines[0]
    assert not (run_dir / "calibration.json").exists()


def test_spec_validation():
    base = {"params": ["delta_deg"], "bounds": {"delta_deg": [20, 30]}}
    assert spec_from_config(base).bounds["delta_deg"] == (20.0, 30.0)
    with pytest.raises(ValueError, match="calibrate.bounds.phi_deg"):
        spec_from_config({**base, "params": ["delta_deg", "phi_deg"]})
    with pytest.raises(ValueError, match="twice"):
        spec_from_config({**base, "params": ["delta_deg", "delta_deg"]})
    with pytest.raises(ValueError, match="inside \\(0, 90\\)"):
        spec_from_config({**base, "bounds": {"delta_deg": [20, 95]}})
    with pytest.raises(ValueError, match="noise_mm"):
        spec_from_config({**base, "noise_mm": -1})


def test_footprint_and_map_files_checked_against_the_grid(tmp_path):
    from avalanche_pinn.calibration.run import prepare

    ov = ["case=c4", "reference.dx=0.04"]
    np.save(tmp_path / "mask_bad.npy", np.ones((3, 3), bool))
    with pytest.raises(ValueError, match="the reference grid is \\(30, 20\\)"):
        prepare(compose(ov + [f"data.observations={tmp_path / 'mask_bad.npy'}"], config_name="calibrate"))
    np.savez(tmp_path / "map_bad.npz", h=np.zeros((30, 21)))
    with pytest.raises(ValueError, match="deposit map"):
        prepare(compose(ov + [f"data.observations={tmp_path / 'map_bad.npz'}"], config_name="calibrate"))
    (tmp_path / "poly.csv").write_text("x,y\n-0.1,-0.1\n0.2,-0.1\n0.2,0.1\n-0.1,0.1\n")
    blocks = prepare(compose(ov + [f"data.observations={tmp_path / 'poly.csv'}"], config_name="calibrate"))["blocks"]
    mask = blocks[0].meta["mask"]
    # a 0.3 m x 0.2 m rectangle on 4 cm cells: the cell centres inside it
    assert mask.sum() == 8 * 5 or abs(blocks[0].observed[0] - 0.06) < 0.02
    assert blocks[0].kind == "footprint" and mask.shape == (30, 20)


# ---- statistics against analytic answers -------------------------------------------------------------------------
def test_cramer_rao_matches_a_hand_computed_linear_model():
    J = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    sigma = 0.5
    # F = J^T J / sigma^2 = [[8, 4], [4, 20]]; F^-1 = [[20, -4], [-4, 8]] / 144
    r = post.cramer_rao(J, sigma)
    assert np.allclose(r["cov"], np.array([[20.0, -4.0], [-4.0, 8.0]]) / 144.0)
    assert np.allclose(r["sd"], [math.sqrt(20 / 144), math.sqrt(8 / 144)])
    assert np.allclose(r["width_90"], 2 * 1.6448536269514722 * r["sd"])
    assert np.allclose(r["width_90_conditional"], 2 * 1.6448536269514722 / np.sqrt([8.0, 20.0]))
    # the finite-difference Jacobian of the same linear map is J, and one-sided at a bound
    f = lambda th: J @ th  # noqa: E731
    assert np.allclose(post.fd_jacobian(f, np.array([1.0, 2.0]), np.array([0.1, 0.1])), J)
    assert np.allclose(post.fd_jacobian(f, np.array([1.0, 2.0]), np.array([0.1, 0.1]), hi=[1.0, 2.0]), J)
    assert np.all(post.cramer_rao(J, 0.0)["width_90"] == 0)
    assert np.all(np.isinf(post.cramer_rao(np.array([[1.0, 0.0], [2.0, 0.0]]), 1.0)["sd"]))


def test_posterior_of_a_linear_gaussian_toy_is_the_analytic_one():
    A = np.array([[1.0, 0.2], [0.5, -0.3], [0.0, 0.8], [0.3, 0.3], [1.2, 0.1]])
    lo, hi = [0.0, 0.0], [10.0, 10.0]
    design = design_points({"a": (0, 10), "b": (0, 10)}, ["a", "b"], 24)
    em = fit_emulator(design, design @ A.T, lo, hi)
    sigma = 0.3
    y = A @ np.array([4.0, 6.0]) + sigma * np.random.default_rng(1).standard_normal(5)
    lp = post.log_posterior_fn([BlockLikelihood(em, y, sigma)], lo, hi)
    grid = post.evaluate_grid(lp, lo, hi, 61)
    s = post.sample(lp, lo, hi, 24, 1200, 300, seed=0, start_grid=grid)["samples"]
    cov = sigma**2 * np.linalg.inv(A.T @ A)
    mean = np.linalg.solve(A.T @ A, A.T @ y)
    sd = np.sqrt(np.diag(cov))
    assert np.all(np.abs(s.mean(axis=0) - mean) < 0.15 * sd + 0.02)
    assert np.all(np.abs(s.std(axis=0) / sd - 1) < 0.15)
    q05, q95 = np.quantile(s, [0.05, 0.95], axis=0)
    assert np.allclose(q95 - q05, 2 * 1.6448536 * sd, rtol=0.15)


def test_emulator_leave_one_out_error_is_reported_and_enters_the_likelihood():
    design = design_points({"a": (0, 1)}, ["a"], 10)
    Y = np.c_[np.sin(6 * design[:, 0]), np.cos(9 * design[:, 0])]
    em = fit_emulator(design, Y, [0.0], [1.0])
    assert em.loo_rmse > 0
    _, var = em.predict_scores(np.array([[0.37]]))
    assert np.all(var > 0)
    # with exact data (noise 0) the likelihood still has a finite width: the emulator's variance
    ll = BlockLikelihood(em, em.predict(np.array([[0.5]]))[0], 0.0)
    vals = ll(np.linspace(0, 1, 101)[:, None])
    assert np.all(np.isfinite(vals))


def test_param_scale_loo_matches_the_weighted_least_squares_shift_by_hand():
    from types import SimpleNamespace

    from avalanche_pinn.calibration.surrogate import param_scale_loo

    A = np.array([[1.0, 0.5], [0.2, -1.0], [0.7, 0.3]])  # scores linear in the angles: J = A everywhere
    em = SimpleNamespace(lo=np.zeros(2), hi=np.ones(2),
                         predict_scores=lambda t: (np.atleast_2d(t) @ A.T, np.ones((len(np.atleast_2d(t)), 3))))
    theta = np.array([[0.2, 0.3], [0.6, 0.1], [0.5, 0.9]])
    rng = np.random.default_rng(3)
    r = rng.standard_normal((3, 3))
    v = rng.uniform(0.5, 2.0, (3, 3))
    z2 = []
    for i in range(3):
        F = A.T @ np.diag(1 / v[i]) @ A
        C = np.linalg.inv(F)
        dth = C @ A.T @ (r[i] / v[i])
        z2.append(dth**2 / np.diag(C))
    want = np.mean(z2, axis=0)
    scale, per = param_scale_loo(em, theta, r, v)
    assert np.allclose(per, want, rtol=1e-6)
    assert scale == pytest.approx(max(1.0, want.max()), rel=1e-6)
    # residuals within their variance's reach give no factor; twice the residuals, four times the z^2
    assert param_scale_loo(em, theta, 1e-3 * r, v)[0] == 1.0
    assert np.allclose(param_scale_loo(em, theta, 2 * r, v)[1], 4 * want, rtol=1e-6)


def test_emulator_param_scale_multiplies_the_variance_and_can_be_turned_off():
    design = design_points({"a": (0, 1), "b": (0, 1)}, ["a", "b"], 24)
    Y = np.c_[np.sin(5 * design[:, 0]) * design[:, 1], np.cos(4 * design[:, 1]) + design[:, 0] ** 2,
              design[:, 0] * design[:, 1]]
    on = fit_emulator(design, Y, [0, 0], [1, 1])
    off = fit_emulator(design, Y, [0, 0], [1, 1], param_scale=False)
    assert off.param_scale == 1.0 and off.loo_param_z2 is None
    assert on.param_scale >= 1.0 and on.param_scale == pytest.approx(max(1.0, float(np.max(on.loo_param_z2))))
    t = np.array([[0.31, 0.77], [0.5, 0.5]])
    (m1, v1), (m0, v0) = on.predict_scores(t), off.predict_scores(t)
    assert np.allclose(m1, m0) and np.allclose(v1, on.param_scale * v0)
    assert spec_from_config(compose(["calibrate.emulator_param_scale=false"], config_name="calibrate").calibrate).emulator_param_scale is False


def test_twin_truths_are_drawn_from_the_prior_and_a_different_truth_box_is_refused():
    from avalanche_pinn.calibration.twins import draw_truths

    for preset in ("calibration_twins", "calibration_twins_sequential"):
        cfg = compose([f"experiment={preset}"], config_name="calibrate")
        spec = spec_from_config(cfg.calibrate)
        assert spec.bounds == {"delta_deg": (24.0, 32.0), "phi_deg": (20.0, 32.0)}  # the truth ranges
        tw = dict(cfg.calibrate.twins)
        t = draw_truths(spec, tw)
        assert t.shape == (20, 2)
        lo, hi = np.array(spec.lo_hi())
        assert np.all(t >= lo) and np.all(t <= hi)
        # uniform on the prior: the seeded draws scaled to the bounds
        u = np.random.default_rng(int(tw["seed"])).random((20, 2))
        assert np.allclose(t, lo + u * (hi - lo))
        # more trials extend the same draws: trial t's truth does not depend on n_trials
        assert np.allclose(draw_truths(spec, dict(tw, n_trials=40))[:20], t)
        # a truth box equal to the prior is accepted, another one refused
        ok = dict(tw, truth_bounds={"delta_deg": [24.0, 32.0], "phi_deg": [20.0, 32.0]})
        assert np.allclose(draw_truths(spec, ok), t)
        bad = dict(tw, truth_bounds={"delta_deg": [25.0, 31.0], "phi_deg": [20.0, 32.0]})
        with pytest.raises(ValueError, match="truth_bounds"):
            draw_truths(spec, bad)


def test_twin_summary_coverage_and_binomial_interval(tmp_path):
    lo, hi = clopper_pearson(18, 20)
    assert 0.68 < lo < 0.69 and 0.98 < hi < 0.99  # exact interval of 18 / 20
    rows = [{"case": "c4", "trial": i, "data": "map", "noise_mm": 1.0, "param": "delta_deg", "truth": 28.0,
             "estimate": 28.0 + (0.1 if i < 15 else 0.5), "q05": 27.8, "q95": 28.2, "width_90": 0.4,
             "error": 0.1 if i < 15 else 0.5, "covered": int(i < 15), "crb_width_90": 0.2,
             "crb_width_90_conditional": 0.1, "width_over_crb": 2.0, "identifiable": 1, "emulator_loo_rmse_mm": 0.1,
             "posterior_wall_s": 1.0} for i in range(20)]
    s = twin_summary(rows)[0]
    assert s["coverage"] == 0.75 and s["within_bar"] == 0.75 and s["width_over_crb_median"] == 2.0
    cols = list(rows[0])
    (tmp_path / "twins.csv").write_text(",".join(cols) + "\n" + "".join(
        ",".join(str(r[c]) for c in cols) + "\n" for r in rows))
    text = write_report(tmp_path).read_text()
    assert "| c4 | map | 1 | delta_deg | 20 |" in text and "0.75" in text
    assert (tmp_path / "twins_summary.csv").is_file()


def test_chance_of_meeting_the_coverage_bar_and_merged_sweeps():
    from avalanche_pinn.calibration.report import chance_line, coverage_line, in_bar_probability, merge_twin_metas
    from scipy.stats import binom

    # a calibrated 90 % interval over 20 trials covers 16-19 of them with probability sum_k pmf(k; 20, 0.9)
    assert in_bar_probability(20) == pytest.approx(sum(binom.pmf(k, 20, 0.9) for k in range(16, 20)))
    assert in_bar_probability(20) == pytest.approx(0.8352, abs=1e-4)
    summ = [{"case": "c4", "data": "map", "noise_mm": 0.0, "param": p, "trials": 20, "coverage": c}
            for p, c in (("delta_deg", 0.9), ("phi_deg", 1.0))]
    assert coverage_line(summ).startswith("Coverage inside 80-97 %: 1 of 2 settings; outside: c4 map 0 mm phi_deg")
    assert "about 0.3 of 2 settings" in chance_line(summ)
    a = {"case": "c4", "trials": 20, "first_trial": 0, "solver_runs": 164, "wall_time_s": 10.0, "truths": [[1, 2]]}
    b = {"case": "c4", "trials": 20, "first_trial": 20, "solver_runs": 100, "wall_time_s": 5.0, "truths": [[3, 4]]}
    m = merge_twin_metas([b, a])
    assert m["trials"] == 40 and m["solver_runs"] == 264 and m["wall_time_s"] == 15.0
    assert m["truths"] == [[1, 2], [3, 4]] and len(m["parts"]) == 2


def test_paper_areas_file_matches_the_paper_table():
    from avalanche_pinn.calibration.titan2d import titan2d_areas

    areas = titan2d_areas()
    assert sorted(areas) == ["c1", "c2", "c3", "c4"]
    table = ROOT.parent / "shared" / "paper" / "tables" / "metrics_2d.csv"
    if not table.is_file():
        pytest.skip("the paper's tables are not here")
    import pandas as pd

    df = pd.read_csv(table)
    for _, r in df.iterrows():
        assert areas[str(r["case"]).lower()] == pytest.approx(float(r["area_titan2d_final_m2"]))


# ---- end to end on a coarse grid ---------------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["calibration_twins", "calibration_twins_sequential"])
def test_tiny_twin_study_runs_the_chosen_trials_and_writes_its_rows(tmp_path, preset):
    """Both twin presets end to end on a coarse grid: trials first_trial..n_trials-1 only, one row per trial and
    angle with the truth drawn from the prior."""
    import csv

    from avalanche_pinn.calibration.twins import COLUMNS, SEQ_COLUMNS, draw_truths, run_twins

    ov = [f"experiment={preset}", "case=c4", f"reference.cache_dir={tmp_path / 'cache'}", "reference.dx=0.04",
          "calibrate.n_design=12", "calibrate.n_steps=200", "calibrate.n_burn=50", "calibrate.n_walkers=8",
          "calibrate.profile_points=21", "calibrate.workers=1", "calibrate.twins.n_trials=3",
          "++calibrate.twins.first_trial=1", "calibrate.twins.data=[points10]", "calibrate.twins.noise_mm=[1.0]"]
    cfg = compose(ov, config_name="calibrate")
    meta = run_twins(cfg, tmp_path / "out")
    seq = preset.endswith("sequential")
    with open(tmp_path / "out" / f"{'twins_seq' if seq else 'twins'}_c4.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(SEQ_COLUMNS if seq else COLUMNS)
    assert sorted({int(r["trial"]) for r in rows}) == [1, 2] and len(rows) == 4 and meta["trials"] == 2
    truths = draw_truths(spec_from_config(cfg.calibrate), dict(cfg.calibrate.twins))
    for r in rows:
        i = ["delta_deg", "phi_deg"].index(r["param"])
        assert float(r["truth"]) == pytest.approx(truths[int(r["trial"])][i])
        assert int(r["covered"]) == int(float(r["q05"]) <= float(r["truth"]) <= float(r["q95"]))
        assert float(r["crb_width_90"]) > 0


def test_tiny_calibration_recovers_delta_and_flags_phi_not_identifiable(tmp_path):
    """P1-P10 from a coarse C4 solve at delta = 26.5 deg: delta recovered inside its interval; phi from ten points
    is not identifiable and the run says so."""
    from avalanche_pinn.calibration.forward import solve_batch
    from avalanche_pinn.calibration.run import calibrate, final_lines
    from avalanche_pinn.reference.observations import sample_observations

    cache = tmp_path / "cache"
    base = ["case=c4", f"reference.cache_dir={cache}"] + COARSE
    cfg0 = compose(base, config_name="calibrate")
    truth = {"delta_deg": 26.5, "phi_deg": 24.0}
    run = solve_batch(cfg0.case, cfg0.reference, [truth], workers=1)[0]

    class _R:  # sample_observations reads x, y, t, h like a ReferenceResult
        x, y, t, h = run.x, run.y, np.array([run.t]), run.h[None]

    pts = cfg0.case.observation_points_m
    obs = sample_observations(_R, [tuple(p) for p in pts])
    _points_csv(tmp_path / "p.csv", zip(obs["x"], obs["y"], obs["t"], obs["h"]))
    cfg = compose(base + [f"data.observations={tmp_path / 'p.csv'}", "calibrate.noise_mm=0.5"],
                  config_name="calibrate")
    rep = calibrate(cfg, tmp_path / "out", log=lambda m: None)
    d = rep["parameters"]["delta_deg"]
    assert d["interval_90"][0] <= truth["delta_deg"] <= d["interval_90"][1]
    assert abs(d["estimate"] - truth["delta_deg"]) < 1.0 and d["identifiable"]
    assert rep["identifiable"]["phi_deg"] is False
    assert any("phi_deg" in ln and "NOT IDENTIFIABLE" in ln for ln in final_lines(rep, tmp_path / "out"))
    saved = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert saved["cost"]["solver_runs"] == 12 + 8 + 1 and saved["parameters"]["delta_deg"]["crb_width_90"] > 0
    for f in ("misfit_profiles.png", "posterior_pairs.png", "fit_p.png"):
        assert (tmp_path / "out" / "figures" / f).is_file()
    assert (tmp_path / "out" / "posterior_samples.csv").is_file()
    # a second run reuses every solve from the content-hash cache
    rep2 = calibrate(cfg, tmp_path / "out2", log=lambda m: None)
    assert rep2["cost"]["solver_runs_from_cache"] == rep2["cost"]["solver_runs"]


# ---- the second stage and the study tables ---------------------------------------------------------------------
def test_refine_box_covers_the_first_posterior_and_the_stencil():
    from avalanche_pinn.calibration.run import box_edge_mass, local_design, refine_box, refine_thetas

    spec = spec_from_config({"params": ["delta_deg", "phi_deg"],
                             "bounds": {"delta_deg": [23, 33], "phi_deg": [18, 34]}})
    rng = np.random.default_rng(0)
    s = np.c_[28 + 0.05 * rng.standard_normal(4000), 26 + 3 * rng.standard_normal(4000)]
    lo, hi = refine_box(s, spec)
    # delta: the posterior is narrow, the box is the stencil's +-0.5 deg; phi: its quantiles widened, clipped
    assert lo[0] == pytest.approx(np.median(s[:, 0]) - 0.5) and hi[0] == pytest.approx(np.median(s[:, 0]) + 0.5)
    assert lo[1] < np.quantile(s[:, 1], 0.005) and 18 <= lo[1] and hi[1] <= 34
    th = refine_thetas(np.median(s, axis=0), (lo, hi), spec)
    assert len(th) == 1 + 4 + spec.refine_points
    assert all(np.all(t >= lo - 1e-9) and np.all(t <= hi + 1e-9) for t in th)
    design = np.array([[23.5, 20.0], [28.1, 25.0], [32.0, 33.0], [27.9, 30.0]])
    assert list(local_design(design, (lo, hi), 1)) == [1, 3]
    assert len(local_design(design, (lo, hi), 3)) == 3
    assert box_edge_mass(s, (lo, hi), spec)[0] < 0.01


def test_stencil_model_is_exact_for_parabolas_along_the_axes():
    from avalanche_pinn.calibration.surrogate import StencilModel

    A = np.random.default_rng(1).standard_normal((50, 2))
    Bq = np.random.default_rng(2).standard_normal((50, 2))
    f = lambda th: A @ (th - [28.0, 24.0]) + Bq @ (th - [28.0, 24.0]) ** 2 + 3.0  # noqa: E731
    c, h = np.array([28.2, 23.5]), np.array([0.5, 0.5])
    pts = [c] + post.fd_points(c, h, [23, 18], [33, 34])
    m = StencilModel(c, h, np.stack([f(p) for p in pts]))
    for th in (np.array([28.7, 22.0]), np.array([27.1, 25.3])):
        mean, var = m.predict_scores(th[None])
        assert np.allclose(m.mean + m.W @ mean[0], f(th), atol=1e-9) and np.all(var < 1e-9)


def test_collect_replaces_the_swept_case_and_keeps_the_other(tmp_path):
    from avalanche_pinn.calibration.report import collect_twins
    from avalanche_pinn.calibration.twins import COLUMNS, SEQ_COLUMNS

    def rows(case, est, cols):
        base = {c: 0 for c in cols}
        base.update(case=case, trial=0, data="map", noise_mm=1.0, param="delta_deg", truth=28.0, estimate=est,
                    q05=27.0, q95=29.0, width_90=2.0, error=est - 28.0, covered=1, crb_width_90=1.0,
                    crb_width_90_conditional=1.0, width_over_crb=2.0, identifiable=1, emulator_loo_rmse_mm=0.1,
                    posterior_wall_s=1.0, stage1_q05=27.0, stage1_q95=29.0, stage1_estimate=est, box_lo=26.0,
                    box_hi=30.0)
        return ",".join(cols) + "\n" + ",".join(str(base[c]) for c in cols) + "\n"

    out, sweep = tmp_path / "results", tmp_path / "sweep" / "0"
    out.mkdir()
    sweep.mkdir(parents=True)
    (out / "twins.csv").write_text(rows("c2", 27.5, COLUMNS) + rows("c4", 28.5, COLUMNS).split("\n", 1)[1])
    (sweep / "twins_c2.csv").write_text(rows("c2", 27.9, COLUMNS))
    (sweep / "twins_c2.json").write_text("{}")
    (sweep / "twins_seq_c4.csv").write_text(rows("c4", 28.1, SEQ_COLUMNS))
    # what the sweep's own collection callback leaves beside the jobs: not per-case files
    (sweep.parent / "twins_sequential.csv").write_text(rows("c4", 28.1, SEQ_COLUMNS))
    (sweep.parent / "twins.csv").write_text(rows("c2", 27.9, COLUMNS))
    collect_twins(sweep.parent, out)
    text = (out / "twins.csv").read_text().splitlines()
    assert len(text) == 3 and any(ln.startswith("c4,") and ",28.5," in ln for ln in text)
    assert any(ln.startswith("c2,") and ",27.9," in ln for ln in text)
    assert not any(",27.5," in ln for ln in text)
    seq = (out / "twins_sequential.csv").read_text().splitlines()
    assert len(seq) == 2 and ",28.1," in seq[1] and (out / "twins_c2.json").is_file()
    assert (out / "twins_sequential_summary.csv").is_file()


def test_refine_auto_keeps_one_stage_for_a_deposit_map():
    from types import SimpleNamespace

    from avalanche_pinn.calibration.spec import two_stages

    base = {"params": ["delta_deg"], "bounds": {"delta_deg": [20, 30]}}
    pts, dmap = SimpleNamespace(kind="points"), SimpleNamespace(kind="map")
    auto = spec_from_config(base)
    assert auto.refine == "auto" and two_stages(auto, [pts]) and two_stages(auto, [])
    assert auto.gauss_newton is False
    assert not two_stages(auto, [pts, dmap])
    assert two_stages(spec_from_config({**base, "refine": True}), [dmap])
    assert not two_stages(spec_from_config({**base, "refine": "false"}), [pts])
    with pytest.raises(ValueError, match="calibrate.refine"):
        spec_from_config({**base, "refine": "sometimes"})
    from avalanche_pinn.calibration.spec import uses_gauss_newton

    dmap.noise, pts.noise = 1.0, 1.0
    gn_auto = spec_from_config({**base, "gauss_newton": "auto"})
    assert not uses_gauss_newton(auto, [dmap])  # off by default
    assert uses_gauss_newton(gn_auto, [dmap]) and not uses_gauss_newton(gn_auto, [pts])
    dmap.noise = 0.0  # exact data: no Laplace width
    assert not uses_gauss_newton(gn_auto, [dmap]) and uses_gauss_newton(spec_from_config({**base, "gauss_newton": True}),
                                                                      [pts])
    with pytest.raises(ValueError, match="calibrate.gauss_newton"):
        spec_from_config({**base, "gauss_newton": "sometimes"})


def test_a_deposit_map_ends_with_gauss_newton_on_the_solver(tmp_path):
    """A coarse C4 map at delta 26.5, phi 24 plus 1 mm noise: the one-stage emulator estimate, then Gauss-Newton on
    the solver and its Laplace posterior (auto: for a map); the cost counts its solves; false (the default) keeps
    the emulator's posterior; true with exact data is refused before any solve."""
    from avalanche_pinn.calibration.forward import solve_batch
    from avalanche_pinn.calibration.run import calibrate, final_lines

    base = ["case=c4", f"reference.cache_dir={tmp_path / 'cache'}", "calibrate.map_design=12"] + COARSE
    cfg0 = compose(base, config_name="calibrate")
    run = solve_batch(cfg0.case, cfg0.reference, [{"delta_deg": 26.5, "phi_deg": 24.0}], workers=1)[0]
    h = run.h + 1e-3 * np.random.default_rng(0).standard_normal(run.h.shape)
    np.savez(tmp_path / "map.npz", h=h)
    ov = base + [f"data.observations={tmp_path / 'map.npz'}", "calibrate.noise_mm=1.0"]
    rep = calibrate(compose(ov + ["calibrate.gauss_newton=auto"], config_name="calibrate"), tmp_path / "out",
                    log=lambda m: None)
    g = rep["design"]["gauss_newton"]
    assert g is not None and g["solves"] >= 5 and g["chi2_per_value_end"] <= g["chi2_per_value_start"]
    assert rep["cost"]["solver_runs"] == 12 + g["solves"] + 5  # design, Gauss-Newton, the check and its bound
    assert rep["estimate_is"].startswith("median of the Laplace posterior")
    d = rep["parameters"]["delta_deg"]
    assert abs(d["estimate"] - 26.5) < 0.5 and d["interval_90"][0] < d["estimate"] < d["interval_90"][1]
    assert any("Gauss-Newton" in ln for ln in final_lines(rep, tmp_path / "out"))
    assert set(g["reading_error_rms_sd"]) == {"delta_deg", "phi_deg"}
    rep0 = calibrate(compose(ov, config_name="calibrate"), tmp_path / "out0", log=lambda m: None)
    assert rep0["design"]["gauss_newton"] is None and rep0["estimate_is"] == "posterior median"
    with pytest.raises(ValueError, match="gauss_newton=true needs"):
        calibrate(compose(base + [f"data.observations={tmp_path / 'map.npz'}", "calibrate.noise_mm=0",
                                  "calibrate.gauss_newton=true"], config_name="calibrate"), tmp_path / "x",
                  log=lambda m: None)
    assert not (tmp_path / "x").exists()
