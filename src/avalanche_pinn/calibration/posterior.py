"""Posterior sampling (emcee, uniform prior on the bounds), misfit profiles, identifiability, Sobol sensitivity and
the Cramer-Rao bound."""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

Z90 = 1.6448536269514722  # two-sided 90 %: +-1.645 sigma


def log_posterior_fn(logliks: Sequence[Callable], lo, hi) -> Callable[[np.ndarray], np.ndarray]:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)

    def f(theta: np.ndarray) -> np.ndarray:
        theta = np.atleast_2d(theta)
        inside = np.all((theta >= lo) & (theta <= hi), axis=1)
        out = np.full(len(theta), -np.inf)
        if inside.any():
            out[inside] = sum(ll(theta[inside]) for ll in logliks)
        return out

    return f


def grid_axes(lo, hi, points: int) -> list:
    return [np.linspace(a, b, points) for a, b in zip(lo, hi)]


def evaluate_grid(logpost: Callable, lo, hi, points: int) -> tuple[list, np.ndarray]:
    """log-posterior on a regular grid over the bounds: (axes, values of shape (points,)*d)."""
    axes = grid_axes(lo, hi, points)
    mesh = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([m.ravel() for m in mesh], axis=1)
    vals = np.concatenate([logpost(pts[i:i + 4096]) for i in range(0, len(pts), 4096)])
    return axes, vals.reshape(mesh[0].shape)


def profiles(axes: list, grid_lp: np.ndarray) -> list:
    """Profile misfit -2 (log L - max log L) along each parameter (minimum over the others)."""
    m2 = -2.0 * (grid_lp - np.max(grid_lp))
    out = []
    for i in range(len(axes)):
        others = tuple(j for j in range(len(axes)) if j != i)
        out.append(np.min(m2, axis=others) if others else m2)
    return out


