"""Error and flow metrics as pure functions of arrays (time along axis 0, space after it)."""
from __future__ import annotations

import numpy as np


def rmse_over_space(predicted: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """RMSE at each time (axis 0) over all remaining axes; with a mask, over the masked points only (NaN where empty)."""
    sq = (np.asarray(predicted, dtype=np.float64) - np.asarray(truth, dtype=np.float64)) ** 2
    axes = tuple(range(1, sq.ndim))
    if mask is None:
        return np.sqrt(sq.mean(axis=axes))
    mask = np.asarray(mask, dtype=bool)
    count = mask.sum(axis=axes)
    total = np.where(mask, sq, 0.0).sum(axis=axes)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, np.sqrt(total / np.maximum(count, 1)), np.nan)


def time_mean(values: np.ndarray) -> float:
    """Mean over the evaluation times, ignoring times where a metric is undefined (NaN)."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    return float(values[finite].mean()) if finite.any() else float("nan")


def wetted_mask(h: np.ndarray, threshold: float) -> np.ndarray:
    return np.asarray(h) > threshold


def iou(mask_a: np.ndarray, mask_b: np.ndarray) -> np.ndarray:
    """Intersection over union of two wetted footprints at each time (1 where both are empty)."""
    a = np.asarray(mask_a, dtype=bool)
    b = np.asarray(mask_b, dtype=bool)
    axes = tuple(range(1, a.ndim))
    inter = (a & b).sum(axis=axes)
    union = (a | b).sum(axis=axes)
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def wetted_area(h: np.ndarray, threshold: float, cell_area: float) -> np.ndarray:
    """Area (length in 1D) where h > threshold, at each time."""
    h = np.asarray(h)
    return (h > threshold).sum(axis=tuple(range(1, h.ndim))) * cell_area


def volume(h: np.ndarray, cell_area: float) -> np.ndarray:
    """Integral of h at each time (rectangle rule on a uniform grid)."""
    h = np.asarray(h, dtype=np.float64)
    return h.sum(axis=tuple(range(1, h.ndim))) * cell_area


def relative_l1(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """sum |predicted - truth| / sum truth at each time (NaN where the truth is empty): the depth field's error, not
    only the footprint's."""
    p = np.asarray(predicted, dtype=np.float64)
    q = np.asarray(truth, dtype=np.float64)
    axes = tuple(range(1, q.ndim))
    total = np.abs(q).sum(axis=axes)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, np.abs(p - q).sum(axis=axes) / total, np.nan)


def speed_where_at_rest(h: np.ndarray, speed: np.ndarray, rest: np.ndarray) -> float:
    """The h-weighted mean of `speed` over the cells (and times) of the mask `rest`: how fast a deposit creeps where
    the truth has stopped. NaN where the mask is empty or holds no depth."""
    h = np.clip(np.asarray(h, dtype=np.float64), 0.0, None)
    rest = np.asarray(rest, dtype=bool)
    mass = h[rest].sum()
    return float((h * np.asarray(speed))[rest].sum() / mass) if mass > 0 else float("nan")
