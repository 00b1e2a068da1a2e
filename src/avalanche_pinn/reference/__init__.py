"""Finite-volume reference solver for the Savage-Hutter equations (the role TITAN2D plays in the paper).

    from avalanche_pinn.reference import load_or_compute
    ref = load_or_compute(scene, cfg.reference)   # cached by a content hash of scene + solver settings
    ref.x, ref.y, ref.t, ref.h, ref.u, ref.v        # (nt, nx, ny) fields at cell centres, SI units

numpy only; never imports the PINN side.
"""
from .api import ReferenceResult, clear_cache, compute, load_or_compute, reference_hash, write_outputs
from .observations import load_observations, sample_observations
from .settings import ReferenceSettings

__all__ = [
    "ReferenceResult",
    "ReferenceSettings",
    "clear_cache",
    "compute",
    "load_observations",
    "load_or_compute",
    "reference_hash",
    "sample_observations",
    "write_outputs",
]
