"""Second-order Godunov finite volumes for the dimensional 2D Savage-Hutter equations (paper section 2.3).

    h_t + (h u)_x + (h v)_y = 0
    (h u)_t + (h u^2 + k g_z h^2/2)_x + (h u v)_y = g_x h - (u/|U|) h g_z tan(delta) - h k sgn(u_y) sin(phi) (g_z h)_y
    (h v)_t + (h u v)_x + (h v^2 + k g_z h^2/2)_y =      - (v/|U|) h g_z tan(delta) - h k sgn(v_x) sin(phi) (g_z h)_x

k = 1 (the paper's k_ap = 1, default) or the Savage-Hutter active/passive coefficient from the sign of div U.

Scheme, per SSP-RK2 stage (U1 = E(U^n), U^{n+1} = (U^n + E(U1)) / 2):
  * MUSCL: limited linear reconstruction of h, u, v (h's face values stay within its neighbours', so >= 0);
  * HLL fluxes; a face whose two cells are both exactly at rest carries no mass (HLL's h-diffusion would
    otherwise make a deposit held by friction creep); its pressure flux still acts, so a pile released at rest
    starts moving one stage later;
  * positivity: each face's flux is scaled by its donor cell's draining factor min(1, h / (dt * outflow)), so
    h >= 0 in every cell after every stage whatever the CFL number, and mass stays conservative;
  * explicit gravity and internal friction; then basal Coulomb friction applied to the updated momentum and
    clamped at zero (stopping='clamp'), so friction never reverses the motion and deposits stop exactly;
    stopping='none' applies it explicitly with the stage's old velocity direction (TITAN2D's default);
  * cells with h <= h_dry carry no momentum.
Only the bounding box of wet cells plus a 2-cell margin (+2 ghost layers) is computed. Boundaries are open
(zero-gradient ghosts); the mass crossing them is accumulated as `outflow`.

Blow-up detection (both solvers): a step whose Courant number dt * max((|u|+c)/dx + (|v|+c)/dy) exceeds
COURANT_LIMIT on the state it starts from (a forced time step, e.g. settings built without validation), a state
that turns non-finite, or one whose wave speeds grew so fast within a step that the step just taken ran at a Courant
number above BLOWUP_COURANT on the state it produced, raises SolverBlowUp naming the time, the step and the cell.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .numerics import earth_pressure_coefficients, faces, hll, sign_dead_zone
from .settings import ReferenceSettings


COURANT_LIMIT = 1.0  # dt * max rate on the state a step starts from: the scheme's limit (settings: cfl in (0, 1])
# dt * max rate on the state a step produced, above which the step counts as a blow-up. Healthy runs exceed cfl
# there: accelerating flows by a few per cent (the speed grows by g_x dt per step), and the first steps of a pile
# released at rest by up to ~4x at cfl = 1 (thin cell-averaged rim cells get a front-velocity overshoot of ~3 sqrt(g_z
# H0); <= 0.9 at cfl <= 0.5), see docs/stress.md. A genuine blow-up grows geometrically and passes any such bound
# within a few steps; the largest value a run reached is stats['courant_post_max'].
BLOWUP_COURANT = 10.0
# A step whose own state passes BLOWUP_COURANT is redone from the same start with dt / 4, up to this many times,
# before the run is stopped as a blow-up. Found by the property tests: a thin pile on a gentle slope (H0 = 16 mm) whose
# upslope rim starts moving in its second step puts ~16 m/s into a 1e-6 m cell at a dt that was within the CFL limit
# of the state it started from (at rest); a quarter of that dt is stable. A step that passes is never redone, so runs
# that never needed it are unchanged to the bit (stats['retried_steps'] counts the redone steps).
STEP_RETRIES = 3


class SolverBlowUp(FloatingPointError):
    """The reference solver's state turned non-finite, or a step ran past its CFL limit.

    Attributes: reason ('non-finite' | 'cfl'), t (simulated time at which it was detected), step (the step that
    produced it, 1-based; 0 before the first step), t_start (that step's start time), cell ((i,) in 1D, (i, j) in
    2D), position ((x,) or (x, y) of the cell centre), quantity ('h', 'hu', 'hv' or 'rate'), value, courant
    (the Courant number; None for a non-finite state).
    """

    def __init__(self, reason, t, step, cell, position, quantity, value, courant=None, t_start=None,
                 detail="", units=("s", "m")):
        self.reason = reason
        self.t = float(t)
        self.step = int(step)
        self.t_start = None if t_start is None else float(t_start)
        self.cell = tuple(int(c) for c in cell)
        self.position = tuple(float(p) for p in position)
        self.quantity = quantity
        self.value = float(value)
        self.courant = None if courant is None else float(courant)
        ts, xs = units
        cell_txt = (f"cell i = {self.cell[0]}" if len(self.cell) == 1 else
                    f"cell (i, j) = ({', '.join(str(c) for c in self.cell)})")
        pos_txt = (f"x = {self.position[0]:.6g}" if len(self.position) == 1 else
                   f"(x, y) = ({', '.join(f'{p:.6g}' for p in self.position)})")
        if xs:
            pos_txt += f" {xs}"
        when = f"t={self.t:.6g}{(' ' + ts) if ts else ''} (step {self.step}"
        if self.t_start is not None and self.step > 0:
            when += f", started at t={self.t_start:.6g}"
        when += ")"
        if reason == "non-finite":
            what = "non-finite depth" if quantity == "h" else f"non-finite {quantity}"
            head = f"reference solver blow-up: {what} ({self.value}) at {when}"
        else:
            head = (f"reference solver CFL violation: Courant number {self.courant:.4g} at {when}")
        msg = f"{head}, {cell_txt} at {pos_txt}"
        if detail:
            msg += f"; {detail}"
        super().__init__(msg)


def first_non_finite(arrays: dict):
    """(name, index tuple, value) of the first non-finite entry among the named arrays (same shape), else None."""
    for name, a in arrays.items():
        bad = ~np.isfinite(a)
        if bad.any():
            idx = tuple(int(k) for k in np.argwhere(bad)[0])
            return name, idx, float(a[idx])
    return None


@dataclass
class Grid2D:
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    nx: int
    ny: int

    @property
    def dx(self) -> float:
        return (self.x_max - self.x_min) / self.nx

    @property
    def dy(self) -> float:
        return (self.y_max - self.y_min) / self.ny

    @property
    def x(self) -> np.ndarray:
        return self.x_min + (np.arange(self.nx) + 0.5) * self.dx

    @property
    def y(self) -> np.ndarray:
        # symmetric construction: y_j = -y_{ny-1-j} exactly for a domain symmetric about 0
        j = np.arange(self.ny)
        c = 0.5 * (self.y_min + self.y_max)
        half = 0.5 * (self.y_max - self.y_min)
        return c + half * ((2.0 * j + 1.0 - self.ny) / self.ny)

    @classmethod
    def for_scene(cls, scene, dx: float, n_snapshots: int = 1) -> "Grid2D":
        """The grid of cell size dx over the scene's domain; ValueError before any allocation when it is too coarse
        or when its arrays (h, u, v at n_snapshots times plus the working arrays) exceed the machine's memory."""
        from .settings import check_size, grid_bytes

        nx = max(1, int(round((scene.x_max - scene.x_min) / dx)))
        ny = max(1, int(round((scene.y_max - scene.y_min) / dx)))
        if nx < 5 or ny < 5:
            raise ValueError(f"reference.dx={dx} gives a {nx} x {ny} grid over the domain (case.x_min/x_max, "
                             "case.y_min/y_max); need at least 5 cells per direction")
        check_size(f"reference.dx={dx} over the domain (case.x_min/x_max, case.y_min/y_max): the {nx} x {ny} grid "
                   f"with {n_snapshots} snapshots", grid_bytes((nx + 4) * (ny + 4), n_snapshots, 3),
                   "a larger reference.dx, fewer snapshots or a smaller domain")
        return cls(scene.x_min, scene.x_max, scene.y_min, scene.y_max, nx, ny)


