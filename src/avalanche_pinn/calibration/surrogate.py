"""A Gaussian-process emulator of a block of solver outputs: PCA of the (whitened) outputs over the design, one GP
(scikit-learn, Matern 5/2 with a length per parameter) per retained component.

The GP's own predictive variance is rescaled per component so that its leave-one-out standardised residuals have
unit mean square (never shrunk below the GP's own), and floored at the component's leave-one-out mean square
error: that variance enters the likelihood, so an imperfect emulator
widens the posterior instead of making it over-confident. The variance left outside the retained components
(tau^2 per value) is added to the noise of the orthogonal complement.

Per-component calibration ignores that the components' errors are correlated, and the angles see their errors
through the sensitivities: one more factor (`param_scale`, >= 1) scales every component's variance so that the
leave-one-out residuals, carried to the angles the way an exact-data posterior carries them (the weighted least
squares shift (J^T V^-1 J)^-1 J^T V^-1 r at each design point, J the emulator's sensitivities there, V the
component variances a point off the design gets), have unit mean square in units of the posterior's sd
(J^T V^-1 J)^-1/2, in every angle (the largest of the angles' mean squares). It is set from the design's own
held-out errors only (param_scale_loo).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Optional

import numpy as np


class _Components:
    """k (retained components) and m (values) of a model with an orthonormal basis W (m, k) of its outputs."""

    W: np.ndarray

    @property
    def k(self) -> int:
        return int(self.W.shape[1])

    @property
    def m(self) -> int:
        return int(self.W.shape[0])


@dataclass
class Emulator(_Components):
    lo: np.ndarray
    hi: np.ndarray
    mean: np.ndarray  # (m,) whitened output mean over the design
    W: np.ndarray  # (m, k) orthonormal components
    X: np.ndarray  # (n, d) design in [0, 1]^d
    amp: np.ndarray  # (k,) kernel amplitude (normalised score units)
    length: np.ndarray  # (k, d) length scales
    nugget: np.ndarray  # (k,) white-noise level
    Linv: np.ndarray  # (k, n, n) inverse Cholesky factor of the training covariance
    alpha: np.ndarray  # (k, n)
    y_mean: np.ndarray  # (k,) score normalisation
    y_std: np.ndarray  # (k,)
    var_scale: np.ndarray  # (k,) LOO calibration factor of the predictive variance
    tau2: float  # truncation variance per value (whitened units)
    loo_rmse: float  # leave-one-out RMS error per value (whitened units), truncation included
    loo_rmse_components: np.ndarray  # (k,)
    explained: float  # share of the design variance in the retained components
    floor: bool = True  # the predictive variance never below the component's leave-one-out error (predict_scores)
    param_scale: float = 1.0  # every component's variance times this (param_scale_loo; 1: off)
    loo_param_z2: Optional[np.ndarray] = None  # (d,) the angles' mean square LOO z before param_scale

    def _unit(self, theta: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(theta) - self.lo) / (self.hi - self.lo)

    def predict_scores(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and (calibrated) variance of the component scores at theta (b, d) in degrees: (b, k) each."""
        u = self._unit(theta)
        diff = (u[None, :, None, :] - self.X[None, None, :, :]) / self.length[:, None, None, :]  # (k, b, n, d)
        r = np.sqrt(np.sum(diff * diff, axis=-1))
        s5r = np.sqrt(5.0) * r
        Kt = self.amp[:, None, None] * (1.0 + s5r + 5.0 / 3.0 * r * r) * np.exp(-s5r)  # (k, b, n)
        mu = np.einsum("kbn,kn->kb", Kt, self.alpha)
        v = np.einsum("kbn,kmn->kbm", Kt, self.Linv)  # L^-1 k(X, x*), as in the regressor's own predict
        var = self.amp[:, None] + self.nugget[:, None] - np.sum(v * v, axis=-1)
        var = np.maximum(var, 1e-12 * (self.amp[:, None] + self.nugget[:, None]))
        mean = (mu * self.y_std[:, None] + self.y_mean[:, None]).T
        var = (var * (self.y_std**2 * self.var_scale)[:, None]).T
        # never below the component's leave-one-out mean square error: near the design points the GP's variance
        # shrinks to its nugget, while its error between them is what LOO measures (matters with exact data)
        if self.floor:
            var = np.maximum(var, self.loo_rmse_components[None, :] ** 2)
        return mean, var * self.param_scale

    def predict(self, theta: np.ndarray) -> np.ndarray:
        """Emulated whitened outputs (b, m)."""
        c, _ = self.predict_scores(theta)
        return self.mean[None, :] + c @ self.W.T


