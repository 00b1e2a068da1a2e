"""The ensemble of finished 2D runs: its fields (mass and momentum kept), its scoring, and its input checks."""
import copy
import json

import numpy as np
import pytest
from omegaconf import OmegaConf

from avalanche_pinn import io
from avalanche_pinn.evaluation import ensemble
from conftest import compose
from test_end_to_end_2d import TINY_2D


def _fields(rng, nt=3, nx=5, ny=4):
    h = np.maximum(rng.normal(0.01, 0.01, (nt, nx, ny)), 0.0)
    return {"h": h, "u": rng.normal(size=h.shape), "v": rng.normal(size=h.shape)}


def test_combine_keeps_volume_and_momentum():
    rng = np.random.default_rng(0)
    members = [_fields(rng) for _ in range(3)]
    members[0]["h"][:, 0, 0] = members[1]["h"][:, 0, 0] = members[2]["h"][:, 0, 0] = 0.0  # dry in every member
    out = ensemble.combine(members, threshold=0.01)
    # volume: the ensemble's is the members' mean; momentum: sum h u over the members, per cell
    np.testing.assert_allclose(out["h"].sum(axis=(1, 2)), np.mean([m["h"].sum(axis=(1, 2)) for m in members], axis=0))
    for key in ("u", "v"):
        np.testing.assert_allclose(3 * out["h"] * out[key], sum(m["h"] * m[key] for m in members), atol=1e-15)
        assert (out[key][:, 0, 0] == 0).all()
    wet = sum((m["h"] > 0.01).astype(float) for m in members) / 3
    np.testing.assert_array_equal(out["wet_fraction"], wet)
    np.testing.assert_allclose(out["h_std"], np.std([m["h"] for m in members], axis=0))


def test_combine_needs_two_members():
    with pytest.raises(ensemble.EnsembleError, match="at least 2"):
        ensemble.combine([_fields(np.random.default_rng(0))], threshold=0.01)


def _fake_run(run_dir, cfg, fields, case="c4", status="ok", iou=0.5, train_time=10.0):
    """A finished run's folder as train.py leaves it (config, fields.npz, metrics.json)."""
    (run_dir / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, run_dir / ".hydra" / "config.yaml")
    io.write_npz(run_dir / "fields.npz", **fields)
    io.write_json(run_dir / "metrics.json", {"case": case, "status": status, "iou_mean": iou,
                                             "rmse_h_global_m": 0.001, "train_time_s": train_time})
    return run_dir


@pytest.fixture(scope="module")
def tiny_c4():
    from avalanche_pinn.reference.api import load_or_compute
    from avalanche_pinn.scenes import build_scene

    cfg = compose(["case=c4", *TINY_2D])
    return cfg, load_or_compute(build_scene(cfg.case), cfg.reference)


def _reference_fields(ref, factor):
    return {"x": ref.x, "y": ref.y, "t": ref.t, "h": factor * ref.h, "u": ref.u, "v": ref.v}


