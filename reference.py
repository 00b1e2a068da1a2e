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
    from avalanche_pinn.reference.observations import check_points_in_domain
    from avalanche_pinn.validation import check_config_values

    check_config_values(cfg, reference_only=True)  # strings, NaN / inf, memory estimate: one line naming the key
    settings = ReferenceSettings.from_config(cfg.reference)
    scene = _scene(cfg.case)
    if getattr(scene, "dimension", 2) == 2:
        from avalanche_pinn.reference.solver2d import Grid2D, snapshot_times

        # validates the grid (and its memory) before any work
        Grid2D.for_scene(scene, settings.dx, n_snapshots=len(snapshot_times(scene, settings)))
        if getattr(scene, "kind", None) == "pile2d" and scene.observation_points:
            check_points_in_domain(scene.observation_points, scene)
    user_obs = cfg.case.get("observations")
    if user_obs:
        load_observations(user_obs, scene)  # validated up front: a bad file fails before the solve
    from avalanche_pinn.io import RunLock

    with RunLock(out_dir):
        res = load_or_compute(scene, settings, log=lambda m: print(m, file=sys.stderr, flush=True))
        paths = write_outputs(res, out_dir, scene)
    m = res.meta
    src = "cache" if m.get("from_cache") else f"computed in {m.get('wall_time_s', float('nan')):.2f} s"
    print(f"reference folder: {out_dir}")
    print(f"  reference {cfg.case.name}: {src} ({m.get('hash')}); wrote {', '.join(p.name for p in paths.values())}")
    if "wetted_area" in res.diagnostics:
        d = res.diagnostics
        print(f"  final: wetted area (h > H0/50) {d['wetted_area'][-1]:.4f} m^2{_paper_area(cfg.case.name)}, volume "
              f"{d['volume'][-1]:.6g} m^3, outflow {d['outflow'][-1]:.3g} m^3, relative volume error "
              f"{m.get('volume_error_rel', 0.0):.1e}")
    return paths


# the paper's TITAN2D final wetted areas (Table 3), beside this reference's
PAPER_REFERENCE_AREA_M2 = {"c1": 0.0965, "c2": 0.1061, "c3": 0.1538, "c4": 0.1579}


def _paper_area(case: str) -> str:
    area = PAPER_REFERENCE_AREA_M2.get(str(case))
    return f" (the paper's TITAN2D: {area:.4f} m^2)" if area else ""


# absolute: the same search path when Hydra finds main() in a script or in the imported module (cli() in-process)
@hydra.main(config_path=str(Path(__file__).resolve().parent / "conf"), config_name="reference", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        run(cfg, out_dir)
    except (ValueError, KeyError, TypeError, OSError) as e:  # ConfigError is a ValueError
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        from avalanche_pinn.io import RunFolderError

        if HydraConfig.get().mode != RunMode.MULTIRUN and not isinstance(e, RunFolderError):
            _remove_empty_run_dir(out_dir)
        print(f"error: {msg}", file=sys.stderr)
        sys.exit(2)


def _remove_empty_run_dir(run_dir: Path) -> None:
    """A refused config leaves no folder: remove one holding only what Hydra wrote (.hydra/, the log, the lock)."""
    import shutil

    if not run_dir.is_dir():
        return
    names = {p.name for p in run_dir.iterdir()}
    if names <= {".hydra", "reference.log", ".run.lock"}:
        shutil.rmtree(run_dir, ignore_errors=True)


def cli(argv: list[str] | None = None) -> None:
    """The command line, `python reference.py ARGS`: cli(ARGS) (argv None: sys.argv[1:]). A run folder that cannot be
    written is refused before Hydra (whose own failure to create it is a traceback); then Hydra runs main(). Bad input
    ends in SystemExit(2) after one line on stderr, as the script does (the tests call this in-process)."""
    from avalanche_pinn.io import check_output_argv, run_hydra_cli

    run_hydra_cli(main, __file__, argv, lambda args: check_output_argv(args, "outputs"))


if __name__ == "__main__":
    cli()