def _fit_gp(X: np.ndarray, y: np.ndarray, seed: int):
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    d = X.shape[1]
    kernel = (ConstantKernel(1.0, (1e-4, 1e4)) * Matern(length_scale=np.full(d, 0.5), length_scale_bounds=(1e-2, 10.0),
                                                        nu=2.5)
              + WhiteKernel(1e-6, (1e-12, 1e-1)))
    gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=1, random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp.fit(X, y)
    kern = gp.kernel_
    amp = float(kern.k1.k1.constant_value)
    length = np.atleast_1d(kern.k1.k2.length_scale).astype(float) * np.ones(d)
    nugget = float(kern.k2.noise_level)
    K = kern(X)
    K[np.diag_indices_from(K)] += 1e-10 * amp  # jitter, as the regressor's alpha
    L = np.linalg.cholesky(K)
    Linv = np.linalg.solve(L, np.eye(len(K)))
    Kinv = Linv.T @ Linv
    y_mean = float(np.ravel(gp._y_train_mean)[0])
    y_std = float(np.ravel(gp._y_train_std)[0]) or 1.0
    yn = (y - y_mean) / y_std
    alpha = Kinv @ yn
    # closed-form leave-one-out residuals and variances at the fitted hyper-parameters (normalised units)
    dinv = np.diag(Kinv)
    loo_r = alpha / dinv
    loo_var = 1.0 / dinv
    z2 = float(np.mean(loo_r**2 / loo_var))
    return amp, length, nugget, Linv, alpha, y_mean, y_std, max(1.0, z2), loo_r * y_std, loo_var * y_std**2


def param_scale_loo(em: "Emulator", theta: np.ndarray, loo_resid: np.ndarray, loo_var: np.ndarray,
                    rel_step: float = 1e-3) -> tuple[float, np.ndarray]:
    """The factor on the emulator's variance from its leave-one-out residuals seen by the angles (module doc).
    theta (n, d) the design in degrees; loo_resid, loo_var (n, k) in score units, loo_var already with the
    per-component calibration (var_scale, the floor). At each design point i, J_i (k, d) the central differences
    of the emulated scores, F_i = J_i^T V_i^-1 J_i, the shift dtheta_i = F_i^+ J_i^T V_i^-1 r_i and
    z_ij = dtheta_ij / sqrt((F_i^+)_jj). Returns (max(1, max_j mean_i z_ij^2), mean_i z_ij^2 per angle)."""
    theta = np.atleast_2d(np.asarray(theta, float))
    n, d = theta.shape
    h = rel_step * (em.hi - em.lo)
    pts = np.concatenate([theta + s * h[j] * np.eye(d)[j] for j in range(d) for s in (1.0, -1.0)], axis=0)
    mean, _ = em.predict_scores(pts)  # (2 d n, k)
    J = np.stack([(mean[(2 * j) * n:(2 * j + 1) * n] - mean[(2 * j + 1) * n:(2 * j + 2) * n]) / (2 * h[j])
                  for j in range(d)], axis=2)  # (n, k, d)
    z2 = np.zeros((n, d))
    for i in range(n):
        Jv = J[i] / loo_var[i][:, None]
        C = np.linalg.pinv(J[i].T @ Jv)
        dth = C @ (Jv.T @ loo_resid[i])
        sd = np.sqrt(np.maximum(np.diag(C), 1e-300))
        z2[i] = (dth / sd) ** 2
    per = np.mean(z2, axis=0)
    return float(max(1.0, np.max(per))), per