def test_ensemble_of_three_runs_scores_against_the_reference(tmp_path, tiny_c4):
    cfg, ref = tiny_c4
    # members 30 % too deep, 30 % too shallow and exact: their mean depth is the reference itself (their median too,
    # but not their momentum-weighted velocity: the deep one's u is 0.3 m/s fast, the shallow one's 0.3 slow)
    factors, offsets = (1.3, 0.7, 1.0), (0.3, -0.3, 0.0)
    runs = []
    for k, (factor, offset) in enumerate(zip(factors, offsets)):
        fields = _reference_fields(ref, factor)
        fields["u"] = ref.u + offset
        runs.append(_fake_run(tmp_path / f"run{k}", cfg, fields, iou=0.6 + 0.1 * k))
    out = tmp_path / "ens"
    assert ensemble.main([str(r) for r in runs] + ["--out", str(out)]) == 0
    scalars = json.loads((out / "metrics.json").read_text())
    assert scalars["kind"] == "ensemble" and scalars["n_members"] == 3
    assert scalars["rmse_h_global_m"] == pytest.approx(0.0, abs=1e-12)
    assert scalars["iou_mean"] == pytest.approx(1.0)
    assert scalars["member_iou_mean_mean"] == pytest.approx(0.7) and scalars["train_time_s_total"] == 30.0
    fields = np.load(out / "fields.npz")
    np.testing.assert_allclose(fields["h"], ref.h)
    wet = ref.h > 0
    # sum f_k (u + d_k) / sum f_k = u + (1.3 * 0.3 - 0.7 * 0.3) / 3 = u + 0.06 (a plain mean: u + 0)
    np.testing.assert_allclose(fields["u"][wet], ref.u[wet] + 0.06, atol=1e-12)
    assert (fields["u"][~wet] == 0).all()
    assert {"h_std", "wet_fraction", "x", "y", "t", "v"} <= set(fields.files)
    for name in ("footprint", "wet_fraction", "error_vs_time"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000


def test_a_multirun_folder_expands_to_its_jobs(tmp_path, tiny_c4):
    cfg, ref = tiny_c4
    for k in range(3):
        _fake_run(tmp_path / "sweep" / str(k), cfg, _reference_fields(ref, 1.0))
    assert [p.name for p in ensemble.member_dirs([tmp_path / "sweep"])] == ["0", "1", "2"]


@pytest.mark.parametrize("spoil, message", [
    ("failed", "run status 'failed'"),
    ("case", "case 'c1', the first run's is 'c4'"),
    ("grid", "its x grid differs"),
    ("no_metrics", "no metrics.json"),
    ("twice", "listed twice"),
    ("one", "at least 2 runs"),
    ("missing", "no such folder"),
    ("settings", "its reference (scene and solver settings"),
    ("corrupt", "cannot be read"),
])
def test_bad_members_fail_before_any_output(tmp_path, tiny_c4, capsys, spoil, message):
    cfg, ref = tiny_c4
    good = _fake_run(tmp_path / "good", cfg, _reference_fields(ref, 1.0))
    fields = _reference_fields(ref, 1.0)
    if spoil == "grid":
        fields["x"] = fields["x"] + 0.01
    other_cfg = cfg
    if spoil == "settings":  # same case name and grid, another friction angle: the first run's reference won't do
        other_cfg = copy.deepcopy(cfg)
        other_cfg.case.delta_deg = 30.0
    other = _fake_run(tmp_path / "other", other_cfg, fields, status="failed" if spoil == "failed" else "ok",
                      case="c1" if spoil == "case" else "c4")
    if spoil == "no_metrics":
        (other / "metrics.json").unlink()
    if spoil == "corrupt":
        (other / "fields.npz").write_bytes(b"PK\x03\x04 truncated")
    args = {"twice": [good, good], "one": [good], "missing": [good, tmp_path / "nowhere"]}.get(spoil, [good, other])
    out = tmp_path / "ens"
    assert ensemble.main([str(a) for a in args] + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_seed_sweep_gets_its_ensemble_and_other_sweeps_do_not(tmp_path, tiny_c4):
    from avalanche_pinn import report

    cfg, ref = tiny_c4
    for name, overrides in (("seeds", lambda k: [f"seed={k}"]), ("widths", lambda k: [f"seed={k}", f"model.width={8 * (k + 1)}"])):
        for k, factor in enumerate((1.2, 0.8)):
            run = _fake_run(tmp_path / name / str(k), cfg, _reference_fields(ref, factor))
            OmegaConf.save(OmegaConf.create(overrides(k)), run / ".hydra" / "overrides.yaml")
        report.aggregate(tmp_path / name, figures=False)
    scalars = json.loads((tmp_path / "seeds" / report.ENSEMBLE / "metrics.json").read_text())
    assert scalars["n_members"] == 2 and scalars["rmse_h_global_m"] == pytest.approx(0.0, abs=1e-12)
    assert not (tmp_path / "widths" / report.ENSEMBLE).exists()
    # aggregating again (python -m avalanche_pinn.report SWEEP): the ensemble folder is neither a job nor a member
    frame = report.aggregate(tmp_path / "seeds", figures=False)
    assert list(frame["job"].astype(str)) == ["0", "1"]
    assert json.loads((tmp_path / "seeds" / report.ENSEMBLE / "metrics.json").read_text())["n_members"] == 2


def test_a_failed_rerun_leaves_no_metrics_beside_new_files(tmp_path, tiny_c4, monkeypatch):
    cfg, ref = tiny_c4
    runs = [_fake_run(tmp_path / f"run{k}", cfg, _reference_fields(ref, f)) for k, f in enumerate((1.2, 0.8))]
    out = tmp_path / "ens"
    ensemble.evaluate(runs, out, draw_figures=False)
    assert (out / "metrics.json").is_file()

    def broken(*args, **kwargs):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(ensemble.figures2d, "all_figures", broken)
    with pytest.raises(RuntimeError):
        ensemble.evaluate(runs, out)
    assert (out / "fields.npz").is_file() and not (out / "metrics.json").exists()


def test_out_over_another_runs_results_is_refused_unless_forced(tmp_path, tiny_c4, capsys):
    cfg, ref = tiny_c4
    members = [_fake_run(tmp_path / f"m{k}", cfg, _reference_fields(ref, f)) for k, f in enumerate((0.9, 1.1))]
    finished = _fake_run(tmp_path / "finished", cfg, _reference_fields(ref, 1.0), iou=0.77)
    before = {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()}
    args = [str(m) for m in members] + ["--out", str(finished), "--no-figures"]
    assert ensemble.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "--force" in err and len(err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in finished.iterdir() if p.is_file()} == before  # untouched
    out = tmp_path / "ens"
    assert ensemble.main([str(m) for m in members] + ["--out", str(out), "--no-figures"]) == 0
    # the same members again into their own earlier ensemble: allowed; other members: refused
    assert ensemble.main([str(m) for m in members] + ["--out", str(out), "--no-figures"]) == 0
    third = _fake_run(tmp_path / "m2", cfg, _reference_fields(ref, 1.0))
    assert ensemble.main([str(members[0]), str(third), "--out", str(out), "--no-figures"]) == 2
    assert ensemble.main(args + ["--force"]) == 0
    assert json.loads((finished / "metrics.json").read_text())["kind"] == "ensemble"
