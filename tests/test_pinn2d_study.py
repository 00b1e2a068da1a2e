"""studies/pinn2d: the convergence figure from a scored CSV, and its refusals (the scoring itself runs on a tiny
Lagrangian run in test_lagrangian.py)."""
import pandas as pd

from avalanche_pinn.studies import pinn2d


def scored(tmp_path):
    rows = [{"label": label, "case": "c4", "seed": seed, "epochs": epochs, "iou_mean": 0.6 + 0.01 * seed,
             "depth_l1_rel_mean": 0.5, "speed_at_ref_rest_m_s": 0.02, "holdout_loss": 1.0}
            for label in ("plain", "march") for seed in range(3) for epochs in (750, 1500)]
    csv = tmp_path / "runs.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    return csv


def test_figure_has_one_row_per_case_and_a_line_per_label(tmp_path):
    fig = pinn2d.convergence_figure(pd.read_csv(scored(tmp_path)))
    assert len(fig.axes) == len(pinn2d.PANELS)
    assert [len(ax.lines) for ax in fig.axes[:1]] == [2]
    assert list(fig.axes[0].lines[0].get_ydata()) == [61.0, 61.0]  # the seeds' mean IoU, in %, per budget


def test_figure_command_writes_the_png(tmp_path, capsys):
    assert pinn2d.main(["figure", "--csv", str(scored(tmp_path)), "--out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_refusals_name_what_is_missing(tmp_path, capsys):
    assert pinn2d.main(["score", str(tmp_path / "nope"), "--label", "x", "--csv", str(tmp_path / "r.csv")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert pinn2d.main(["score", str(tmp_path), "--label", "x", "--csv", str(tmp_path / "r.csv")]) == 2
    assert "no run folders" in capsys.readouterr().err
    assert pinn2d.main(["figure", "--csv", str(tmp_path / "r.csv"), "--out", str(tmp_path / "c.png")]) == 2
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "c.png").exists()


def test_a_1d_run_is_refused_in_one_line_and_nothing_is_written(tmp_path, capsys):
    import json

    from omegaconf import OmegaConf

    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / "metrics.json").write_text(json.dumps({"status": "ok"}))
    OmegaConf.save(OmegaConf.create({"case": {"kind": "sh1d"}}), run / ".hydra" / "config.yaml")
    assert pinn2d.main(["score", str(run), "--label", "x", "--csv", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err
    assert "case.kind='sh1d'" in err and err.count("\n") == 1
    assert not (tmp_path / "r.csv").exists()
