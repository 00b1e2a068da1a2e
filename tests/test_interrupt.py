"""Ctrl-C and kill mid-training lose nothing: resume from last.ckpt ends where an uninterrupted run ends."""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from avalanche_pinn.pipeline import train
from conftest import BACKGROUND, ROOT, compose, run_cli

BASE = ["case=sh1d_coupled", "trainer.epochs=400", "data.n_collocation=256", "data.n_ic=128", "data.n_bc=64",
        "model.width=16", "model.depth=2", "trainer.val_every=100", "trainer.ckpt_every=20", "trainer.log_every=20",
        "trainer.progress_bar=false", "evaluation.nx=101", "evaluation.nt=21", "evaluation.figures=false",
        "data.resample_every=50"]


def start(run_dir, extra=(), popen=subprocess.Popen):
    return popen([sys.executable, str(ROOT / "train.py"), f"hydra.run.dir={run_dir}", *BASE, *extra],
                 cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def wait_for_checkpoint(run_dir, proc, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if list((run_dir / "checkpoints").glob("step*.ckpt")):
            return
        time.sleep(0.2)
    raise AssertionError("no checkpoint appeared")


def ctrl_c_in_this_process(run_dir, extra=()) -> int:
    """train.py's command line run in this process and Ctrl-C'd (SIGINT to this process, as a terminal sends it) 0.5 s
    after its first periodic checkpoint; returns its exit status. Around the run SIGINT goes to a stand-in that only
    records it, so that one landing after the run ended (its own handler gone) fails this test, not the session."""
    landed_outside = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: landed_outside.append(signum))
    finished = threading.Event()

    def press():
        deadline = time.time() + 120
        while time.time() < deadline and not finished.is_set():
            if list((run_dir / "checkpoints").glob("step*.ckpt")):
                time.sleep(0.5)
                os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.2)

    presser = threading.Thread(target=press, daemon=True)
    presser.start()
    try:
        out = run_cli("train.py", [f"hydra.run.dir={run_dir}", *BASE, *extra])
    finally:
        finished.set()
        presser.join()
        signal.signal(signal.SIGINT, previous)
    assert not landed_outside, "Ctrl-C came after the run had ended"
    return out.returncode


def kill_in_its_own_process(run_dir, sig, extra, popen=subprocess.Popen) -> int:
    """train.py in a process of its own, sent `sig` 0.5 s after its first periodic checkpoint; its exit status."""
    proc = start(run_dir, extra, popen)
    wait_for_checkpoint(run_dir, proc)
    time.sleep(0.5)
    proc.send_signal(sig)
    proc.wait(timeout=60)
    return proc.returncode


KILL_CASE = ("optim.ema_decay=0.9", "data.residual_pool=3")


@BACKGROUND.job(__file__, "test_interrupted_run_resumes_to_the_same_metrics[9-extra1]")
def killed_run(folder):
    """The kill case of `make test`, started with the session (conftest.Background): (run folder, exit status)."""
    run_dir = folder / "run"
    return run_dir, kill_in_its_own_process(run_dir, signal.SIGKILL, KILL_CASE, BACKGROUND.popen)


def interrupt(run_dir, sig, extra) -> tuple:
    """A run interrupted mid-training with `sig`: (its folder, its exit status). Ctrl-C in this process; a kill needs
    a process of its own (the kill case of `make test` ran beside the session's other tests)."""
    if sig == signal.SIGINT:
        return run_dir, ctrl_c_in_this_process(run_dir, extra)
    if tuple(extra) == KILL_CASE:
        return BACKGROUND.result("killed_run")
    return run_dir, kill_in_its_own_process(run_dir, sig, extra)


# the kill case carries the weight average (optim.ema_decay), which the checkpoint must hold, and residual-based
# resampling (its draws depend on the restored network and generator) in one run; each alone and a plain kill are
# in `make test-slow` (~25 s per case: CI's budget)
@pytest.mark.parametrize("sig, extra", [
    (signal.SIGINT, ()),
    (signal.SIGKILL, KILL_CASE),
    pytest.param(signal.SIGKILL, (), marks=pytest.mark.slow),
    pytest.param(signal.SIGKILL, ("optim.ema_decay=0.9",), marks=pytest.mark.slow),
    pytest.param(signal.SIGKILL, ("data.residual_pool=3",), marks=pytest.mark.slow)])
