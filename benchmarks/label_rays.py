"""Where a finished Lagrangian run's columns go: for labels on three rays of the pile (downslope +x, upslope -x,
cross-slope +y) at initial radii 0-1.3 R0, their distance from the pile's centre, depth h0/J, speed and momentum
residual (in g) at a few times; and the reference's depth and downslope velocity along the centreline y = y_c at the
same times. Shows how the map stretches the pile (uniformly, or into a front). Usage (from the repository root;
prints tables, writes nothing):

    python -m benchmarks.label_rays outputs/c4/<run> [--times 0.01 0.05 0.1 0.2 0.3 0.5 0.95]
"""
import argparse
import math

import pandas as pd
import torch

from avalanche_pinn.pipeline import load_run
from avalanche_pinn.reference.api import load_or_compute

RADII = (0.0, 0.2, 0.4, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2, 1.3)  # x R0
RAYS = {"+x (downslope)": 0.0, "-x (upslope)": math.pi, "+y (cross-slope)": math.pi / 2}


def rays(module, times: list[float]) -> pd.DataFrame:
    """The table for a Lagrangian run's module (pipeline.load_run)."""
    net = module.scored_net.eval()
    sc = net.scene
    r0 = torch.tensor(RADII, dtype=torch.float32) * sc.R0
    rows = []
    for ray, angle in RAYS.items():
        X, Y = sc.x_c + r0 * math.cos(angle), sc.y_c + r0 * math.sin(angle)
        h0 = net.initial_depth(X, Y)[0]
        for t in times:
            coords = torch.stack([X, Y, torch.full_like(X, t)], 1)
            residuals, jet = net.residuals_and_jet(coords, module.constants)
            (x_X, y_X), (x_Y, y_Y) = jet.d[0].T, jet.d[1].T
            jac = (x_X * y_Y - x_Y * y_X).clamp_min(net.jacobian_floor)
            distance = (jet.value - torch.tensor([sc.x_c, sc.y_c])).norm(dim=1)
            for k, radius in enumerate(RADII):
                rows.append({"ray": ray, "t_s": t, "label_r_R0": radius, "distance_m": float(distance[k]),
                             "h_mm": 1e3 * float(h0[k] / jac[k]), "speed_m_s": float(jet.d[2][k].norm()),
                             "residual_g": float(math.hypot(residuals["x_momentum"][k], residuals["y_momentum"][k]))})
    return pd.DataFrame(rows)


def reference_centreline(ref, scene, times: list[float], spacing: float = 0.04) -> pd.DataFrame:
    """The reference's h (mm) and u (m/s) on y = y_c every `spacing` m where it is wet, at the snapshots nearest `times`."""
    j = int(abs(ref.y - scene.y_c).argmin())
    step = max(1, round(spacing / float(ref.x[1] - ref.x[0])))
    rows = []
    for t in times:
        k = int(abs(ref.t - t).argmin())
        for i in range(0, len(ref.x), step):
            if ref.h[k, i, j] > scene.wet_threshold / 10:
                rows.append({"t_s": float(ref.t[k]), "x_m": round(float(ref.x[i]), 3), "h_mm": 1e3 * float(ref.h[k, i, j]),
                             "u_m_s": float(ref.u[k, i, j])})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--times", type=float, nargs="+", default=[0.01, 0.05, 0.1, 0.2, 0.3, 0.5, 0.95])
    a = ap.parse_args()
    torch.set_num_threads(1)
    cfg, module, _ = load_run(a.run)
    if not hasattr(module.net, "labels"):
        raise SystemExit(f"{a.run}: not a Lagrangian run (model.frame={cfg.model.get('frame', 'eulerian')})")
    with torch.no_grad():
        frame = rays(module, a.times)
    pd.set_option("display.width", 200)
    for ray, part in frame.groupby("ray", sort=False):
        print(ray)
        print(part.drop(columns="ray").pivot(index="t_s", columns="label_r_R0", values=["speed_m_s"]).round(2).to_string())
        print(part.drop(columns="ray").pivot(index="t_s", columns="label_r_R0", values=["residual_g"]).round(2).to_string())
        print(part.drop(columns="ray").pivot(index="t_s", columns="label_r_R0", values=["distance_m", "h_mm"]).round(3).to_string())
    print("reference, centreline (where h > H0 / 500)")
    ref = load_or_compute(module.scene, cfg.reference)
    print(reference_centreline(ref, module.scene, a.times).pivot(index="t_s", columns="x_m", values=["u_m_s"]).round(2).to_string())


if __name__ == "__main__":
    main()
