"""Point sets for PINN training: collocation, initial-condition, boundary and observation points.

The points live on the training device as plain tensors and are resampled there with the DataModule's own seeded
generator (no per-step DataLoader/collate). Lightning still needs a loader to drive its loop: it yields step
indices only. The generator state and the current points are part of the checkpoint, so a resumed run draws the
same sequence as an uninterrupted one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import lightning as L
import torch
from torch.utils.data import DataLoader


@dataclass
class PointSets:
    collocation: torch.Tensor  # (N, d+1): space coordinates then time
    ic: torch.Tensor | None  # (N_ic, d+1) at t = 0
    ic_h: torch.Tensor | None  # target depth at the IC points
    bc: torch.Tensor | None  # (N_bc, d+1) on the spatial boundary
    data: torch.Tensor | None = None  # (N_obs, d+1)
    data_h: torch.Tensor | None = None
    volume: torch.Tensor | None = None  # (n_times, n_cells, d+1): midpoint-quadrature grids at a few times


class _Steps(torch.utils.data.Dataset):
    def __init__(self, n: int) -> None:
        self.n = n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> int:
        return i


class PointsDataModule(L.LightningDataModule):
    """Samples a scene's points: space uniform over the domain; t over [0, t_max] uniform, Beta(a, b), uniform in
    log(1 + t / log_time_scale) ('log'), or half uniform and half Beta ('mixed') or log ('log_mixed')."""

    def __init__(self, scene, n_collocation: int, n_ic: int, n_bc: int, seed: int, resample_every: int = 0,
                 time_distribution: str = "uniform", beta_a: float = 1.0, beta_b: float = 3.0,
                 log_time_scale: float = 0.01,
                 steps_per_epoch: int = 1000, n_ic_needed: bool = True, n_bc_needed: bool = True,
                 observations=None, envelope=None, envelope_fraction: float = 0.9, ic_focus_fraction: float = 0.0,
                 volume_times: int = 0, volume_grid: tuple[int, int] = (48, 32)) -> None:
        super().__init__()
        self.scene = scene
        self.n_collocation = n_collocation
        self.n_ic = n_ic if n_ic_needed else 0
        self.n_bc = n_bc if n_bc_needed else 0
        self.seed = seed
        self.resample_every = resample_every
        self.time_distribution = time_distribution
        self.beta = (beta_a, beta_b)
        self.log_time_scale = float(log_time_scale)
        self.steps_per_epoch = steps_per_epoch
        self.device = torch.device("cpu")
        self.generator: torch.Generator | None = None
        self.points: PointSets | None = None
        self.resample_count = 0
        # (N, d + 2) array of observation coordinates (space..., t) and depth h, or None
        self.observations = observations
        # 2D: where material can be, a SpaceTimeEnvelope; `envelope_fraction` of the collocation points go there
        self.envelope = envelope
        self.envelope_fraction = envelope_fraction if envelope is not None else 0.0
        # 2D: fraction of the IC points drawn in a box around the initial mass (where the IC has structure)
        self.ic_focus_fraction = ic_focus_fraction
        # 2D global volume constraint: cell centres of a volume_grid quadrature at volume_times sampled times
        self.volume_times = volume_times
        self.volume_grid = tuple(volume_grid)
        # residual-based adaptive resampling (Wu et al. 2023, "RAD"): > 0 draws residual_pool candidates per point from
        # the distribution above and keeps n_collocation of them with probability r^k / mean(r^k) + c, r the squared
        # PDE residual of the current network (residual_fn, attached by the module); the first set is drawn plainly
        self.residual_pool = 0
        self.residual_k = 1.0
        self.residual_c = 1.0
        self.residual_fn = None
        # model.frame=lagrangian: collocation over the initial mass's labels (a scenes.geometry.LabelRegion), not the
        # domain
        self.labels = None

    # -- sampling -------------------------------------------------------------------------------------------
    def _uniform(self, n: int, lo: float, hi: float) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(n, generator=self.generator, device=self.device)

    def _times(self, n: int) -> torch.Tensor:
        if self.time_distribution == "uniform":
            return self._uniform(n, 0.0, self.scene.t_max)
        if self.time_distribution in ("mixed", "log_mixed"):
            # half uniform, half early-heavy (Beta or log): the early transient and the late deposit both get points
            n_uniform = n // 2
            early = self._beta_times if self.time_distribution == "mixed" else self._log_times
            mixed = torch.cat([self._uniform(n_uniform, 0.0, self.scene.t_max), early(n - n_uniform)])
            return mixed[torch.randperm(n, generator=self.generator, device=self.device)]
        if self.time_distribution == "log":
            return self._log_times(n)
        return self._beta_times(n)

    def _log_times(self, n: int) -> torch.Tensor:
        # uniform in log(1 + t / t_c): as many points in [0, t_c] as in each later factor-of-e span (the model's
        # time_warp with the same t_c sees them uniformly)
        t_c = self.log_time_scale
        return t_c * torch.expm1(self._uniform(n, 0.0, 1.0) * math.log1p(self.scene.t_max / t_c))

    def _beta_times(self, n: int) -> torch.Tensor:
        # Beta(a, b) by the ratio of Gammas, drawn from this module's generator (torch's Beta takes none).
        a, b = self.beta
        u = self._gamma(n, a)
        v = self._gamma(n, b)
        return self.scene.t_max * u / (u + v)

    def _gamma(self, n: int, shape: float) -> torch.Tensor:
        # Marsaglia-Tsang needs shape >= 1; Gamma(k) for k < 1 via Gamma(k+1) * U^(1/k).
        boost = shape < 1.0
        d = (shape + 1.0 if boost else shape) - 1.0 / 3.0
        c = 1.0 / (9.0 * d) ** 0.5
        out = torch.empty(0, device=self.device)
        while out.numel() < n:
            z = torch.randn(2 * n, generator=self.generator, device=self.device)
            w = torch.rand(2 * n, generator=self.generator, device=self.device)
            v = (1.0 + c * z) ** 3
            ok = (v > 0) & (torch.log(w.clamp_min(1e-30)) < 0.5 * z * z + d - d * v + d * torch.log(v.clamp_min(1e-30)))
            out = torch.cat([out, (d * v)[ok]])
        out = out[:n]
        if boost:
            out = out * torch.rand(n, generator=self.generator, device=self.device) ** (1.0 / shape)
        return out

    def _space(self, n: int) -> list[torch.Tensor]:
        sc = self.scene
        coords = [self._uniform(n, sc.x_min, sc.x_max)]
        if sc.dimension == 2:
            coords.append(self._uniform(n, sc.y_min, sc.y_max))
        return coords

    def sample_collocation(self, n: int | None = None) -> torch.Tensor:
        """n collocation points (default n_collocation): a share envelope_fraction inside the envelope."""
        n = self.n_collocation if n is None else n
        if self.labels is not None:
            return torch.stack([*self.labels.sample(n, self._uniform), self._times(n)], dim=1)
        n_inside = int(round(self.envelope_fraction * n))
        spread = torch.stack([*self._space(n - n_inside), self._times(n - n_inside)], dim=1)
        if not n_inside:
            return spread
        # rejection sampling: candidates from the same space-time distribution, kept where the envelope is wet
        kept = []
        count = 0
        while count < n_inside:
            cand = torch.stack([*self._space(4 * n_inside), self._times(4 * n_inside)], dim=1)
            cand = cand[self.envelope.contains(cand)]
            kept.append(cand)
            count += len(cand)
        return torch.cat([spread, torch.cat(kept)[:n_inside]])

    @property
    def volume_cell_area(self) -> float:
        sc = self.scene
        return (sc.x_max - sc.x_min) * (sc.y_max - sc.y_min) / (self.volume_grid[0] * self.volume_grid[1])

    def sample_volume_points(self) -> torch.Tensor | None:
        if not self.volume_times or self.scene.dimension != 2:
            return None
        sc = self.scene
        nx, ny = self.volume_grid
        xs = sc.x_min + (torch.arange(nx, device=self.device) + 0.5) * (sc.x_max - sc.x_min) / nx
        ys = sc.y_min + (torch.arange(ny, device=self.device) + 0.5) * (sc.y_max - sc.y_min) / ny
        xx, yy = torch.meshgrid(xs, ys, indexing="ij")
        # stratified over the whole window (one time per equal slice): the volume must hold at late times too, which
        # the collocation's early-weighted Beta(1, 3) would rarely sample
        n = self.volume_times
        slices = torch.arange(n, device=self.device) + torch.rand(n, generator=self.generator, device=self.device)
        times = slices * (sc.t_max / n)
        grid = torch.stack([xx.ravel(), yy.ravel()], dim=1)
        return torch.cat([grid.expand(self.volume_times, -1, -1),
                          times[:, None, None].expand(-1, grid.shape[0], 1)], dim=2)

    def _ic_space(self, n: int) -> list[torch.Tensor]:
        sc = self.scene
        n_focus = int(round(self.ic_focus_fraction * n)) if sc.dimension == 2 else 0
        space = self._space(n - n_focus)
        if n_focus:
            half = 2.0 * sc.R0
            x = self._uniform(n_focus, max(sc.x_min, sc.x_c - half), min(sc.x_max, sc.x_c + half))
            y = self._uniform(n_focus, max(sc.y_min, sc.y_c - half), min(sc.y_max, sc.y_c + half))
            space = [torch.cat([space[0], x]), torch.cat([space[1], y])]
        return space

    def _boundary(self, n: int) -> list[torch.Tensor]:
        """Points on the spatial boundary: the two ends in 1D, the four edges (by length) in 2D."""
        sc = self.scene
        if sc.dimension == 1:
            side = torch.rand(n, generator=self.generator, device=self.device) < 0.5
            return [torch.where(side, sc.x_min, sc.x_max).to(torch.float32)]
        x, y = self._space(n)
        lx, ly = sc.x_max - sc.x_min, sc.y_max - sc.y_min
        edge = torch.rand(n, generator=self.generator, device=self.device) * (2 * (lx + ly))
        on_y_edge = edge < 2 * lx  # y = y_min or y_max
        low = (edge % (lx + ly)) < (lx + ly) / 2
        y = torch.where(on_y_edge, torch.where(low, sc.y_min, sc.y_max).to(torch.float32), y)
        x = torch.where(~on_y_edge, torch.where(low, sc.x_min, sc.x_max).to(torch.float32), x)
        return [x, y]

    def _sample_all(self) -> PointSets:
        collocation = self.sample_collocation()
        ic = ic_h = bc = None
        if self.n_ic:
            space = self._ic_space(self.n_ic)
            ic = torch.stack([*space, torch.zeros_like(space[0])], dim=1)
            ic_h = self.scene.initial_depth(*space).to(torch.float32)
        if self.n_bc:
            bc = torch.stack([*self._boundary(self.n_bc), self._uniform(self.n_bc, 0.0, self.scene.t_max)], dim=1)
        data = data_h = None
        if self.observations is not None:
            data = torch.as_tensor(self.observations[:, :-1], dtype=torch.float32, device=self.device)
            data_h = torch.as_tensor(self.observations[:, -1], dtype=torch.float32, device=self.device)
        return PointSets(collocation, ic, ic_h, bc, data, data_h, self.sample_volume_points())

    def sample_holdout(self, seed: int, device: torch.device | str | None = None) -> PointSets:
        """A full point set drawn as in training but from its own CPU generator seeded with `seed` (so the same points
        on every device), moved to `device` (default: the training device). The training generator, and so the
        training run's point sequence, is left untouched."""
        saved = (self.generator, self.device, self.envelope)
        self.generator = torch.Generator(device="cpu")
        self.generator.manual_seed(seed)
        self.device = torch.device("cpu")
        if self.envelope is not None:
            self.envelope = self.envelope.to(self.device)
        try:
            points = self._sample_all()
        finally:
            self.generator, self.device, self.envelope = saved
        target = torch.device(device) if device is not None else self.device
        return PointSets(*(None if p is None else p.to(target) for p in vars(points).values()))

    # -- Lightning hooks ------------------------------------------------------------------------------------
    def setup(self, stage: str | None = None) -> None:
        if self.points is None:
            # under DDP every rank draws its own points
            rank = self.trainer.global_rank if self.trainer is not None else 0
            self.generator = torch.Generator(device=self.device)
            self.generator.manual_seed(self.seed + 1_000_003 * rank)
            self.points = self._sample_all()

    def to_device(self, device: torch.device) -> None:
        """Move points and generator to the training device (called once at fit start)."""
        device = torch.device(device)
        if self.envelope is not None:
            self.envelope = self.envelope.to(device)
        if device == self.device and self.points is not None:
            return
        state = self.generator.get_state() if self.generator is not None else None
        self.device = device
        self.generator = torch.Generator(device=device)
        if state is not None and device.type == "cpu":
            self.generator.set_state(state)
        else:
            self.generator.manual_seed(self.seed + 7919 * self.resample_count)
        if self.points is not None:
            self.points = PointSets(*(None if p is None else p.to(device) for p in vars(self.points).values()))

    def maybe_resample(self, step: int) -> bool:
        """Resample collocation points every `resample_every` steps; True if it did."""
        if self.resample_every and step > 0 and step % self.resample_every == 0:
            self.resample()
            return True
        return False

    def resample(self) -> None:
        """Fresh collocation (and volume-quadrature) points from the seeded generator."""
        if self.residual_pool and self.residual_fn is not None:
            self.points.collocation = self.sample_by_residual()
        else:
            self.points.collocation = self.sample_collocation()
        if self.points.volume is not None:
            self.points.volume = self.sample_volume_points()
        self.resample_count += 1

    def sample_by_residual(self, chunk: int = 16384) -> torch.Tensor:
        """n_collocation points out of residual_pool * n_collocation candidates, with probability proportional to
        r^k / mean(r^k) + c (r: squared residual at the candidate)."""
        candidates = self.sample_collocation(self.residual_pool * self.n_collocation)
        scores = torch.cat([self.residual_fn(part).detach().reshape(-1) for part in candidates.split(chunk)])
        scores = scores.clamp_min(0.0).pow(self.residual_k)
        mean = scores.mean()
        weights = (scores / mean if mean > 0 else torch.zeros_like(scores)) + self.residual_c
        if not torch.isfinite(weights).all() or float(weights.sum()) <= 0:
            weights = torch.ones_like(scores)  # a non-finite residual: fall back to the plain distribution
        keep = torch.multinomial(weights, self.n_collocation, replacement=False, generator=self.generator)
        return candidates[keep]

    def train_dataloader(self) -> DataLoader:
        return DataLoader(_Steps(self.steps_per_epoch), batch_size=None, shuffle=False)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(_Steps(1), batch_size=None, shuffle=False)

    def state_dict(self) -> dict:
        return {
            "generator": self.generator.get_state() if self.generator is not None else None,
            "generator_device": str(self.device),
            "points": {k: (None if v is None else v.cpu()) for k, v in vars(self.points).items()} if self.points else None,
            "resample_count": self.resample_count,
        }

    def load_state_dict(self, state: dict) -> None:
        self.device = torch.device("cpu")
        self.generator = torch.Generator(device="cpu")
        if state.get("generator") is not None and state.get("generator_device", "cpu") == "cpu":
            self.generator.set_state(state["generator"])
        self.resample_count = int(state.get("resample_count", 0))
        if state.get("points") is not None:
            self.points = PointSets(**state["points"])