def fit_emulator(theta: np.ndarray, Y: np.ndarray, lo, hi, max_components: int = 12, seed: int = 0,
                 explained: float = 1.0 - 1e-7, param_scale: bool = True) -> Emulator:
    """Fit the emulator to design angles theta (n, d) (degrees) and whitened outputs Y (n, m); param_scale: the
    angles' leave-one-out factor on its variance (param_scale_loo), else 1."""
    theta = np.atleast_2d(np.asarray(theta, float))
    Y = np.asarray(Y, float)
    n, m = Y.shape
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    X = (theta - lo) / (hi - lo)
    mean = Y.mean(axis=0)
    Yc = Y - mean
    U, S, Vt = np.linalg.svd(Yc, full_matrices=False)
    var = S**2
    total = float(var.sum())
    if total <= 0:
        k = 1
    else:
        cum = np.cumsum(var) / total
        k = int(np.searchsorted(cum, explained) + 1)
    k = max(1, min(k, max_components, n - 2, len(S)))
    W = Vt[:k].T
    C = Yc @ W
    resid = Yc - C @ W.T
    # truncation variance per value, with the degrees of freedom the components took
    tau2 = float(np.sum(resid**2) / (max(n - k - 1, 1) * m))
    parts = [_fit_gp(X, C[:, j], seed + j) for j in range(k)]
    amp, length, nugget, Linv, alpha, y_mean, y_std, vs, loo, loo_v = (np.array(v) for v in zip(*parts))
    loo_rmse_c = np.sqrt(np.mean(loo**2, axis=1))
    loo_rmse = float(np.sqrt((np.sum(loo**2) / n + tau2 * m * (n - k - 1) / max(n, 1)) / m))
    em = Emulator(lo=lo, hi=hi, mean=mean, W=W, X=X, amp=amp, length=length, nugget=nugget, Linv=Linv,
                  alpha=alpha, y_mean=y_mean, y_std=y_std, var_scale=vs, tau2=tau2, loo_rmse=loo_rmse,
                  loo_rmse_components=loo_rmse_c, explained=float(var[:k].sum() / total) if total > 0 else 1.0)
    if param_scale:
        # the variance a point off the design gets, as predict_scores gives it: calibrated and floored
        v = np.maximum((loo_v * vs[:, None]).T, loo_rmse_c[None, :] ** 2)
        em.param_scale, em.loo_param_z2 = param_scale_loo(em, theta, loo.T, v)
    return em


class BlockLikelihood:
    """Gaussian log-likelihood of one observation block under the emulator: noise sigma^2 (whitened) plus the
    emulator's calibrated variance in the components, sigma^2 + tau^2 in their orthogonal complement."""

    def __init__(self, emulator: Emulator, observed_white: np.ndarray, noise: float):
        self.em = emulator
        z = np.asarray(observed_white, float) - emulator.mean
        self.a = emulator.W.T @ z
        self.perp2 = max(float(z @ z - self.a @ self.a), 0.0)
        self.d = max(noise**2 + emulator.tau2, 1e-10)
        rest = emulator.m - emulator.k
        self.const = -0.5 * (self.perp2 / self.d + rest * np.log(self.d)) if rest > 0 else 0.0

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        mean, var = self.em.predict_scores(theta)
        v = var + self.d
        return -0.5 * np.sum((self.a[None, :] - mean) ** 2 / v + np.log(v), axis=1) + self.const


class StencilModel(_Components):
    """The solver's outputs near a centre from its five-point stencil (the centre and +-h along each angle; for d
    angles 2d + 1 runs): along each axis the parabola through the three runs, summed (no cross term). Its values are
    linear combinations of the stencil's runs, so they lie in their affine span: W is an orthonormal basis of the
    centred runs, and the scores are exact (no emulator variance: the model is taken as the truth near the centre).
    The interface BlockLikelihood reads (mean, W, k, m, tau2, predict_scores)."""

    def __init__(self, centre: np.ndarray, step: np.ndarray, Y: np.ndarray, var_floor: float = 1e-12) -> None:
        # Y: (2d + 1, m) whitened outputs at [centre, +h_1, -h_1, +h_2, -h_2, ...] (post.fd_points' order)
        self.centre = np.asarray(centre, float)
        self.step = np.asarray(step, float)
        Y = np.asarray(Y, float)
        self.mean = Y[0].copy()
        C = Y - self.mean
        U, S, Vt = np.linalg.svd(C[1:], full_matrices=False)
        keep = S > 1e-9 * max(S[0], 1e-300)
        self.W = Vt[keep].T  # (m, k)
        self.Z = C @ self.W  # (2d + 1, k): the runs' scores (centre's = 0)
        self.var_floor = float(var_floor)
        self.tau2 = 0.0
        self.loo_rmse = float("nan")

    def predict_scores(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = (np.atleast_2d(theta) - self.centre) / self.step  # (b, d) in steps
        out = np.zeros((t.shape[0], self.k))
        for i in range(t.shape[1]):
            zp, zm = self.Z[1 + 2 * i], self.Z[2 + 2 * i]
            out += t[:, i:i + 1] * (zp - zm)[None, :] / 2 + t[:, i:i + 1] ** 2 * (zp + zm)[None, :] / 2
        return out, np.full_like(out, self.var_floor)
