"""The Lagrangian PINN: a network for the flow map x = Phi(X, t) of a 2D scene (model.frame=lagrangian).

    Phi(X, t) = X + L b(t) N(X, Y, T(t)[, rim(X)]),     b(t) = 1 - exp(-(t / t_s)^2)

so Phi(X, 0) = X and Phi_t(X, 0) = 0 (the pile released at rest) exactly; L = max(H0, R0) makes N O(1); T is the
logarithmic time warp of the Eulerian network (model.time_warp). With model.release_time = t_r > 0 the release's
pressure acceleration is built in too: Phi += t^2 exp(-t / t_r) / 2 (-g_z grad h0) (see _release). Labels X cover the initial mass only (a pile's
disc r <= R0 + 3 w with the rim smoothed over w, a strip's ridge), so every training point carries material.
physics/lagrangian2d.py has the residuals.

Eulerian fields for the metrics (fields_on_grid): a fine lattice of labels, each carrying the volume h0(X) dA, is
mapped to Phi(X, t) and deposited on the grid by cloud-in-cell weights (and h U likewise): the volume on the grid is
the initial volume exactly, less any that left the domain.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from ..physics.lagrangian2d import flow_map_residuals, residual_moments
from ..scenes.geometry import LabelRegion
from .jet import PAIRS_3D, Jet, function_of, mlp_jet, variable

CENTRE_NUDGE = 1e-5  # x R0: how far off the pile's centre h0's third derivatives are taken (_derivatives_of_h0)


class FlowMapNetwork(nn.Module):
    def __init__(self, scene, width: int, depth: int, time_scale: float, time_warp: float, edge_width: float,
                 rim_feature: bool = True, output_init: str = "zero", jacobian_floor: float = 0.05,
                 release_time: float = 0.0) -> None:
        super().__init__()
        if scene.dimension != 2:
            raise ValueError("model.frame=lagrangian is for 2D scenes")
        self.scene = scene
        self.outputs = ["x", "y"]  # the position of the column
        self.time_scale = float(time_scale)
        self.time_warp = float(time_warp)
        self.edge_width = float(edge_width) if scene.kind == "pile2d" else 0.0
        self.rim_feature = bool(rim_feature) and scene.kind == "pile2d" and self.edge_width > 0
        self.jacobian_floor = float(jacobian_floor)
        # > 0: the initial pressure acceleration built into the map (see _release)
        self.release_time = float(release_time)
        self._h0_cache = None
        self._data_lattice = None  # (spacing, labels, volumes) of depth_at
        self.length = max(scene.H0, scene.R0)
        self.labels = LabelRegion(scene, self.edge_width)
        sizes = [3 + int(self.rim_feature)] + [int(width)] * int(depth) + [2]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        for layer in self.layers:
            nn.init.xavier_uniform_(layer.weight)
            nn.init.zeros_(layer.bias)
        if output_init == "zero":  # start at rest (Phi = X) whatever the seed
            nn.init.zeros_(self.layers[-1].weight)

    def initial_depth(self, X: torch.Tensor, Y: torch.Tensor):
        """h0 at the labels and its gradient (no parameters involved)."""
        h0, (h0_X, h0_Y), _ = _derivatives_of_h0(self.scene, X, Y, self.edge_width, order=1)
        return h0, h0_X, h0_Y

    # -- the map and its derivatives ------------------------------------------------------------------------
    def _jet(self, coords: torch.Tensor, directions: tuple[int, ...], pairs: tuple) -> Jet:
        """The jet of Phi at coords (N, 3) = (X, Y, t), differentiated along the inputs `directions` (indices into
        (X, Y, t)); pairs index into `directions`."""
        n_dir = len(directions)
        where = {axis: k for k, axis in enumerate(directions)}
        X, Y, t = coords[:, 0], coords[:, 1], coords[:, 2]
        lo, hi = self.labels.lower, self.labels.upper
        half_y = (hi[1] - lo[1]) / 2
        across = variable(Y, where.get(1, -1), n_dir, pairs).shift(-(lo[1] + hi[1]) / 2).scale(1 / half_y)  # [-1, 1]
        inputs = [variable(X, where.get(0, -1), n_dir, pairs).shift(-(lo[0] + hi[0]) / 2).scale(2 / (hi[0] - lo[0])),
                  across]
        t_max = self.scene.t_max
        if self.time_warp > 0:  # T = t_max log(1 + t / t_c) / log(1 + t_max / t_c)
            norm = t_max / math.log1p(t_max / self.time_warp)
            rate = norm / (self.time_warp + t)
            warped = function_of(norm * torch.log1p(t / self.time_warp), rate, -rate / (self.time_warp + t),
                                 where.get(2, -1), n_dir, pairs)
        else:
            warped = variable(t, where.get(2, -1), n_dir, pairs)
        inputs.append(warped.shift(-t_max / 2).scale(2 / t_max))
        if self.rim_feature:  # tanh((R0^2 - r^2) / (2 R0 w)) ~ tanh((R0 - r) / w): resolves the rim, smooth at r = 0
            sc = self.scene
            dx = variable(X, where.get(0, -1), n_dir, pairs).shift(-sc.x_c)
            dy = variable(Y, where.get(1, -1), n_dir, pairs).shift(-sc.y_c)
            r2 = dx * dx + dy * dy
            scale = 1.0 / (2.0 * sc.R0 * self.edge_width)
            inputs.append(r2.scale(-scale).shift(sc.R0**2 * scale).tanh())
        out = mlp_jet(self.layers, Jet.cat(inputs))
        # b(t) = 1 - exp(-q), q = (t / t_s)^2
        q = (t / self.time_scale) ** 2
        decay = torch.exp(-q)
        b1 = decay * 2.0 * t / self.time_scale**2
        b2 = decay * (2.0 / self.time_scale**2 - (2.0 * t / self.time_scale**2) ** 2)
        blend = function_of(1.0 - decay, b1, b2, where.get(2, -1), n_dir, pairs)
        identity = Jet.cat([variable(X, where.get(0, -1), n_dir, pairs), variable(Y, where.get(1, -1), n_dir, pairs)])
        moved = identity + (blend * out).scale(self.length)
        return moved + self._release(coords, where, n_dir, pairs) if self.release_time > 0 else moved

    def _release(self, coords: torch.Tensor, where: dict, n_dir: int, pairs: tuple) -> Jet:
        """s(t) a0(X) with a0 = -g_z grad h0 (the pressure acceleration at release) and s = t^2 exp(-t / t_r) / 2, so
        that Phi_tt(X, 0) = a0 + L b''(0) N: the release's stiff rim acceleration (~g_z H0 / (2 w), 20 g on C4) is in
        the map from the start and the network learns the departure from it (s'' falls to 0 within ~t_r)."""
        g_z = self.scene.g_z
        X, Y, t = coords[:, 0], coords[:, 1], coords[:, 2]
        _, grads, hessians = self._h0_derivatives(coords, order=3)
        a0 = -g_z * torch.stack(grads, -1)  # (N, 2)
        d = torch.zeros(n_dir, *a0.shape, dtype=a0.dtype, device=a0.device)
        for axis in (0, 1):
            if axis in where:
                d[where[axis]] = -g_z * torch.stack([hessians[0][axis], hessians[1][axis]], -1)
        dd = torch.zeros(len(pairs), *a0.shape, dtype=a0.dtype, device=a0.device)
        axes = list(where)
        for k, (i, j) in enumerate(pairs):
            ai, aj = axes[i], axes[j]
            if ai < 2 and aj < 2:
                dd[k] = -g_z * torch.stack([hessians[2][c][ai][aj] for c in (0, 1)], -1)
        t_r = self.release_time
        decay = torch.exp(-t / t_r)
        s0 = 0.5 * t * t * decay
        s1 = decay * (t - 0.5 * t * t / t_r)
        s2 = decay * (1.0 - 2.0 * t / t_r + 0.5 * t * t / t_r**2)
        return function_of(s0, s1, s2, where.get(2, -1), n_dir, pairs) * Jet(a0, d, dd, pairs)

    def forward(self, coords: torch.Tensor) -> torch.Tensor:
        """Positions Phi (N, 2) of the labels coords[:, :2] at times coords[:, 2]."""
        return self._jet(coords, (), ()).value

    def positions_and_velocities(self, coords: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        jet = self._jet(coords, (2,), ())
        return jet.value, jet.d[0]

    def _h0_derivatives(self, coords: torch.Tensor, order: int):
        """h0 at the labels coords[:, :2] and its derivatives up to `order` (1 or 3; _derivatives_of_h0's layout).
        The labels change only when the points are resampled, so they are computed once per point set (the cache
        holds the point tensor itself: its memory cannot be reused by other points meanwhile)."""
        if self._h0_cache is None or self._h0_cache[0] is not coords or self._h0_cache[1] < order:
            self._h0_cache = (coords, order, _derivatives_of_h0(self.scene, coords[:, 0], coords[:, 1],
                                                                self.edge_width, order))
        return self._h0_cache[2]

    def residuals_and_jet(self, coords: torch.Tensor, constants) -> tuple[dict[str, torch.Tensor], Jet]:
        """flow_map_residuals at coords and the map's jet they came from (positions, first and second derivatives)."""
        jet = self._jet(coords, (0, 1, 2), PAIRS_3D)
        h0, (h0_X, h0_Y), _ = self._h0_derivatives(coords, order=3 if self.release_time > 0 else 1)
        return flow_map_residuals(jet.d, jet.dd, h0, h0_X, h0_Y, constants, self.jacobian_floor), jet

    def residuals(self, coords: torch.Tensor, constants, with_positions: bool = False):
        """flow_map_residuals at coords; with_positions: also the positions Phi (N, 2), as (residuals, positions)."""
        residuals, jet = self.residuals_and_jet(coords, constants)
        return (residuals, jet.value) if with_positions else residuals

    def residual_moments_over_time(self, times: np.ndarray, constants, spacing: float,
                                   chunk: int = 8192) -> dict[str, np.ndarray]:
        """The momentum residual over the whole mass at each time (physics/lagrangian2d.residual_moments) on a lattice
        of labels of the given spacing, each weighted by its mass h0 dA: mean_rx_g, mean_ry_g (the total momentum's
        balance), first_xx_g ... first_yy_g (the spread's and the drift's), mean_square_g2 (the pointwise loss
        weighted by mass). A label whose residual is not finite is left out (a guard: the pile's exact centre, which
        made it NaN, is differentiated off centre; _derivatives_of_h0). The columns of
        residual_moments.csv."""
        param = next(self.parameters())
        X, Y = self.labels.lattice(spacing)
        labels = torch.as_tensor(np.stack([X, Y], 1), dtype=param.dtype, device=param.device)
        names = ("mean_rx_g", "mean_ry_g", "first_xx_g", "first_xy_g", "first_yx_g", "first_yy_g", "mean_square_g2")
        out = {"t": np.asarray(times, dtype=float), **{k: np.zeros(len(times)) for k in names}}
        h0 = self.initial_depth(labels[:, 0], labels[:, 1])[0]
        with torch.no_grad():
            for k, time in enumerate(times):
                residual, positions = [], []
                for part in labels.split(chunk):
                    coords = torch.cat([part, torch.full_like(part[:, :1], float(time))], 1)
                    res, pos = self.residuals(coords, constants, with_positions=True)
                    residual.append(torch.stack([res["x_momentum"], res["y_momentum"]], -1))
                    positions.append(pos)
                residual, positions = torch.cat(residual), torch.cat(positions)
                ok = torch.isfinite(residual).all(-1)
                mass = torch.where(ok, h0, 0.0)
                mass = (mass / mass.sum())[None]
                residual = torch.where(ok[:, None], residual, 0.0)
                zeroth, first = residual_moments(mass, residual[None], positions[None])
                values = [*zeroth[0].tolist(), *first[0].reshape(-1).tolist(),
                          float((mass[0] * residual.square().sum(-1)).sum())]
                for name, value in zip(names, values):
                    out[name][k] = value
        return out

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters() if p.requires_grad)

    # -- Eulerian fields ------------------------------------------------------------------------------------
    def depth_at(self, points: torch.Tensor, width: float) -> torch.Tensor:
        """The depth h (M,) at points (M, 3) = (x, y, t), differentiable in the network's parameters (the deposit data
        term): a lattice of labels of spacing width / 5, each carrying the volume h0 dA, mapped to Phi(X, t) and
        summed with the tent kernel prod_a max(0, 1 - |x_a - Phi_a| / width) / width^2 -- the cloud-in-cell weights
        with which fields_on_grid deposits the labels on a grid of cell `width`, read at a cell centre. A point the
        mapped mass does not reach within `width` gets h = 0 and no gradient."""
        spacing = width / 5.0
        if self._data_lattice is None or self._data_lattice[0] != spacing or self._data_lattice[1].device != points.device:
            X, Y = self.labels.lattice(spacing)
            labels = torch.as_tensor(np.stack([X, Y], 1), dtype=points.dtype, device=points.device)
            volume = self.initial_depth(labels[:, 0], labels[:, 1])[0] * spacing**2
            self._data_lattice = (spacing, labels, volume)
        _, labels, volume = self._data_lattice
        depth = torch.zeros(len(points), dtype=points.dtype, device=points.device)
        for time in torch.unique(points[:, 2]):  # one map evaluation per observation time (a deposit: one)
            at = points[:, 2] == time
            positions = self(torch.cat([labels, time.expand(len(labels), 1)], 1))  # (K, 2)
            offset = (points[at, None, :2] - positions[None]).abs() / width  # (M_t, K, 2)
            kernel = torch.relu(1.0 - offset).prod(-1)
            depth = depth.index_put((at.nonzero()[:, 0],), kernel @ volume / width**2)
        return depth

    def fields_on_grid(self, x: np.ndarray, y: np.ndarray, t: np.ndarray, spacing: float | None = None,
                       chunk: int = 65536) -> dict[str, np.ndarray]:
        """h, u, v (nt, nx, ny) on the grid of cell centres x, y: labels of volume h0 dA deposited by cloud-in-cell
        weights at their positions (u, v = deposited h U / h). `spacing`: the label lattice's (default a 20th of
        the grid's cell, so that columns stretched up to ~400-fold, h <= h0 / 400, still land one per cell)."""
        param = next(self.parameters())
        dx, dy = float(x[1] - x[0]), float(y[1] - y[0])
        spacing = min(dx, dy) / 20.0 if spacing is None else float(spacing)
        X, Y = self.labels.lattice(spacing)
        labels = torch.as_tensor(np.stack([X, Y], 1), dtype=param.dtype, device=param.device)
        h0, _, _ = self.initial_depth(labels[:, 0], labels[:, 1])
        volume = h0 * spacing**2
        nx, ny = len(x), len(y)
        shape = (len(t), nx, ny)
        h = np.zeros(shape)
        hu = np.zeros(shape)
        hv = np.zeros(shape)
        with torch.no_grad():
            for k, time in enumerate(t):
                sums = torch.zeros(3, nx * ny, dtype=torch.float64, device=param.device)
                for start in range(0, len(labels), chunk):
                    part = labels[start : start + chunk]
                    coords = torch.cat([part, torch.full_like(part[:, :1], float(time))], 1)
                    pos, vel = self.positions_and_velocities(coords)
                    vol = volume[start : start + chunk].double()
                    weights = torch.stack([vol, vol * vel[:, 0].double(), vol * vel[:, 1].double()])
                    _cloud_in_cell(sums, pos.double(), weights, float(x[0]), float(y[0]), dx, dy, nx, ny)
                sums = (sums / (dx * dy)).reshape(3, nx, ny).cpu().numpy()
                h[k], hu[k], hv[k] = sums
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(h > 1e-12, hu / h, 0.0)
            v = np.where(h > 1e-12, hv / h, 0.0)
        return {"h": h, "u": u, "v": v}