def cell_average_initial_depth(scene, grid: Grid2D, n_sub: int) -> np.ndarray:
    """Cell averages of the scene's h(x, y, 0) from n_sub x n_sub mid-point sub-samples (symmetric in y)."""
    off = (np.arange(n_sub) + 0.5) / n_sub - 0.5  # symmetric offsets
    h = np.zeros((grid.nx, grid.ny))
    x = grid.x
    y = grid.y
    for ox in off:
        xs = (x + ox * grid.dx)[:, None]
        for oy in off:
            ys = (y + oy * grid.dy)[None, :]
            h += scene.initial_depth(xs, ys)
    return h / (n_sub * n_sub)


@dataclass
class Physics2D:
    gx: float
    gz: float
    mu: float  # tan(delta)
    sin_phi: float
    earth_pressure: str
    k_act: float
    k_pass: float
    k_zero: float
    stopping: str
    dead_zone: float
    h_dry: float

    @classmethod
    def from_scene(cls, scene, s: ReferenceSettings) -> "Physics2D":
        ka, kp, k0 = earth_pressure_coefficients(scene.phi, scene.delta)
        if s.earth_pressure == "active_passive" and not ka > 0:
            # c = sqrt(k_act g_z h) would be NaN at the first expanding cell: refuse before any step
            raise ValueError(
                f"reference.earth_pressure=active_passive gives k_act={ka:.3g} <= 0 for phi={math.degrees(scene.phi):g} deg, "
                f"delta={math.degrees(scene.delta):g} deg (TITAN2D's formula breaks once delta exceeds phi by ~13-27 deg); "
                "use reference.earth_pressure=unity")
        return cls(scene.g_x, scene.g_z, math.tan(scene.delta), math.sin(scene.phi), s.earth_pressure,
                   ka, kp, k0, s.stopping, s.sign_dead_zone, s.h_dry)