def sample(logpost: Callable, lo, hi, n_walkers: int, n_steps: int, n_burn: int, seed: int,
           start_grid: tuple | None = None) -> dict:
    """emcee's affine-invariant ensemble on the (vectorised) log-posterior. Walkers start from draws of the
    gridded posterior when given (already near stationarity), else uniform on the bounds."""
    import emcee

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    d = len(lo)
    rng = np.random.default_rng(seed)
    if start_grid is not None:
        axes, glp = start_grid
        p = np.exp(glp - np.max(glp)).ravel()
        p = p / p.sum()
        idx = rng.choice(p.size, size=n_walkers, p=p)
        mesh = np.meshgrid(*axes, indexing="ij")
        step = (hi - lo) / (len(axes[0]) - 1)
        p0 = np.stack([m.ravel()[idx] for m in mesh], axis=1) + (rng.random((n_walkers, d)) - 0.5) * step
        p0 = np.clip(p0, lo, hi)
    else:
        p0 = lo + rng.random((n_walkers, d)) * (hi - lo)
    sampler = emcee.EnsembleSampler(n_walkers, d, logpost, vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()
    sampler.run_mcmc(p0, n_steps, progress=False)
    chain = sampler.get_chain(discard=n_burn, flat=True)
    try:
        tau = sampler.get_autocorr_time(discard=n_burn, quiet=True)
    except Exception:  # emcee.autocorr.AutocorrError on short chains
        tau = np.full(d, np.nan)
    with np.errstate(all="ignore"):
        tau = np.asarray(tau, float)
    return {"samples": chain, "acceptance": float(np.mean(sampler.acceptance_fraction)), "autocorr": tau.tolist()}


def summarise(samples: np.ndarray, names: Sequence[str], bounds: dict, prof: list | None, axes: list | None,
              max_fraction: float) -> dict:
    """Per parameter: posterior median (the estimate), mean, sd, 90 % interval, MAP of the grid, identifiability."""
    out = {}
    for i, name in enumerate(names):
        s = samples[:, i]
        lo, hi = bounds[name]
        q05, q50, q95 = (float(v) for v in np.quantile(s, [0.05, 0.5, 0.95]))
        frac = (q95 - q05) / (hi - lo)
        entry = {"estimate": q50, "interval_90": [q05, q95], "width_90": q95 - q05, "mean": float(s.mean()),
                 "sd": float(s.std()), "bounds": [lo, hi], "width_fraction_of_bounds": frac}
        flat = False
        if prof is not None:
            p = prof[i]
            entry["profile_range"] = float(np.max(p) - np.min(p))
            entry["profile_argmin"] = float(axes[i][int(np.argmin(p))])
            # the profile never rises by the 90 % chi-square(1) quantile: the data cannot bound it on either side
            flat = entry["profile_range"] < 2.7055
        entry["identifiable"] = bool(not (flat or frac > max_fraction))
        reasons = []
        if flat:
            reasons.append("flat misfit profile over the bounds")
        if frac > max_fraction:
            reasons.append(f"90 % interval spans {100 * frac:.0f} % of the bounds")
        entry["identifiability_reason"] = "; ".join(reasons) if reasons else "bounded by the data"
        out[name] = entry
    return out


def fd_jacobian(f: Callable[[np.ndarray], np.ndarray], theta: np.ndarray, step: np.ndarray, lo=None, hi=None
                ) -> np.ndarray:
    """Central differences of f (vector-valued) at theta, one-sided at a bound: J (m, d)."""
    theta = np.asarray(theta, float)
    cols = []
    for i in range(theta.size):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += step[i]
        tm[i] -= step[i]
        if hi is not None:
            tp[i] = min(tp[i], hi[i])
        if lo is not None:
            tm[i] = max(tm[i], lo[i])
        cols.append((f(tp) - f(tm)) / (tp[i] - tm[i]))
    return np.stack(cols, axis=1)


def fd_points(theta: np.ndarray, step: np.ndarray, lo, hi) -> list:
    """The angle sets fd_jacobian evaluates (plus, minus per parameter), for a batch solve."""
    pts = []
    for i in range(len(theta)):
        tp, tm = np.array(theta, float), np.array(theta, float)
        tp[i] = min(tp[i] + step[i], hi[i])
        tm[i] = max(tm[i] - step[i], lo[i])
        pts += [tp, tm]
    return pts


def jacobian_from_points(values: list, pts: list) -> np.ndarray:
    cols = []
    for i in range(len(pts) // 2):
        cols.append((values[2 * i] - values[2 * i + 1]) / (pts[2 * i][i] - pts[2 * i + 1][i]))
    return np.stack(cols, axis=1)


def cramer_rao(J: np.ndarray, sigma: float | np.ndarray) -> dict:
    """Cramer-Rao bound of unbiased estimates from data y = f(theta) + N(0, sigma^2): cov >= (J^T J / sigma^2)^-1.
    J (m, d) in data units per parameter unit; sigma a scalar or a per-value array. Returns the covariance, the
    standard deviations and the matching 90 % interval widths (2 x 1.645 sd), and the widths of each parameter
    alone (the others known: 2 x 1.645 / sqrt(F_ii)); sigma = 0 gives 0."""
    J = np.atleast_2d(np.asarray(J, float))
    s = np.broadcast_to(np.asarray(sigma, float), (J.shape[0],))
    if np.all(s == 0):
        d = J.shape[1]
        return {"cov": np.zeros((d, d)), "sd": np.zeros(d), "width_90": np.zeros(d),
                "width_90_conditional": np.zeros(d)}
    Jw = J / s[:, None]
    F = Jw.T @ Jw
    with np.errstate(divide="ignore"):
        cond = 2.0 * Z90 / np.sqrt(np.diag(F))  # each parameter alone, the others known
    try:
        cov = np.linalg.inv(F)
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) < 0):
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:  # a parameter the data do not see: an unbounded variance
        cov = np.full_like(F, np.inf)
    sd = np.sqrt(np.diag(cov))
    return {"cov": cov, "sd": sd, "width_90": 2.0 * Z90 * sd, "width_90_conditional": cond}


def sobol_indices(f: Callable[[np.ndarray], np.ndarray], names: Sequence[str], lo, hi, n: int, seed: int) -> dict:
    """First-order and total Sobol indices (SALib, Saltelli sampling) of a vector function f (b, q), each output
    weighted by its variance over the sample (so components the data barely vary count little)."""
    if len(names) == 1:
        return {names[0]: {"S1": 1.0, "ST": 1.0}}
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    problem = {"num_vars": len(names), "names": list(names), "bounds": [[a, b] for a, b in zip(lo, hi)]}
    X = sobol_sample.sample(problem, n, calc_second_order=False, seed=seed)
    Y = np.atleast_2d(f(X))
    if Y.shape[0] != len(X):
        Y = Y.T
    w = Y.var(axis=0)
    S1 = np.zeros(len(names))
    ST = np.zeros(len(names))
    used = 0.0
    for q in range(Y.shape[1]):
        if w[q] <= 0 or not math.isfinite(w[q]):
            continue
        r = sobol_analyze.analyze(problem, Y[:, q], calc_second_order=False, print_to_console=False, seed=seed)
        S1 += w[q] * np.nan_to_num(r["S1"])
        ST += w[q] * np.nan_to_num(r["ST"])
        used += w[q]
    if used > 0:
        S1, ST = S1 / used, ST / used
    return {nm: {"S1": float(a), "ST": float(b)} for nm, a, b in zip(names, S1, ST)}