def test_interrupted_run_resumes_to_the_same_metrics(tmp_path, sig, extra):
    run_dir, status = interrupt(tmp_path / "run", sig, extra)
    assert status != 0
    status = json.loads((run_dir / "metrics.json").read_text())["status"]
    assert status != "ok"  # "failed" after Ctrl-C, still "running" after a kill: never a success
    assert (run_dir / "checkpoints" / "last.ckpt").is_file()
    resumed = run_cli("train.py", [f"hydra.run.dir={run_dir}", *BASE, *extra, "ckpt_path=last"])  # in this process
    assert resumed.returncode == 0, resumed.stderr[-3000:]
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
    callback.on_train_batch_start(None, None, None, 0)  # no Ctrl-C yet: the next step starts normally
    callback._request_stop(signal.SIGINT, None)  # the first one only sets the flag ...
    with pytest.raises(KeyboardInterrupt):
        callback.on_train_batch_start(None, None, None, 0)  # ... acted on before the next step, the last one over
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


# ------------------------------------------------------------------ a run never loses or contradicts another's
def _train_py(run_dir, extra=()):
    """train.py's command line, in this process (its cli(): the checks before Hydra, then Hydra's run)."""
    return run_cli("train.py", [f"hydra.run.dir={run_dir}", *BASE, *extra])


def test_a_corrupt_checkpoint_is_one_line_and_the_run_says_failed(tmp_path):
    run_dir = tmp_path / "run"
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / "checkpoints" / "last.ckpt").write_bytes(b"PK\x03\x04 truncated by a full disk")
    (run_dir / "metrics.json").write_text(json.dumps({"case": "sh1d_coupled", "status": "running"}))  # a killed run
    out = _train_py(run_dir, ["ckpt_path=last"])
    assert out.returncode == 1 and "Traceback" not in out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("error: run failed: cannot resume from") and "unreadable" in last
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["status"] == "failed" and "unreadable" in metrics["reason"]  # was "running" for good


def test_a_second_run_into_a_held_folder_refuses(tmp_path):
    from avalanche_pinn.io import RunLock

    run_dir = tmp_path / "run"
    with RunLock(run_dir):  # a run in progress holds it
        out = _train_py(run_dir)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "in use by another run" in out.stderr.strip().splitlines()[-1]
    assert not (run_dir / "metrics.json").exists() and not (run_dir / "checkpoints").exists()
    assert not (run_dir / ".hydra").exists()  # refused before Hydra records its config there


def test_a_fresh_run_refuses_a_folder_holding_results(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "metrics.json").write_text('{"case": "sh1d_coupled", "status": "ok", "rmse_h_mean": 0.001}\n')
    before = (run_dir / "metrics.json").read_bytes()
    out = _train_py(run_dir)
    assert out.returncode == 2 and "already holds a run's results" in out.stderr.strip().splitlines()[-1]
    assert (run_dir / "metrics.json").read_bytes() == before
    assert not (run_dir / ".hydra").exists()


def test_any_exception_ends_as_failed_with_its_reason(tmp_path, monkeypatch):
    from avalanche_pinn import pipeline

    def broken(*args, **kwargs):
        raise RuntimeError("figure backend exploded")

    monkeypatch.setattr(pipeline, "evaluate_1d", broken)
    cfg = compose([*BASE, "trainer.epochs=20"])
    with pytest.raises(pipeline.RunError, match="figure backend exploded"):
        train(cfg, tmp_path / "run")
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics == {"case": "sh1d_coupled", "status": "failed",
                       "reason": "RuntimeError: figure backend exploded"}
    assert "Traceback" in (tmp_path / "run" / "traceback.txt").read_text()