def _velocities(h, hu, hv, h_dry):
    wet = h > h_dry
    u = np.zeros_like(h)
    v = np.zeros_like(h)
    np.divide(hu, h, out=u, where=wet)
    np.divide(hv, h, out=v, where=wet)
    return u, v


def _fill_ghosts(a: np.ndarray, at_lo_x: bool, at_hi_x: bool, at_lo_y: bool, at_hi_y: bool) -> None:
    """Zero-gradient (open) ghost layers where the working box touches the domain boundary."""
    if at_lo_x:
        a[0] = a[2]
        a[1] = a[2]
    if at_hi_x:
        a[-1] = a[-3]
        a[-2] = a[-3]
    if at_lo_y:
        a[:, 0] = a[:, 2]
        a[:, 1] = a[:, 2]
    if at_hi_y:
        a[:, -1] = a[:, -3]
        a[:, -2] = a[:, -3]


def explicit_stage(h, hu, hv, dt, dx, dy, ph: Physics2D, order: int, limiter: str, pool=None):
    """One forward-Euler stage on a padded box (2 ghost layers). Returns interior (h, hu, hv) and the net
    mass flux out of the box (m^2/s * m summed over its boundary faces, i.e. m^3/s)."""
    u, v = _velocities(h, hu, hv, ph.h_dry)
    rest = (hu == 0.0) & (hv == 0.0)

    # earth-pressure coefficient per cell (needs velocity gradients: computed on cells 1..n-2)
    if ph.earth_pressure == "unity":
        k = None
    else:
        div = np.zeros_like(h)
        div[1:-1, 1:-1] = (u[2:, 1:-1] - u[:-2, 1:-1]) / (2 * dx) + (v[1:-1, 2:] - v[1:-1, :-2]) / (2 * dy)
        sg = np.sign(div)
        k = np.where(sg > 0, ph.k_act, np.where(sg < 0, ph.k_pass, ph.k_zero))
        k = np.where(h > 0, k, 1.0)

    clamp = ph.stopping == "clamp"

    def sweep_x():
        hx, ux, vx = h[:, 2:-2], u[:, 2:-2], v[:, 2:-2]
        hL, hR = faces(hx, 0, order, limiter)
        uL, uR = faces(ux, 0, order, limiter)
        vL, vR = faces(vx, 0, order, limiter)
        if k is None:
            kL = kR = 1.0
        else:
            kx = k[:, 2:-2]
            kL, kR = kx[1:-2], kx[2:-1]
        Fh, Fu, Fv = hll(hL, uL, vL, kL, hR, uR, vR, kR, ph.gz)
        if clamp:
            rx = rest[:, 2:-2]
            Fh[rx[1:-2] & rx[2:-1]] = 0.0
        return Fh, Fu, Fv

    def sweep_y():
        hy, uy, vy = h[2:-2, :], u[2:-2, :], v[2:-2, :]
        hS, hN = faces(hy, 1, order, limiter)
        vS, vN = faces(vy, 1, order, limiter)
        uS, uN = faces(uy, 1, order, limiter)
        if k is None:
            kS = kN = 1.0
        else:
            ky = k[2:-2, :]
            kS, kN = ky[:, 1:-2], ky[:, 2:-1]
        Gh, Gv, Gu = hll(hS, vS, uS, kS, hN, vN, uN, kN, ph.gz)
        if clamp:
            ry = rest[2:-2, :]
            Gh[ry[:, 1:-2] & ry[:, 2:-1]] = 0.0
        return Gh, Gu, Gv

    if pool is not None:
        fut = pool.submit(sweep_y)
        Fh, Fu, Fv = sweep_x()
        Gh, Gu, Gv = fut.result()
    else:
        Fh, Fu, Fv = sweep_x()
        Gh, Gu, Gv = sweep_y()

    hc = h[2:-2, 2:-2]
    # ---- positivity: draining-time scaling of each face flux by its donor cell's factor ----
    out = (np.maximum(Fh[1:], 0.0) + np.maximum(-Fh[:-1], 0.0)) / dx + (
        np.maximum(Gh[:, 1:], 0.0) + np.maximum(-Gh[:, :-1], 0.0)
    ) / dy
    need = dt * out
    over = need > hc
    if over.any():
        theta = np.where(over, hc / np.where(over, need, 1.0), 1.0)
        tpad = np.ones((theta.shape[0] + 2, theta.shape[1]))
        tpad[1:-1] = theta
        fx = np.where(Fh > 0.0, tpad[:-1], tpad[1:])
        tpad = np.ones((theta.shape[0], theta.shape[1] + 2))
        tpad[:, 1:-1] = theta
        fy = np.where(Gh > 0.0, tpad[:, :-1], tpad[:, 1:])
        Fh, Fu, Fv = Fh * fx, Fu * fx, Fv * fx
        Gh, Gu, Gv = Gh * fy, Gu * fy, Gv * fy

    dtx = dt / dx
    dty = dt / dy
    h_new = hc - (dtx * (Fh[1:] - Fh[:-1]) + dty * (Gh[:, 1:] - Gh[:, :-1]))
    h_new = np.maximum(h_new, 0.0)  # removes round-off negatives (|.| ~ 1e-20) only
    hu_new = hu[2:-2, 2:-2] - (dtx * (Fu[1:] - Fu[:-1]) + dty * (Gu[:, 1:] - Gu[:, :-1]))
    hv_new = hv[2:-2, 2:-2] - (dtx * (Fv[1:] - Fv[:-1]) + dty * (Gv[:, 1:] - Gv[:, :-1]))

    # ---- explicit sources: gravity, internal friction ----
    uc, vc = u[2:-2, 2:-2], v[2:-2, 2:-2]
    dhdy = (h[2:-2, 3:-1] - h[2:-2, 1:-3]) / (2 * dy)
    dhdx = (h[3:-1, 2:-2] - h[1:-3, 2:-2]) / (2 * dx)
    dudy = (u[2:-2, 3:-1] - u[2:-2, 1:-3]) / (2 * dy)
    dvdx = (v[3:-1, 2:-2] - v[1:-3, 2:-2]) / (2 * dx)
    kc = 1.0 if k is None else k[2:-2, 2:-2]
    hk = hc if k is None else hc * kc
    c_int = ph.sin_phi * ph.gz
    int_x = (hk * sign_dead_zone(dudy, ph.dead_zone)) * (c_int * dhdy)
    int_y = (hk * sign_dead_zone(dvdx, ph.dead_zone)) * (c_int * dhdx)
    hu_new += dt * (ph.gx * hc - int_x)
    hv_new -= dt * int_y

    # ---- basal Coulomb friction ----
    if ph.stopping == "clamp":
        mag = np.sqrt(hu_new * hu_new + hv_new * hv_new)
        lim = dt * ph.gz * ph.mu * h_new
        moving = mag > lim
        fac = np.where(moving, 1.0 - lim / np.where(moving, mag, 1.0), 0.0)
        hu_new *= fac
        hv_new *= fac
        held = ~moving
    else:
        held = None
        speed = np.sqrt(uc * uc + vc * vc)
        movingc = speed > 0.0
        inv = np.where(movingc, 1.0 / np.where(movingc, speed, 1.0), 0.0)
        fr = dt * ph.gz * ph.mu * hc * inv
        hu_new -= fr * uc
        hv_new -= fr * vc

    if ph.stopping == "clamp":
        # Coulomb yield test for a cell at rest whose four neighbours are at rest too (no momentum flows in): on
        # the non-conservative driving force h (g_x - k g_z h_x, -k g_z h_y), a cell below the friction limit
        # g_z tan(delta) h stays at rest. (The conservative flux difference is not a usable force at a thin cell
        # beside a thick one: it scales with the neighbour's h^2, not the cell's own h, and would set a held
        # deposit's rim creeping.)
        drive_x = ph.gx - kc * ph.gz * dhdx
        drive_y = kc * ph.gz * dhdy
        calm = (rest[2:-2, 2:-2] & rest[1:-3, 2:-2] & rest[3:-1, 2:-2]) & (rest[2:-2, 1:-3] & rest[2:-2, 3:-1])
        held_rest = calm & (drive_x * drive_x + drive_y * drive_y <= (ph.gz * ph.mu) ** 2)
        held = held | held_rest
    else:
        held_rest = None
    dry = h_new <= ph.h_dry
    if held_rest is not None:
        dry = dry | held_rest
    hu_new = np.where(dry, 0.0, hu_new)
    hv_new = np.where(dry, 0.0, hv_new)
    boundary_flux = (Fh[-1].sum() - Fh[0].sum()) * dy + (Gh[:, -1].sum() - Gh[:, 0].sum()) * dx
    return h_new, hu_new, hv_new, boundary_flux, held


