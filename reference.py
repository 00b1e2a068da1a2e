"""Finite-volume reference for one case: `python reference.py case=c4 reference.dx=0.0025`.

Validates the case and the solver settings, runs the solver (or loads the result from the content-hash cache) and
writes reference.npz, diagnostics.csv (and, for the pile cases, observations.csv: synthetic P1-P10 deposit depths
sampled from this reference) into the Hydra run directory. Bad input: one line on stderr, exit status 2, nothing
written.
"""
from __future__ import annotations

import sys
from pathlib import Path

try:
    import avalanche_pinn  # noqa: F401
except ImportError:  # running from a clone without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

import hydra
from omegaconf import DictConfig


def _scene(case_cfg):
    kind = case_cfg.get("kind")
    if kind in ("pile2d", "strip2d"):
        from avalanche_pinn.scenes.scene2d import build_scene2d

        return build_scene2d(case_cfg)
    from avalanche_pinn.scenes import build_scene

    return build_scene(case_cfg)


def run(cfg: DictConfig, out_dir: Path) -> dict:
    from avalanche_pinn.reference import ReferenceSettings, load_observations, load_or_compute, write_outputs

    settings = ReferenceSettings.from_config(cfg.reference)
    scene = _scene(cfg.case)
    if getattr(scene, "dimension", 2) == 2:
        from avalanche_pinn.reference.solver2d import Grid2D

        Grid2D.for_scene(scene, settings.dx)  # validates the grid before any work
    user_obs = cfg.case.get("observations")
    if user_obs:
        load_observations(user_obs, scene)  # validated up front: a bad file fails before the solve
    res = load_or_compute(scene, settings, log=lambda m: print(m, file=sys.stderr, flush=True))
    paths = write_outputs(res, out_dir, scene)
    m = res.meta
    src = "cache" if m.get("from_cache") else f"computed in {m.get('wall_time_s', float('nan')):.2f} s"
    print(f"reference {cfg.case.name}: {src} ({m.get('hash')}); wrote {', '.join(p.name for p in paths.values())} "
          f"in {out_dir}")
    if "wetted_area" in res.diagnostics:
        d = res.diagnostics
        print(f"  final: wetted area (h > H0/50) {d['wetted_area'][-1]:.4f} m^2, volume {d['volume'][-1]:.6g} m^3, "
              f"outflow {d['outflow'][-1]:.3g} m^3, relative volume error {m.get('volume_error_rel', 0.0):.1e}")
    return paths


@hydra.main(config_path="conf", config_name="reference", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        run(cfg, out_dir)
    except (ValueError, KeyError, TypeError) as e:
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"error: {msg}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
