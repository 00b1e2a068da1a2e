"""Scenes: everything that defines a physical problem, nothing about how it is solved. Built from `case.*`."""
from __future__ import annotations

from typing import Any

from .sh1d import SimilarityScene1D

KINDS = ("sh1d", "pile2d", "strip2d")


def build_scene(case_cfg: Any):
    """The Scene object for a `case` config node (dict-like)."""
    kind = case_cfg.get("kind")
    if kind == "sh1d":
        return SimilarityScene1D.from_config(case_cfg)
    if kind in ("pile2d", "strip2d"):
        from .scene2d import build_scene2d

        return build_scene2d(case_cfg)
    raise ValueError(f"case.kind={kind!r} is not a known scene kind; expected one of {', '.join(KINDS)}")
