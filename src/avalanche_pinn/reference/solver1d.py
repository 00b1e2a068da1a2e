"""Finite volumes for the non-dimensional 1D Savage-Hutter equations (the similarity scene).

    h_t + (h u)_x = 0,   (h u)_t + (h u^2 + eps cos(zeta) h^2 / 2)_x = h (sin(zeta) - s tan(delta) cos(zeta))

s = +1 ("downslope": the similarity solution's assumption; the source is then a constant acceleration) or
s = sgn(u) ("local"), where the friction is applied after the explicit update and clamped at zero momentum, so a
mass whose driving force is below the friction limit stops exactly. Same scheme as the 2D solver: MUSCL + HLL +
SSP-RK2, draining-time positivity, open boundaries with the outflow accumulated, and the same blow-up detection
(solver2d.SolverBlowUp: a non-finite state or a CFL violation, naming the time, the step and the cell).
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .numerics import faces, hll
from .settings import ReferenceSettings


@dataclass
class Run1D:
    x: np.ndarray
    t: np.ndarray
    h: np.ndarray
    u: np.ndarray
    diagnostics: dict
    stats: dict = field(default_factory=dict)


def _fill(a):
    a[0] = a[1] = a[2]
    a[-1] = a[-2] = a[-3]


def rate_field_1d(h, hu, kp, dx, h_dry):
    """Per cell (|u| + c)/dx, c = sqrt(eps cos(zeta) h): dt times it is the cell's Courant number."""
    wet = h > h_dry
    u = np.where(wet, hu / np.where(wet, h, 1.0), 0.0)
    return (np.abs(u) + np.sqrt(kp * h)) / dx


def _stage(h, hu, dt, dx, kp, sin_z, fric, downslope, order, limiter, h_dry):
    wet = h > h_dry
    u = np.where(wet, hu / np.where(wet, h, 1.0), 0.0)
    hL, hR = faces(h, 0, order, limiter)
    uL, uR = faces(u, 0, order, limiter)
    zero = np.zeros_like(hL)
    # kp g_z == eps cos(zeta): pass k = eps cos(zeta), g_z = 1
    Fh, Fu, _ = hll(hL, uL, zero, kp, hR, uR, zero, kp, 1.0)
    rest = hu == 0.0
    if not downslope:
        Fh = np.where(rest[1:-2] & rest[2:-1], 0.0, Fh)
    hc = h[2:-2]
    out = (np.maximum(Fh[1:], 0.0) + np.maximum(-Fh[:-1], 0.0)) / dx
    need = dt * out
    over = need > hc
    if over.any():
        theta = np.ones(hc.size + 2)
        theta[1:-1] = np.where(over, hc / np.where(over, need, 1.0), 1.0)
        f = np.where(Fh > 0.0, theta[:-1], theta[1:])
        Fh = Fh * f
        Fu = Fu * f
    r = dt / dx
    h_new = np.maximum(hc - r * (Fh[1:] - Fh[:-1]), 0.0)
    hu_new = hu[2:-2] - r * (Fu[1:] - Fu[:-1])
    held = None
    if downslope:
        hu_new += dt * (sin_z - fric) * hc
    else:
        hu_new += dt * sin_z * hc
        lim = dt * fric * h_new
        mag = np.abs(hu_new)
        moving = mag > lim
        hu_new = np.where(moving, hu_new - np.sign(hu_new) * lim, 0.0)
        # Coulomb yield test for a resting cell between resting neighbours (see solver2d): held if the
        # non-conservative driving force sin(zeta) - eps cos(zeta) h_x is below the friction limit
        calm = (rest[2:-2] & rest[1:-3]) & rest[3:-1]
        drive = sin_z - kp * (h[3:-1] - h[1:-3]) / (2 * dx)
        held_rest = calm & (np.abs(drive) <= fric)
        held = ~moving | held_rest
        hu_new = np.where(held_rest, 0.0, hu_new)
    hu_new = np.where(h_new <= h_dry, 0.0, hu_new)
    return h_new, hu_new, Fh[-1] - Fh[0], held


