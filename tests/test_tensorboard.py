"""Serve a finished run with TensorBoard on loopback and read back what a user will open."""
import json
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url: str):
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.loads(response.read())


def test_tensorboard_serves_loss_terms_validation_errors_and_profile_images(tiny_1d_run):
    tmp_path, _ = tiny_1d_run("sh1d_coupled")  # a finished run (tensorboard only reads it)
    port = free_port()
    exe = Path(sys.executable).with_name("tensorboard")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "tensorboard.main"]
    proc = subprocess.Popen([*cmd, "--logdir", str(tmp_path), "--host", "127.0.0.1", "--port", str(port),
                             "--reload_interval", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 90
        scalars = {}
        while time.time() < deadline:
            try:
                scalars = get(f"{base}/data/plugin/scalars/tags")
                if scalars and any("val/rmse_h" in tags for tags in scalars.values()):
                    break
            except OSError:
                pass
            time.sleep(1)
        tags = set().union(*[set(v) for v in scalars.values()]) if scalars else set()
        for tag in ("train/loss", "train/loss_pde", "train/loss_ic", "train/loss_bc", "val/rmse_h", "val/rmse_u_wet"):
            assert tag in tags, f"{tag} not served; got {sorted(tags)}"
        images = get(f"{base}/data/plugin/images/tags")
        image_tags = set().union(*[set(v) for v in images.values()])
        assert {"profiles/h", "profiles/u"} <= image_tags
        run = next(r for r, v in scalars.items() if "train/loss" in v)
        series = get(f"{base}/data/plugin/scalars/scalars?run={urllib.parse.quote(run)}&tag=train/loss")
        assert len(series) >= 3 and series[-1][2] < series[0][2]
    finally:
        proc.terminate()
        proc.wait(timeout=10)
