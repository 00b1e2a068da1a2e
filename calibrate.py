"""Back-analysis of the friction angles: `python calibrate.py case=c4 data.observations=deposit.csv
calibrate.params=[delta_deg,phi_deg]`; the twin study: `python calibrate.py -m experiment=calibration_twins`.

Validates the case, the solver settings, the parameters and bounds and the observation files, then runs the fv
engine (a design of reference solves in a process pool, GP emulators, an emcee posterior, then a second stage of
solves around it and a local emulator) or, with calibrate.engine=pinn, trains the PINN with the angles as parameters
(an ensemble of seeds), and writes calibration.json, posterior_samples.csv, design.csv (fv) and figures/ into the
Hydra run directory. Bad input: one line on stderr, exit
status 2, before any solve, nothing written.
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


def run(cfg: DictConfig, out_dir: Path) -> dict:
    if cfg.calibrate.get("twins"):
        from avalanche_pinn.calibration.twins import run_twins

        return run_twins(cfg, out_dir)
    from avalanche_pinn.calibration.run import calibrate, final_lines

    report = calibrate(cfg, out_dir)
    print("\n".join(final_lines(report, out_dir)), flush=True)
    return report


def run_checked(cfg: DictConfig, out_dir: Path) -> int:
    """run(), with bad input (ValueError, KeyError, TypeError) as one line on stderr and exit status 2."""
    try:
        run(cfg, out_dir)
    except (ValueError, KeyError, TypeError) as e:
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"error: {msg}", file=sys.stderr)
        return 2
    return 0


@hydra.main(config_path="conf", config_name="calibrate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    code = run_checked(cfg, Path(HydraConfig.get().runtime.output_dir))
    if code:
        sys.exit(code)


if __name__ == "__main__":
    main()
