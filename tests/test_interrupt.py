"""Ctrl-C and kill mid-training lose nothing: resume from last.ckpt ends where an uninterrupted run ends."""
import json
import signal
import subprocess
import sys
import time

import pytest

from avalanche_pinn.pipeline import train
from conftest import ROOT, compose

BASE = ["case=sh1d_coupled", "trainer.epochs=400", "data.n_collocation=256", "data.n_ic=128", "data.n_bc=64",
        "model.width=16", "model.depth=2", "trainer.val_every=100", "trainer.ckpt_every=20", "trainer.log_every=20",
        "trainer.progress_bar=false", "evaluation.nx=101", "evaluation.nt=21", "evaluation.figures=false",
        "data.resample_every=50"]


def start(run_dir, extra=()):
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), f"hydra.run.dir={run_dir}", *BASE, *extra],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def wait_for_checkpoint(run_dir, proc, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if list((run_dir / "checkpoints").glob("step*.ckpt")):
            return
        time.sleep(0.2)
    raise AssertionError("no checkpoint appeared")


# the kill case carries the weight average (optim.ema_decay), which the checkpoint must hold, and residual-based
# resampling (its draws depend on the restored network and generator) in one run; each alone and a plain kill are
# in `make test-slow` (~25 s per case: CI's budget)
@pytest.mark.parametrize("sig, extra", [
    (signal.SIGINT, ()),
    (signal.SIGKILL, ("optim.ema_decay=0.9", "data.residual_pool=3")),
    pytest.param(signal.SIGKILL, (), marks=pytest.mark.slow),
    pytest.param(signal.SIGKILL, ("optim.ema_decay=0.9",), marks=pytest.mark.slow),
    pytest.param(signal.SIGKILL, ("data.residual_pool=3",), marks=pytest.mark.slow)])
def test_interrupted_run_resumes_to_the_same_metrics(tmp_path, sig, extra):
    run_dir = tmp_path / "run"
    proc = start(run_dir, extra)
    wait_for_checkpoint(run_dir, proc)
    time.sleep(0.5)
    proc.send_signal(sig)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    status = json.loads((run_dir / "metrics.json").read_text())["status"]
    assert status != "ok"  # "failed" after Ctrl-C, still "running" after a kill: never a success
    assert (run_dir / "checkpoints" / "last.ckpt").is_file()
    resumed = start(run_dir, [*extra, "ckpt_path=last"])
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()
    after = json.loads((run_dir / "metrics.json").read_text())
    reference = train(compose([*BASE, *extra]), tmp_path / "uninterrupted")
    assert after["status"] == "ok" and after["epochs"] == reference["epochs"] == 400
    for key in ("rmse_h_mean", "rmse_u_mean", "rmse_u_wet_mean"):
        assert after[key] == pytest.approx(reference[key], rel=1e-5), key


def test_too_large_learning_rate_ends_cleanly(tmp_path):
    metrics = train(compose([*BASE, "optim.lr=0.1", "trainer.epochs=100"]), tmp_path)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["status"] in ("ok", "failed") and on_disk == json.loads(json.dumps(metrics))
    if on_disk["status"] == "failed":
        assert "non-finite" in on_disk["reason"]


def test_non_finite_loss_names_the_term_and_keeps_the_checkpoint(tmp_path, monkeypatch):
    from avalanche_pinn.models.pinn_module import PINNModule

    original = PINNModule.loss_terms

    def poisoned(self, points):
        terms = original(self, points)
        if self.global_step >= 30:
            terms["ic"] = terms["ic"] * float("nan")
        return terms

    monkeypatch.setattr(PINNModule, "loss_terms", poisoned)
    metrics = train(compose([*BASE, "trainer.epochs=100"]), tmp_path)
    assert metrics["status"] == "failed" and "ic" in metrics["reason"] and "step 30" in metrics["reason"]
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "failed"
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()
    assert not (tmp_path / "fields.npz").exists()


def test_first_ctrl_c_waits_for_the_step_to_end_and_a_second_stops_at_once(tmp_path):
    from avalanche_pinn.pipeline import SaveOnInterrupt

    callback = SaveOnInterrupt(tmp_path / "last.ckpt")
    callback.on_train_batch_end(None, None, None, None, 0)  # no Ctrl-C yet: the step ends normally
    callback._request_stop(signal.SIGINT, None)  # the first one only sets the flag ...
    with pytest.raises(KeyboardInterrupt):
        callback.on_train_batch_end(None, None, None, None, 0)  # ... acted on once the step is over
    with pytest.raises(KeyboardInterrupt):
        callback._request_stop(signal.SIGINT, None)  # the second one at once


@pytest.mark.slow
def test_ctrl_c_at_any_moment_resumes_bit_identically(tmp_path):
    """Ctrl-C at eight moments spread over the run: every resume ends exactly where the uninterrupted run ends
    (before Ctrl-C was deferred to the end of the step, one landing mid-step could checkpoint a state no
    uninterrupted run passes through)."""
    reference = train(compose(BASE), tmp_path / "uninterrupted")
    for i, delay in enumerate([0.05, 0.13, 0.21, 0.34, 0.47, 0.6, 0.77, 0.91]):
        run_dir = tmp_path / f"run{i}"
        proc = start(run_dir)
        wait_for_checkpoint(run_dir, proc)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        assert start(run_dir, ["ckpt_path=last"]).wait(timeout=300) == 0
        after = json.loads((run_dir / "metrics.json").read_text())
        assert after["status"] == "ok"
        for key in ("rmse_h_mean", "rmse_u_mean", "rmse_u_wet_mean"):
            assert after[key] == reference[key], (delay, key)
