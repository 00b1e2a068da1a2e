"""Array kernels shared by the 1D and 2D finite-volume solvers (numpy, float64, any array shape).

Every kernel is written so that a mirror reflection of the input (reverse the sweep axis, negate the normal
velocity) gives the mirrored output to the last bit: the 2D piles stay symmetric in y to round-off.
"""
from __future__ import annotations

import math

import numpy as np


def limited_slope(a: np.ndarray, axis: int, limiter: str) -> np.ndarray:
    """Limited cell slopes (per cell, in units of the cell's value) of `a`; one cell shorter at both ends."""
    d = np.diff(a, axis=axis)
    m = d.shape[axis]
    lo = [slice(None)] * a.ndim
    hi = [slice(None)] * a.ndim
    lo[axis] = slice(0, m - 1)
    hi[axis] = slice(1, m)
    dl = d[tuple(lo)]
    dr = d[tuple(hi)]
    if limiter == "minmod":
        # minmod(a, b) = max(min(a, b), 0) + min(max(a, b), 0): one term is always 0, so this is exact and odd
        s = np.maximum(np.minimum(dl, dr), 0.0)
        s += np.minimum(np.maximum(dl, dr), 0.0)
        return s
    same = dl * dr > 0.0
    if limiter == "vanleer":
        denom = np.where(same, dl + dr, 1.0)
        s = 2.0 * dl * dr / denom
    elif limiter == "mc":
        c = 0.5 * (dl + dr)
        m = np.minimum(np.minimum(2.0 * np.abs(dl), 2.0 * np.abs(dr)), np.abs(c))
        s = np.sign(c) * m
    else:  # pragma: no cover - validated upstream
        raise ValueError(limiter)
    return np.where(same, s, 0.0)


def faces(a: np.ndarray, axis: int, order: int, limiter: str) -> tuple[np.ndarray, np.ndarray]:
    """Left and right states at the interior faces of the cells 1..n-2 along `axis` (n - 3 faces).

    The input includes two ghost layers on each side; returned arrays have n - 3 entries along `axis`: the faces
    between cells (1|2), (2|3), ..., (n-3|n-2), i.e. all faces of the inner cells 2..n-3.
    """
    n = a.shape[axis]
    mid = [slice(None)] * a.ndim
    mid[axis] = slice(1, n - 1)
    c = a[tuple(mid)]
    if order == 2:
        s = 0.5 * limited_slope(a, axis, limiter)
        plus = c + s  # value at each cell's upper face
        minus = c - s  # value at each cell's lower face
    else:
        plus = minus = c
    m = c.shape[axis]
    left = [slice(None)] * a.ndim
    right = [slice(None)] * a.ndim
    left[axis] = slice(0, m - 1)
    right[axis] = slice(1, m)
    return plus[tuple(left)], minus[tuple(right)]


def hll(hL, unL, utL, kL, hR, unR, utR, kR, gz):
    """HLL flux of the depth-averaged system across a face, normal velocity un, tangential ut.

    Flux components: (h un, h un^2 + k gz h^2 / 2, h un ut). Wave speeds (Einfeldt/Davis bounds) with c = sqrt(k gz h),
    clipped to include 0 so the same formula upwinds supersonic faces. Returns (F_h, F_n, F_t) and the speeds.
    """
    ghL = (kL * gz) * hL
    ghR = (kR * gz) * hR
    cL = np.sqrt(ghL)
    cR = np.sqrt(ghR)
    sL = np.minimum(unL - cL, unR - cR)
    np.minimum(sL, 0.0, out=sL)
    sR = np.maximum(unL + cL, unR + cR)
    np.maximum(sR, 0.0, out=sR)
    inv = sR - sL
    np.maximum(inv, 1e-300, out=inv)  # 0 only where both states are dry and at rest (all fluxes are 0 there)
    np.divide(1.0, inv, out=inv)
    qL = hL * unL
    qR = hR * unR
    mtL = hL * utL
    mtR = hR * utR
    ghL *= hL
    ghR *= hR
    fnL = qL * unL
    fnL += 0.5 * ghL
    fnR = qR * unR
    fnR += 0.5 * ghR
    ssr = sL * sR
    Fh = sR * qL
    Fh -= sL * qR
    Fh += ssr * (hR - hL)
    Fh *= inv
    Fn = sR * fnL
    Fn -= sL * fnR
    Fn += ssr * (qR - qL)
    Fn *= inv
    Ft = sR * (mtL * unL)
    Ft -= sL * (mtR * unR)
    Ft += ssr * (mtR - mtL)
    Ft *= inv
    return Fh, Fn, Ft


def sign_dead_zone(a: np.ndarray, tiny: float) -> np.ndarray:
    """sgn(a), with |a| <= tiny counted as 0 (tiny = 0: plain sign, sgn(0) = 0)."""
    s = np.sign(a)
    if tiny > 0.0:
        s = np.where(np.abs(a) <= tiny, 0.0, s)
    return s


def earth_pressure_coefficients(phi: float, delta: float) -> tuple[float, float, float]:
    """Savage-Hutter k_act, k_pass and the sgn(0) value, as TITAN2D evaluates them.

    k = 2 / cos^2(phi) * (1 -/+ sqrt(|1 - cos^2(phi) (1 + tan^2(delta))|)) - 1. The absolute value is TITAN2D's: the
    classical formula needs phi >= delta and here delta (28 deg) > phi (24 deg), which gives 0.760 / 2.033.
    """
    c2 = math.cos(phi) ** 2
    root = math.sqrt(abs(1.0 - c2 * (1.0 + math.tan(delta) ** 2)))
    k_act = 2.0 / c2 * (1.0 - root) - 1.0
    k_pass = 2.0 / c2 * (1.0 + root) - 1.0
    k_zero = 2.0 / c2 - 1.0
    return k_act, k_pass, k_zero
