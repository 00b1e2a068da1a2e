"""Solver settings of the finite-volume reference (the `reference.*` config group), validated."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Optional

LIMITERS = ("minmod", "mc", "vanleer")
EARTH_PRESSURE = ("unity", "active_passive")
STOPPING = ("clamp", "none")
RIEMANN = ("hll",)

# Settings that change only how a result is obtained/shown, not the result: left out of the content hash.
NOT_HASHED = ("cache", "cache_dir", "progress", "wet_box", "threads")


def _number(key: str, value: Any) -> float:
    """A finite float, or ValueError naming reference.<key> (float('abc') would not say which key)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:  # numpy scalars; strings (Hydra keeps `abc` a string), booleans and the rest are refused
            converted = float(value) if not isinstance(value, (str, bytes, bool)) else float("nan")
        except (TypeError, ValueError):
            converted = float("nan")
        if not math.isfinite(converted):
            raise ValueError(f"reference.{key} must be a finite number, got {value!r}")
        value = converted
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"reference.{key} must be a finite number, got {value}")
    return value


def machine_memory_bytes() -> int:
    """The memory this process may use: the physical memory, or the cgroup's limit when lower (a container)."""
    import os

    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = open(path).read().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, int(text))
    return int(total)


def check_size(what: str, n_bytes: float, hint: str) -> None:
    """ValueError (one line, with the estimate) when `n_bytes` exceeds the machine's memory: refused before
    allocating, not a MemoryError (or the OOM killer) minutes in."""
    limit = machine_memory_bytes()
    if n_bytes > limit:
        raise ValueError(f"{what} needs about {n_bytes / 2**30:.3g} GiB, more than this machine's "
                         f"{limit / 2**30:.3g} GiB of memory ({hint})")


def grid_bytes(n_cells: int, n_snapshots: int, n_fields: int) -> float:
    """Memory (bytes, float64) of a reference solve: n_fields stored snapshots of every cell plus ~30 working
    arrays of the padded grid (states, fluxes, slopes, sources: solver2d allocates ~25)."""
    return 8.0 * n_cells * (n_fields * n_snapshots + 30)


@dataclass(frozen=True)
class ReferenceSettings:
    dx: float = 0.005  # 2D cell size (m)
    dx_1d: float = 0.01  # 1D cell size (non-dimensional)
    cfl: float = 0.45
    order: int = 2
    limiter: str = "minmod"
    riemann: str = "hll"
    earth_pressure: str = "unity"  # unity (k_ap = 1) | active_passive (Savage-Hutter k_act/pass)
    stopping: str = "clamp"  # clamp: friction after the explicit update, clamped at zero momentum | none
    sign_dead_zone: float = 0.0  # |du/dy| (1/s) below which sgn() counts as 0 in the internal-friction terms
    h_dry: float = 1.0e-6  # depth (m; 1D non-dim) below which a cell's velocity is 0
    wet_box: bool = True  # compute only on the bounding box of wet cells + stencil margin
    n_snapshots: int = 20  # uniform snapshot times on [0, t_max] (plus the scene's profile/contour times)
    snapshot_times: Optional[tuple] = None  # extra snapshot times
    diag_dt: float = 0.01  # spacing of the diagnostics rows (scene time units)
    supersample: int = 8  # sub-samples per cell side for the cell-averaged initial condition
    max_steps: int = 2_000_000
    threads: int = 1  # 2: the x and y flux sweeps run in two threads (helps only on idle cores)
    cache: bool = True
    cache_dir: Optional[str] = None  # None: $AVALANCHE_PINN_CACHE or <working directory's project>/.cache/reference
    progress: bool = True

    @classmethod
    def from_config(cls, cfg: Any = None, **overrides: Any) -> "ReferenceSettings":
        """From a `reference` config node (dict-like) or None (defaults); unknown keys are ignored."""
        values: dict = {}
        if cfg is not None:
            try:
                from omegaconf import DictConfig, OmegaConf

                if isinstance(cfg, DictConfig):
                    cfg = OmegaConf.to_container(cfg, resolve=True)
            except ImportError:  # pragma: no cover
                pass
            names = {f.name for f in fields(cls)}
            values = {k: v for k, v in dict(cfg).items() if k in names}
        values.update(overrides)
        if values.get("snapshot_times") is not None:
            values["snapshot_times"] = tuple(float(t) for t in values["snapshot_times"])
        for key in ("dx", "dx_1d", "cfl", "sign_dead_zone", "h_dry", "diag_dt"):
            if key in values and values[key] is not None:
                values[key] = _number(key, values[key])
        for key in ("order", "n_snapshots", "supersample", "max_steps", "threads"):
            if key in values and values[key] is not None:
                value = _number(key, values[key])
                if not value.is_integer():
                    raise ValueError(f"reference.{key} must be an integer, got {values[key]!r}")
                values[key] = int(value)
        s = cls(**values)
        s.validate()
        return s

    def validate(self) -> None:
        if not (math.isfinite(self.cfl) and 0.0 < self.cfl <= 1.0):
            raise ValueError(f"reference.cfl must be in (0, 1], got {self.cfl}")
        if not (math.isfinite(self.dx) and self.dx > 0):
            raise ValueError(f"reference.dx must be > 0, got {self.dx}")
        if not (math.isfinite(self.dx_1d) and self.dx_1d > 0):
            raise ValueError(f"reference.dx_1d must be > 0, got {self.dx_1d}")
        if self.order not in (1, 2):
            raise ValueError(f"reference.order must be 1 or 2, got {self.order}")
        if self.limiter not in LIMITERS:
            raise ValueError(f"reference.limiter={self.limiter!r}; expected one of {', '.join(LIMITERS)}")
        if self.riemann not in RIEMANN:
            raise ValueError(f"reference.riemann={self.riemann!r}; expected one of {', '.join(RIEMANN)}")
        if self.earth_pressure not in EARTH_PRESSURE:
            raise ValueError(
                f"reference.earth_pressure={self.earth_pressure!r}; expected one of {', '.join(EARTH_PRESSURE)}"
            )
        if self.stopping not in STOPPING:
            raise ValueError(f"reference.stopping={self.stopping!r}; expected one of {', '.join(STOPPING)}")
        if not (self.h_dry > 0):
            raise ValueError(f"reference.h_dry must be > 0, got {self.h_dry}")
        if self.sign_dead_zone < 0:
            raise ValueError(f"reference.sign_dead_zone must be >= 0, got {self.sign_dead_zone}")
        if self.n_snapshots < 2:
            raise ValueError(f"reference.n_snapshots must be >= 2, got {self.n_snapshots}")
        if not (self.diag_dt > 0):
            raise ValueError(f"reference.diag_dt must be > 0, got {self.diag_dt}")
        if self.threads < 1:
            raise ValueError(f"reference.threads must be >= 1, got {self.threads}")
        if self.supersample < 1:
            raise ValueError(f"reference.supersample must be >= 1, got {self.supersample}")

    def hashed(self) -> dict:
        d = asdict(self)
        for k in NOT_HASHED:
            d.pop(k, None)
        if d["snapshot_times"] is not None:
            d["snapshot_times"] = list(d["snapshot_times"])
        return d