def gauss_newton(solve, obs_w, extract_w, theta0, lo, hi, step: float, max_iter: int = 4, tol: float = 0.1) -> dict:
    """Gauss-Newton on a forward map. solve(list of angle arrays) -> runs; extract_w(run) -> whitened values
    (values / scale / noise); obs_w: whitened observations. Returns the last iterate, its covariance (J^T J)^-1,
    the iterations and solves made, the misfit per value at the start and the end, whether it converged, and the
    map's own reading errors: at every step's solve, the offset a linear model with J reads from the map's change
    since the start, minus the step made (zero for a map that is linear at the steps' scale), and their mean outer
    product `remainder_cov` (angles^2; a model error of the linearisation, from the run's own solves)."""
    theta = np.asarray(theta0, float)
    fd = fd_points(theta, np.full(theta.size, step), lo, hi)
    runs = solve([theta] + fd)
    f = extract_w(runs[0])
    theta_start, f_start = theta.copy(), f
    J = jacobian_from_points([extract_w(r) for r in runs[1:]], fd)
    cov = np.linalg.inv(J.T @ J)
    sd = np.sqrt(np.diag(cov))
    chi2 = float(np.sum((obs_w - f) ** 2))
    start, solves, it, converged = chi2, len(runs), 0, False
    reads: list = []
    while it < max_iter:
        d = cov @ (J.T @ (obs_w - f))
        if np.all(np.abs(d) < tol * sd):
            converged = True
            break
        for _ in range(2):  # the step, then half of it if the misfit rose
            cand = np.clip(theta + d, lo, hi)
            fc = extract_w(solve([cand])[0])
            solves += 1
            reads.append(cov @ (J.T @ (fc - f_start - J @ (cand - theta_start))))
            chi2c = float(np.sum((obs_w - fc) ** 2))
            if chi2c <= chi2:
                break
            d = d / 2
        it += 1
        if chi2c > chi2:
            break  # no descent along the Gauss-Newton direction: the map is not what J says at this scale
        theta, f, chi2 = cand, fc, chi2c
    R = np.array(reads).reshape(-1, theta.size)
    remainder_cov = R.T @ R / len(R) if len(R) else np.zeros((theta.size, theta.size))
    return {"theta": theta, "cov": cov, "sd": sd, "iterations": it, "solves": solves,
            "chi2_per_value_start": start / obs_w.size, "chi2_per_value_end": chi2 / obs_w.size,
            "converged": converged, "reading_errors": R.tolist(), "remainder_cov": remainder_cov}


def laplace_summary(theta: np.ndarray, cov: np.ndarray, names, bounds: dict, seed: int, n: int = 20000,
                    max_fraction: float = 0.6) -> tuple:
    """The Laplace posterior N(theta, cov) truncated to the bounds: per angle its median (the estimate) and 5-95 %
    interval in the calibration's summary layout (identifiable: the interval spans < max_fraction of the bounds),
    and the samples."""
    rng = np.random.default_rng(seed)
    s = rng.multivariate_normal(theta, cov, size=n)
    lo = np.array([bounds[p][0] for p in names])
    hi = np.array([bounds[p][1] for p in names])
    inside = np.all((s >= lo) & (s <= hi), axis=1)
    s = s[inside] if inside.sum() > n // 100 else np.clip(s, lo, hi)
    out = {}
    for i, p in enumerate(names):
        q05, q50, q95 = (float(v) for v in np.quantile(s[:, i], [0.05, 0.5, 0.95]))
        frac = (q95 - q05) / (bounds[p][1] - bounds[p][0])
        out[p] = {"estimate": q50, "interval_90": [q05, q95], "width_90": q95 - q05, "mean": float(s[:, i].mean()),
                  "sd": float(s[:, i].std()), "bounds": list(bounds[p]), "width_fraction_of_bounds": frac,
                  "identifiable": bool(frac < max_fraction),
                  "identifiability_reason": "bounded by the data" if frac < max_fraction else
                  f"90 % interval spans {100 * frac:.0f} % of the bounds"}
    return out, s