def _derivatives_of_h0(scene, X: torch.Tensor, Y: torch.Tensor, edge_width: float, order: int = 3):
    """h0 at (X, Y), its gradient [h_X, h_Y], and (order 3) hessians = (grad of h_X, grad of h_Y, third derivatives):
    hessians[c][a] = d^2 h0 / dX_c dX_a, hessians[2][c][a][b] = d^3 h0 / dX_c dX_a dX_b (nested autograd; no
    parameters). Order 1: hessians is None."""
    if scene.kind == "pile2d" and order >= 3:
        # the pile's radial h0 has a cone-like tip at r = 0 (its exact slope there, H0 sech^2(R0 / w) / (2 w), is ~1e-7
        # and 0 in float32), and the third derivatives of r = sqrt(r^2) overflow within ~1e-9 m of the centre, where
        # 0 * inf makes NaN: a label drawn there (u = 0 exactly from torch.rand, ~1 in 2^24 draws) took a run down.
        # Such labels are differentiated 1e-5 R0 off centre, where every derivative is 0 to float32 precision.
        nudge = CENTRE_NUDGE * scene.R0
        X = torch.where((X - scene.x_c) ** 2 + (Y - scene.y_c) ** 2 < nudge**2, X + nudge, X)
    with torch.enable_grad():
        X, Y = X.detach().requires_grad_(True), Y.detach().requires_grad_(True)
        h0 = scene.initial_depth(X, Y, edge_width=edge_width).to(X.dtype)

        def grad(f):
            if not f.requires_grad:  # a derivative that is identically zero (a strip's h0 does not depend on Y)
                return [torch.zeros_like(X), torch.zeros_like(X)]
            out = torch.autograd.grad(f.sum(), (X, Y), create_graph=True, allow_unused=True)
            return [torch.zeros_like(X) if o is None else o for o in out]

        first = grad(h0)
        if order >= 3:
            second = [grad(f) for f in first]
            third = [[grad(f) for f in row] for row in second]
    detach = lambda nested: [detach(n) for n in nested] if isinstance(nested, list) else nested.detach()
    if order < 3:
        return h0.detach(), detach(first), None
    return h0.detach(), detach(first), (detach(second[0]), detach(second[1]), detach(third))


def _cloud_in_cell(sums: torch.Tensor, pos: torch.Tensor, weights: torch.Tensor, x0: float, y0: float, dx: float,
                   dy: float, nx: int, ny: int) -> None:
    """Add weights (k, M) of particles at pos (M, 2) to sums (k, nx * ny) by bilinear (cloud-in-cell) weights on a grid
    of cell centres starting at (x0, y0); weight falling beyond the outer cell centres is dropped."""
    fx = (pos[:, 0] - x0) / dx
    fy = (pos[:, 1] - y0) / dy
    i0, j0 = torch.floor(fx), torch.floor(fy)
    ax, ay = fx - i0, fy - j0
    i0, j0 = i0.long(), j0.long()
    for di, wx in ((0, 1.0 - ax), (1, ax)):
        for dj, wy in ((0, 1.0 - ay), (1, ay)):
            i, j = i0 + di, j0 + dj
            ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            sums.index_add_(1, (i * ny + j)[ok], weights[:, ok] * (wx * wy)[ok])