def rate_field(h, hu, hv, dx, dy, ph: Physics2D) -> np.ndarray:
    """Per cell (|u| + c)/dx + (|v| + c)/dy (1/s), c = sqrt(k_max g_z h): dt times it is the cell's Courant number."""
    u, v = _velocities(h, hu, hv, ph.h_dry)
    kmax = 1.0 if ph.earth_pressure == "unity" else max(ph.k_pass, ph.k_act, ph.k_zero)
    c = np.sqrt(kmax * ph.gz * h)
    return (np.abs(u) + c) / dx + (np.abs(v) + c) / dy


def max_rate(h, hu, hv, dx, dy, ph: Physics2D) -> float:
    """max over cells of (|u| + c)/dx + (|v| + c)/dy (1/s), c = sqrt(k_max g_z h)."""
    r = rate_field(h, hu, hv, dx, dy, ph)
    return float(r.max()) if r.size else 0.0


@dataclass
class Run2D:
    grid: Grid2D
    t: np.ndarray
    h: np.ndarray
    u: np.ndarray
    v: np.ndarray
    diagnostics: dict
    stats: dict = field(default_factory=dict)


def wet_bbox(h: np.ndarray, margin: int):
    """(i0, i1, j0, j1): the wet cells' bounding box (h > 0) grown by `margin`, clipped; None if all dry."""
    rows = np.flatnonzero(h.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(h.any(axis=0))
    nx, ny = h.shape
    return (max(rows[0] - margin, 0), min(rows[-1] + 1 + margin, nx), max(cols[0] - margin, 0),
            min(cols[-1] + 1 + margin, ny))


def active_bbox(H, HU, HV, G: int, margin: int, ph: Physics2D, dx: float, dy: float):
    """Bounding box (interior indices, grown by `margin`) of the cells that move or may start moving: moving cells
    and resting wet cells whose Coulomb yield test fails. Everything else is at rest, held by friction, and stays
    exactly as it is (its faces carry no mass); None when no cell is active. Used with stopping='clamp'."""
    Hi = H[G:-G, G:-G]
    wb = wet_bbox(Hi, 0)
    if wb is None:
        return None
    nx, ny = Hi.shape
    i0, i1, j0, j1 = wb
    sl = (slice(i0 + G - 1, i1 + G + 1), slice(j0 + G - 1, j1 + G + 1))
    h = H[sl].copy()
    if i0 == 0:
        h[0] = h[1]
    if i1 == nx:
        h[-1] = h[-2]
    if j0 == 0:
        h[:, 0] = h[:, 1]
    if j1 == ny:
        h[:, -1] = h[:, -2]
    hc = h[1:-1, 1:-1]
    moving = (HU[sl][1:-1, 1:-1] != 0.0) | (HV[sl][1:-1, 1:-1] != 0.0)
    k = 1.0 if ph.earth_pressure == "unity" else ph.k_zero
    dhdx = (h[2:, 1:-1] - h[:-2, 1:-1]) / (2 * dx)
    dhdy = (h[1:-1, 2:] - h[1:-1, :-2]) / (2 * dy)
    drive_x = ph.gx - k * ph.gz * dhdx
    drive_y = k * ph.gz * dhdy
    unheld = (hc > ph.h_dry) & (drive_x * drive_x + drive_y * drive_y > (ph.gz * ph.mu) ** 2)
    active = moving | unheld
    rows = np.flatnonzero(active.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(active.any(axis=0))
    return (max(i0 + rows[0] - margin, 0), min(i0 + rows[-1] + 1 + margin, nx),
            max(j0 + cols[0] - margin, 0), min(j0 + cols[-1] + 1 + margin, ny))


def snapshot_times(scene, s: ReferenceSettings) -> np.ndarray:
    ts = list(np.linspace(0.0, scene.t_max, s.n_snapshots))
    ts += list(getattr(scene, "profile_times", ()) or ())
    ts += list(getattr(scene, "contour_times", ()) or ())
    ts += list(s.snapshot_times or ())
    ts = np.array(sorted(float(t) for t in ts if 0.0 <= t <= scene.t_max + 1e-12))
    ts = np.minimum(ts, scene.t_max)
    keep = np.concatenate([[True], np.diff(ts) > 1e-9])
    return ts[keep]


class Stepper2D:
    """The state of a 2D run (h, hu, hv with two ghost layers) and one SSP-RK2 step of it on the active box.

    `step(t_next)` advances by the CFL time step, never past t_next, and returns False instead when nothing moves
    and nothing can start moving (the state is then final). A state that turns non-finite, or a step that runs past
    its CFL limit, raises SolverBlowUp naming the time, the step and the cell (module docstring)."""

    G = 2  # ghost layers
    MARGIN = 2  # cells around the active region that are computed too

    def __init__(self, grid: Grid2D, ph: Physics2D, s: ReferenceSettings, h0: np.ndarray, hu0=None, hv0=None) -> None:
        self.grid, self.ph, self.s = grid, ph, s
        G = self.G
        self.H = np.zeros((grid.nx + 2 * G, grid.ny + 2 * G))
        self.HU = np.zeros_like(self.H)
        self.HV = np.zeros_like(self.H)
        self.H[G:-G, G:-G] = h0
        if hu0 is not None:
            self.HU[G:-G, G:-G] = hu0
        if hv0 is not None:
            self.HV[G:-G, G:-G] = hv0
        self.t = 0.0
        self.outflow = 0.0
        self.steps = 0
        self.cells_updated = 0
        self.stationary = False  # nothing moves any more: every later state equals this one
        self.courant_max = 0.0  # largest Courant number of a step on the state it started from (cfl; less if cut)
        self.courant_post_max = 0.0  # ... on the state it produced
        self.retried_steps = 0  # steps redone with a smaller dt (STEP_RETRIES)
        self.t_prev, self.dt_prev, self.prev_box = 0.0, None, None
        self.pool = None
        h, hu, hv = self.interior()
        if not (np.isfinite(h).all() and np.isfinite(hu).all() and np.isfinite(hv).all()):  # a non-finite start
            self._blowup_non_finite(0, 0, h, hu, hv)
        if s.threads > 1:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(max_workers=1)  # the y sweep runs beside the x sweep (numpy releases the GIL)

    def interior(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Views of h, hu, hv without the ghost layers."""
        G = self.G
        return self.H[G:-G, G:-G], self.HU[G:-G, G:-G], self.HV[G:-G, G:-G]

    @property
    def volume(self) -> float:
        return float(self.H.sum()) * self.grid.dx * self.grid.dy

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()
            self.pool = None

    def _blowup_non_finite(self, i_off, j_off, h, hu, hv, rfield=None):
        if self.pool is not None:
            self.pool.shutdown(wait=False)
        arrays = {"h": h, "hu": hu, "hv": hv}
        if rfield is not None:
            arrays["rate"] = rfield  # finite h, hu, hv but a non-finite wave speed: h < 0 (sqrt)
        name, (ii, jj), value = first_non_finite(arrays)
        i, j = i_off + ii, j_off + jj
        raise SolverBlowUp("non-finite", self.t, self.steps, (i, j), (self.grid.x[i], self.grid.y[j]), name, value,
                           t_start=self.t_prev,
                           detail=f"h = {h[ii, jj]:.4g} m, hu = {hu[ii, jj]:.4g} m^2/s, hv = {hv[ii, jj]:.4g} m^2/s")

    def _blowup_cfl(self, rfield, i_off, j_off, dt_used, t_start, why, step, before=False):
        if self.pool is not None:
            self.pool.shutdown(wait=False)
        ii, jj = np.unravel_index(int(np.argmax(rfield)), rfield.shape)
        i, j = i_off + int(ii), j_off + int(jj)
        r = float(rfield[ii, jj])
        detail = (f"{why}: dt = {dt_used:.4g} s, (|u|+c)/dx + (|v|+c)/dy = {r:.4g} 1/s there "
                  f"(h = {self.H[self.G + i, self.G + j]:.4g} m)")
        raise SolverBlowUp("cfl", t_start if before else self.t, step, (i, j), (self.grid.x[i], self.grid.y[j]),
                           "rate", r, courant=r * dt_used, t_start=t_start, detail=detail)

    def step(self, t_next: float) -> bool:
        """One step towards t_next (the next output time); False if the state is stationary (no step taken)."""
        s, ph, G = self.s, self.ph, self.G
        H, HU, HV = self.H, self.HU, self.HV
        dx, dy = self.grid.dx, self.grid.dy
        nx, ny = self.grid.nx, self.grid.ny
        t = self.t
        Hi, HUi, HVi = self.interior()
        abox = active_bbox(H, HU, HV, G, self.MARGIN, ph, dx, dy) if s.stopping == "clamp" else wet_bbox(Hi, self.MARGIN)
        if abox is None:  # nothing moves and nothing can start moving (or everything has left the domain)
            self.stationary = True
            return False
        box = abox if s.wet_box else (0, nx, 0, ny)
        i0, i1, j0, j1 = box
        sl = (slice(i0, i1 + 2 * G), slice(j0, j1 + 2 * G))
        inner = (slice(i0 + G, i1 + G), slice(j0 + G, j1 + G))
        edges = (i0 == 0, i1 == nx, j0 == 0, j1 == ny)

        h0b = H[sl].copy()
        hu0b = HU[sl].copy()
        hv0b = HV[sl].copy()
        for a in (h0b, hu0b, hv0b):
            _fill_ghosts(a, *edges)
        # the time step comes from the active box in both modes, so wet_box=false gives bit-identical results
        a0, a1, b0, b1 = abox
        rs = (slice(a0, a1), slice(b0, b1))
        rfield = rate_field(Hi[rs], HUi[rs], HVi[rs], dx, dy, ph)
        rate = float(rfield.max()) if rfield.size else 0.0
        if not math.isfinite(rate):  # a non-finite state (e.g. a non-finite h0): name its first bad cell
            self._blowup_non_finite(a0, b0, Hi[rs], HUi[rs], HVi[rs], rfield)
        if self.dt_prev is not None:
            # the step just taken, on the state it produced, over the cells whose rate set its dt (the others were
            # at rest, held, and unchanged): speeds that grew faster than any physical acceleration
            prev = self.prev_box
            c0, c1, d0, d1 = max(a0, prev[0]), min(a1, prev[1]), max(b0, prev[2]), min(b1, prev[3])
            if c0 < c1 and d0 < d1:
                sub = rfield[c0 - a0:c1 - a0, d0 - b0:d1 - b0]
                c_post = float(sub.max()) * self.dt_prev
                self.courant_post_max = max(self.courant_post_max, c_post)
                if c_post > BLOWUP_COURANT:
                    self._blowup_cfl(sub, c0, d0, self.dt_prev, self.t_prev,
                                     "the speeds grew within the step (blow-up)", self.steps)
        dt = s.cfl / rate if rate > 0 else t_next - t
        if t + dt >= t_next - 1e-12 * max(1.0, t_next):
            dt = t_next - t
        if rate * dt > COURANT_LIMIT * (1.0 + 1e-12):  # a forced time step (cfl > 1: settings not validated)
            self._blowup_cfl(rfield, a0, b0, dt, t, f"the time step exceeds the CFL limit {COURANT_LIMIT:g} "
                             f"(reference.cfl={s.cfl:g})", self.steps + 1, before=True)
        self.courant_max = max(self.courant_max, rate * dt)

        # the active box's cells within the step's box (the cells the post-step check looks at)
        check = (slice(a0 - i0, a1 - i0), slice(b0 - j0, b1 - j0))
        for attempt in range(STEP_RETRIES + 1):
            h1, hu1, hv1, b1, _ = explicit_stage(h0b, hu0b, hv0b, dt, dx, dy, ph, s.order, s.limiter, self.pool)
            w_h = h0b.copy()
            w_hu = hu0b.copy()
            w_hv = hv0b.copy()
            w_h[G:-G, G:-G] = h1
            w_hu[G:-G, G:-G] = hu1
            w_hv[G:-G, G:-G] = hv1
            for a in (w_h, w_hu, w_hv):
                _fill_ghosts(a, *edges)
            h2, hu2, hv2, b2, held2 = explicit_stage(w_h, w_hu, w_hv, dt, dx, dy, ph, s.order, s.limiter, self.pool)
            hn = 0.5 * (h0b[G:-G, G:-G] + h2)
            hun = 0.5 * (hu0b[G:-G, G:-G] + hu2)
            hvn = 0.5 * (hv0b[G:-G, G:-G] + hv2)
            dry = hn <= ph.h_dry
            if held2 is not None:
                # friction held the cell at the end of the step: it stays at rest (the RK average alone would only
                # halve its momentum each step, a numerical creep that never stops)
                dry |= held2
            hun = np.where(dry, 0.0, hun)
            hvn = np.where(dry, 0.0, hvn)
            if attempt == STEP_RETRIES:
                break  # the check at the next step (or in finish()) reports it
            post = rate_field(hn[check], hun[check], hvn[check], dx, dy, ph)
            post_rate = float(post.max()) if post.size else 0.0
            # a non-finite state is not redone: it is reported below with its cell
            if not (math.isfinite(post_rate) and post_rate * dt > BLOWUP_COURANT):
                break
            dt *= 0.25
            self.retried_steps += 1
        # a step from rest that changed nothing: then no later step changes anything either (at rest the mass
        # fluxes between resting cells are zero and the Coulomb hold compares two impulses that both scale with dt).
        # It happens when the yield test of active_bbox (centred slopes) calls a rim cell unheld that the scheme's
        # own friction test holds; without this the run would step to t_max and report the deposit as moving.
        # Both RK stages must leave it unchanged: a rim cell that moved in stage 1 and was held again in stage 2 moves
        # mass by O(dt^2), which a short step (clipped to a snapshot time) could round away.
        unchanged = not hu0b.any() and not hv0b.any() and not hu1.any() and not hv1.any() \
            and np.array_equal(h1, h0b[G:-G, G:-G]) and np.array_equal(hn, h0b[G:-G, G:-G]) \
            and not hun.any() and not hvn.any()
        H[inner] = hn
        HU[inner] = hun
        HV[inner] = hvn
        self.outflow += 0.5 * dt * (b1 + b2)
        self.t_prev, self.dt_prev, self.prev_box = t, dt, abox
        self.t = t + dt if dt != t_next - t else t_next
        self.steps += 1
        self.cells_updated += (i1 - i0) * (j1 - j0)
        if unchanged:
            self.stationary = True
        if not (np.isfinite(hn).all() and np.isfinite(hun).all() and np.isfinite(hvn).all()):
            self._blowup_non_finite(i0, j0, hn, hun, hvn)
        return True

    def finish(self) -> None:
        """The last step's check on the state it produced; releases the thread pool."""
        self.close()
        if self.dt_prev is None:
            return
        c0, c1, d0, d1 = self.prev_box
        h, hu, hv = self.interior()
        rfield = rate_field(h[c0:c1, d0:d1], hu[c0:c1, d0:d1], hv[c0:c1, d0:d1], self.grid.dx, self.grid.dy, self.ph)
        c_post = float(rfield.max()) * self.dt_prev
        self.courant_post_max = max(self.courant_post_max, c_post)
        if not c_post <= BLOWUP_COURANT:
            self._blowup_cfl(rfield, c0, d0, self.dt_prev, self.t_prev, "the speeds grew within the step (blow-up)",
                             self.steps)


def solve_2d(scene, s: ReferenceSettings, h0: np.ndarray | None = None, hu0=None, hv0=None,
             log=None, diag_fn=None) -> Run2D:
    """Run the 2D solver from the scene's initial condition (or from h0/hu0/hv0 on the same grid) to t_max,
    recording the snapshots and the diagnostics rows on the way (the driver around Stepper2D)."""
    from .diagnostics import diagnostics_row

    grid = Grid2D.for_scene(scene, s.dx, n_snapshots=len(snapshot_times(scene, s)))
    ph = Physics2D.from_scene(scene, s)
    dx, dy = grid.dx, grid.dy
    start = cell_average_initial_depth(scene, grid, s.supersample) if h0 is None else h0
    stepper = Stepper2D(grid, ph, s, start, hu0, hv0)
    v0 = stepper.volume

    t_snap = snapshot_times(scene, s)
    n_t = len(t_snap)
    out_h = np.zeros((n_t, grid.nx, grid.ny))
    out_u = np.zeros_like(out_h)
    out_v = np.zeros_like(out_h)
    diag_times = np.arange(0.0, scene.t_max + 1e-12, s.diag_dt)
    if diag_times[-1] < scene.t_max - 1e-12:
        diag_times = np.append(diag_times, scene.t_max)
    rows = []
    k_snap = 0
    k_diag = 0
    t_wall0 = _time.perf_counter()
    last_print = t_wall0
    t = 0.0  # the time of the state the outputs record (a stationary state's is advanced without stepping)
    while True:
        # record everything due at the current time
        h, hu, hv = stepper.interior()
        while k_snap < n_t and t_snap[k_snap] <= t + 1e-12:
            out_h[k_snap] = h
            out_u[k_snap], out_v[k_snap] = _velocities(h, hu, hv, ph.h_dry)
            k_snap += 1
        while k_diag < len(diag_times) and diag_times[k_diag] <= t + 1e-12:
            rows.append(diagnostics_row(t, h, hu, hv, grid.x, grid.y, dx, dy, scene.wet_threshold, stepper.outflow,
                                        ph.h_dry))
            k_diag += 1
        if k_snap >= n_t and k_diag >= len(diag_times):
            break
        if stepper.stationary:
            # the state no longer changes: fill what is left
            t = min(t_snap[k_snap] if k_snap < n_t else np.inf, diag_times[k_diag] if k_diag < len(diag_times) else np.inf)
            continue
        if stepper.steps >= s.max_steps:
            stepper.close()
            raise RuntimeError(f"reference solver exceeded max_steps={s.max_steps} at t={t:.4g} s")
        t_next = min(t_snap[k_snap] if k_snap < n_t else scene.t_max,
                     diag_times[k_diag] if k_diag < len(diag_times) else scene.t_max)
        if stepper.step(t_next):
            t = stepper.t
        if log is not None and s.progress:
            now = _time.perf_counter()
            if now - last_print > 2.0:
                log(f"reference: t = {t:.4f} / {scene.t_max} s, step {stepper.steps}")
                last_print = now

    stepper.finish()
    wall = _time.perf_counter() - t_wall0
    v_end = stepper.volume
    diag = {k: np.array([r[k] for r in rows]) for k in rows[0]} if rows else {}
    stats = {
        "steps": stepper.steps,
        "wall_time_s": wall,
        "cells_updated": int(stepper.cells_updated),
        "volume_initial_m3": v0,
        "volume_final_m3": v_end,
        "outflow_m3": stepper.outflow,
        "volume_error_rel": (v_end + stepper.outflow - v0) / v0 if v0 > 0 else 0.0,
        "stationary_at_end": bool(stepper.stationary),
        "courant_max": float(stepper.courant_max),
        "courant_post_max": float(stepper.courant_post_max),
        "retried_steps": stepper.retried_steps,
        "t_reached": float(t),
        "nx": grid.nx,
        "ny": grid.ny,
        "dx": dx,
        "dy": dy,
    }
    return Run2D(grid, t_snap, out_h, out_u, out_v, diag, stats)