def solve_1d(scene, s: ReferenceSettings, h0=None, t_out=None, log=None) -> Run1D:
    """Solve the 1D scene (attributes zeta, delta, eps, x_min, x_max, t_max, friction_direction, initial_depth)."""
    from .diagnostics import diagnostics_row_1d
    from .solver2d import BLOWUP_COURANT, COURANT_LIMIT, SolverBlowUp, first_non_finite, snapshot_times

    nx = max(5, int(round((scene.x_max - scene.x_min) / s.dx_1d)))
    dx = (scene.x_max - scene.x_min) / nx
    x = scene.x_min + (np.arange(nx) + 0.5) * dx
    kp = scene.eps * math.cos(scene.zeta)
    sin_z = math.sin(scene.zeta)
    fric = math.tan(scene.delta) * math.cos(scene.zeta)
    downslope = str(getattr(scene, "friction_direction", "downslope")) == "downslope"
    G = 2
    H = np.zeros(nx + 2 * G)
    HU = np.zeros_like(H)
    if h0 is None:
        # cell averages of h(x, 0) from sub-samples
        n_sub = s.supersample
        off = (np.arange(n_sub) + 0.5) / n_sub - 0.5
        H[G:-G] = np.mean([np.asarray(scene.initial_depth(x + o * dx), dtype=float) for o in off], axis=0)
    else:
        H[G:-G] = h0
    v0 = H.sum() * dx
    t_snap = snapshot_times(scene, s) if t_out is None else np.asarray(t_out, dtype=float)
    out_h = np.zeros((len(t_snap), nx))
    out_u = np.zeros_like(out_h)
    diag_times = np.arange(0.0, scene.t_max + 1e-12, s.diag_dt)
    rows = []
    t, outflow, steps, k_snap, k_diag = 0.0, 0.0, 0, 0, 0
    wet_thr = getattr(scene, "H0", 1.0) / 50.0
    t0 = _time.perf_counter()
    last = t0
    t_prev, dt_prev = 0.0, None
    courant_max = courant_post_max = 0.0  # Courant numbers of the steps on the states they start from / produce

    def blowup_non_finite(h, hu, rfield=None):
        arrays = {"h": h, "hu": hu}
        if rfield is not None:
            arrays["rate"] = rfield
        name, (i,), value = first_non_finite(arrays)
        raise SolverBlowUp("non-finite", t, steps, (i,), (x[i],), name, value, t_start=t_prev,
                           detail=f"h = {h[i]:.4g}, hu = {hu[i]:.4g}", units=("", ""))

    def blowup_cfl(rfield, dt_used, t_start, why, step, before=False):
        i = int(np.argmax(rfield))
        r = float(rfield[i])
        raise SolverBlowUp("cfl", t_start if before else t, step, (i,), (x[i],), "rate", r, courant=r * dt_used,
                           t_start=t_start, units=("", ""),
                           detail=f"{why}: dt = {dt_used:.4g}, (|u|+c)/dx = {r:.4g} there (h = {H[G + i]:.4g})")

    if not np.isfinite(H).all():  # a non-finite h0
        blowup_non_finite(H[G:-G], HU[G:-G])
    while True:
        while k_snap < len(t_snap) and t_snap[k_snap] <= t + 1e-12:
            hi = H[G:-G]
            wet = hi > s.h_dry
            out_h[k_snap] = hi
            out_u[k_snap] = np.where(wet, HU[G:-G] / np.where(wet, hi, 1.0), 0.0)
            k_snap += 1
        while k_diag < len(diag_times) and diag_times[k_diag] <= t + 1e-12:
            rows.append(diagnostics_row_1d(t, H[G:-G], HU[G:-G], x, dx, wet_thr, outflow, s.h_dry))
            k_diag += 1
        if k_snap >= len(t_snap) and k_diag >= len(diag_times):
            break
        if steps >= s.max_steps:
            raise RuntimeError(f"reference solver exceeded max_steps={s.max_steps} at t={t:.4g}")
        _fill(H)
        _fill(HU)
        rfield = rate_field_1d(H[G:-G], HU[G:-G], kp, dx, s.h_dry)  # the ghosts copy the edge cells
        rate = float(rfield.max())
        if not math.isfinite(rate):
            blowup_non_finite(H[G:-G], HU[G:-G], rfield)
        if dt_prev is not None:
            c_post = rate * dt_prev
            courant_post_max = max(courant_post_max, c_post)
            if c_post > BLOWUP_COURANT:
                blowup_cfl(rfield, dt_prev, t_prev, "the speeds grew within the step (blow-up)", steps)
        t_next = min(t_snap[k_snap] if k_snap < len(t_snap) else np.inf,
                     diag_times[k_diag] if k_diag < len(diag_times) else np.inf, scene.t_max)
        dt = s.cfl / rate if rate > 0 else t_next - t
        if t + dt >= t_next - 1e-12 * max(1.0, t_next):
            dt = t_next - t
        if rate * dt > COURANT_LIMIT * (1.0 + 1e-12):  # a forced time step (cfl > 1: settings not validated)
            blowup_cfl(rfield, dt, t, f"the time step exceeds the CFL limit {COURANT_LIMIT:g} "
                       f"(reference.cfl={s.cfl:g})", steps + 1, before=True)
        courant_max = max(courant_max, rate * dt)
        h1, hu1, b1, _ = _stage(H, HU, dt, dx, kp, sin_z, fric, downslope, s.order, s.limiter, s.h_dry)
        W, WU = H.copy(), HU.copy()
        W[G:-G], WU[G:-G] = h1, hu1
        _fill(W)
        _fill(WU)
        h2, hu2, b2, held = _stage(W, WU, dt, dx, kp, sin_z, fric, downslope, s.order, s.limiter, s.h_dry)
        hn = 0.5 * (H[G:-G] + h2)
        hun = 0.5 * (HU[G:-G] + hu2)
        stop = hn <= s.h_dry
        if held is not None:
            stop |= held
        H[G:-G] = hn
        HU[G:-G] = np.where(stop, 0.0, hun)
        outflow += 0.5 * dt * (b1 + b2)
        t_prev, dt_prev = t, dt
        t = t_next if dt == t_next - t else t + dt
        steps += 1
        if not (np.isfinite(hn).all() and np.isfinite(HU[G:-G]).all()):
            blowup_non_finite(H[G:-G], HU[G:-G])
        if log is not None and s.progress and _time.perf_counter() - last > 2.0:
            last = _time.perf_counter()
            log(f"reference: t = {t:.4f} / {scene.t_max}, step {steps}")
    if dt_prev is not None:  # the last step, on the state it produced
        rfield = rate_field_1d(H[G:-G], HU[G:-G], kp, dx, s.h_dry)
        c_post = float(rfield.max()) * dt_prev
        courant_post_max = max(courant_post_max, c_post)
        if not c_post <= BLOWUP_COURANT:
            blowup_cfl(rfield, dt_prev, t_prev, "the speeds grew within the step (blow-up)", steps)
    v1 = H[G:-G].sum() * dx
    diag = {k: np.array([r[k] for r in rows]) for k in rows[0]} if rows else {}
    stats = {
        "steps": steps,
        "wall_time_s": _time.perf_counter() - t0,
        "volume_initial": float(v0),
        "volume_final": float(v1),
        "outflow": float(outflow),
        "volume_error_rel": float((v1 + outflow - v0) / v0) if v0 > 0 else 0.0,
        "courant_max": float(courant_max),
        "courant_post_max": float(courant_post_max),
        "t_reached": float(t),
        "nx": nx,
        "dx": dx,
    }
    return Run1D(x, t_snap, out_h, out_u, diag, stats)
