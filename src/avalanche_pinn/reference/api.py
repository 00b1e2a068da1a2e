"""The reference's public entry: solve (or load from the cache) and write the output files."""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from . import io as rio
from .diagnostics import COLUMNS_1D, COLUMNS_2D
from .settings import ReferenceSettings

# scene attributes that do not change the finite-volume solution
_SCENE_KEYS_IGNORED = ("name", "coupling", "g_model", "observations", "observation_points")


@dataclass
class ReferenceResult:
    """A reference solution on its grid: cell centres x (nx) [, y (ny)], snapshot times t (nt) and fields of shape
    (nt, nx[, ny]) in SI units (2D) or the scene's non-dimensional units (1D); v is None in 1D."""

    x: np.ndarray
    t: np.ndarray
    h: np.ndarray
    u: np.ndarray
    y: Optional[np.ndarray] = None
    v: Optional[np.ndarray] = None
    diagnostics: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    @property
    def dimension(self) -> int:
        return 1 if self.y is None else 2

    @property
    def dx(self) -> float:
        return float(self.x[1] - self.x[0])

    @property
    def dy(self) -> float:
        return float(self.y[1] - self.y[0]) if self.y is not None else 1.0

    def snapshot(self, t: float) -> int:
        """Index of the snapshot nearest to time t."""
        return int(np.argmin(np.abs(self.t - t)))

    def arrays(self) -> dict:
        d = {"x": self.x, "t": self.t, "h": self.h, "u": self.u}
        if self.y is not None:
            d["y"] = self.y
            d["v"] = self.v
        return d


def scene_params(scene) -> dict:
    if hasattr(scene, "params"):
        p = dict(scene.params())
    elif dataclasses.is_dataclass(scene):
        p = dataclasses.asdict(scene)
    else:  # pragma: no cover - duck-typed test scenes
        p = {k: v for k, v in vars(scene).items() if isinstance(v, (int, float, str, list, tuple))}
    for k in _SCENE_KEYS_IGNORED:
        p.pop(k, None)
    p["dimension"] = int(getattr(scene, "dimension", 2))
    return p


def reference_hash(scene, settings: ReferenceSettings) -> str:
    return rio.content_hash(scene_params(scene), settings.hashed())


def compute(scene, settings: ReferenceSettings, log: Optional[Callable[[str], None]] = None) -> ReferenceResult:
    """Solve the scene's equations with the finite-volume reference (no cache)."""
    if getattr(scene, "dimension", 2) == 1:
        from .solver1d import solve_1d

        r = solve_1d(scene, settings, log=log)
        meta = dict(r.stats)
        return ReferenceResult(x=r.x, t=r.t, h=r.h, u=r.u, diagnostics=r.diagnostics, meta=meta)
    from .solver2d import solve_2d

    if hasattr(scene, "validate"):
        scene.validate()
    r = solve_2d(scene, settings, log=log)
    meta = dict(r.stats)
    return ReferenceResult(x=r.grid.x, y=r.grid.y, t=r.t, h=r.h, u=r.u, v=r.v, diagnostics=r.diagnostics, meta=meta)


def _to_npz_dict(res: ReferenceResult) -> dict:
    d = dict(res.arrays())
    for k, v in res.diagnostics.items():
        d[f"diag__{k}"] = np.asarray(v)
    d["meta_json"] = np.array(json.dumps(_jsonable(res.meta)))
    return d


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def _from_npz(path: Path) -> ReferenceResult:
    with np.load(path, allow_pickle=False) as z:
        diag = {k[len("diag__"):]: z[k] for k in z.files if k.startswith("diag__")}
        meta = json.loads(str(z["meta_json"])) if "meta_json" in z.files else {}
        y = z["y"] if "y" in z.files else None
        v = z["v"] if "v" in z.files else None
        return ReferenceResult(x=z["x"], t=z["t"], h=z["h"], u=z["u"], y=y, v=v, diagnostics=diag, meta=meta)


def load_or_compute(scene, ref_cfg: Any = None, log: Optional[Callable[[str], None]] = None) -> ReferenceResult:
    """The reference for `scene` with solver settings `ref_cfg` (a `reference` config node, dict, settings object
    or None for the defaults): loaded from the content-hash cache when present, else computed and cached.
    `result.meta['from_cache']` says which; `reference.cache=false` bypasses the cache (neither read nor written)."""
    s = ref_cfg if isinstance(ref_cfg, ReferenceSettings) else ReferenceSettings.from_config(ref_cfg)
    key = reference_hash(scene, s)
    path = rio.cache_dir(s.cache_dir) / f"{key}.npz"
    if s.cache and path.is_file():
        try:
            res = _from_npz(path)
            res.meta.update(from_cache=True, hash=key, cache_path=str(path))
            return res
        except Exception as e:  # a corrupt cache entry is recomputed, never trusted
            if log:
                log(f"reference: ignoring unreadable cache entry {path} ({e})")
    res = compute(scene, s, log=log)
    res.meta.update(hash=key, settings=s.hashed(), scene=scene_params(scene))
    if s.cache:
        rio.atomic_save_npz(path, **_to_npz_dict(res))
        res.meta["cache_path"] = str(path)
    res.meta["from_cache"] = False
    return res


def clear_cache(ref_cfg: Any = None) -> int:
    """Remove every cached reference; returns how many files were removed."""
    s = ref_cfg if isinstance(ref_cfg, ReferenceSettings) else ReferenceSettings.from_config(ref_cfg)
    d = rio.cache_dir(s.cache_dir)
    n = 0
    for p in d.glob("*.npz"):
        p.unlink()
        n += 1
    return n


def write_outputs(res: ReferenceResult, out_dir, scene=None) -> dict:
    """Write reference.npz, diagnostics.csv (and observations.csv for pile scenes) atomically into out_dir."""
    from .observations import check_points_in_domain, observations_csv_text, sample_observations

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    # build every file's content first, then write each atomically: a failure leaves nothing half-written
    contents = {}
    cols = list(COLUMNS_2D if res.dimension == 2 else COLUMNS_1D)
    cols = [c for c in cols if c in res.diagnostics]
    contents["diagnostics.csv"] = rio.csv_text(res.diagnostics, cols)
    obs_text = None
    if scene is not None and getattr(scene, "kind", None) == "pile2d" and scene.observation_points:
        check_points_in_domain(scene.observation_points, scene)
        obs_text = observations_csv_text(sample_observations(res, scene.observation_points))
    rio.atomic_save_npz(out_dir / "reference.npz", **res.arrays())
    paths["reference.npz"] = out_dir / "reference.npz"
    rio.atomic_write_text(out_dir / "diagnostics.csv", contents["diagnostics.csv"])
    paths["diagnostics.csv"] = out_dir / "diagnostics.csv"
    if obs_text is not None:
        rio.atomic_write_text(out_dir / "observations.csv", obs_text)
        paths["observations.csv"] = out_dir / "observations.csv"
    summary = {k: v for k, v in _jsonable(res.meta).items() if k not in ("settings", "scene")}
    rio.atomic_write_text(out_dir / "reference_summary.json", json.dumps(summary, indent=2) + "\n")
    paths["reference_summary.json"] = out_dir / "reference_summary.json"
    return paths
