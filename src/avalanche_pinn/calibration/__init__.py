"""Back-analysis of the friction angles (delta, phi) from an observed deposit, with uncertainty.

Engine `fv`: the finite-volume reference inside the search. A space-filling design over the bounds is solved in a
process pool (each run through the content-hash cache), a Gaussian-process emulator on the principal components of
each observed quantity replaces the solver, and emcee samples the posterior with the emulator's own (leave-one-out
calibrated) error in the likelihood. See docs/calibration.md.
"""
from .spec import PARAMS, CalibrationSpec, spec_from_config

__all__ = ["PARAMS", "CalibrationSpec", "spec_from_config"]
