"""Training-step time of each derivative strategy (per_flux | jacobian | forward), same device, same run.

One step = residuals at N collocation points + mean-square loss + backward. Writes
results/derivatives/derivatives.csv (and its manifest). Usage: python -m benchmarks.derivatives [--points-1d 20000] [--points-2d 10000]
"""
from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import pandas as pd
import torch

from avalanche_pinn.models import derivatives
from avalanche_pinn.models.mlp import MLP
from avalanche_pinn.physics.sh2d import Constants2D
from avalanche_pinn.provenance import machine
from avalanche_pinn.scenes.sh1d import SimilarityScene1D

from benchmarks.study import invocation, record, study_dir  # noqa: E402


def scene_1d() -> SimilarityScene1D:
    return SimilarityScene1D("sh1d_coupled", "coupled", math.radians(35), math.radians(30),
                             2.93 / (4 * math.cos(math.radians(35))), -8.0, 10.0, 4.0)


def time_steps(step, repeats: int, device: torch.device) -> float:
    for _ in range(2):  # warm-up
        step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    started = time.perf_counter()
    for _ in range(repeats):
        step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return (time.perf_counter() - started) / repeats


def problems(points_1d: int, points_2d: int, device: torch.device):
    """The timed problems, {dimension: (network, collocation points)}, and loss_of(dim, net, coords, strategy): the
    paper's 5 x 64 network on the coupled 1D scene and on a C4-like 2D scene (seeded: the same in every mode)."""
    torch.manual_seed(0)
    sc = scene_1d()
    c1 = sc.constants()
    c2 = Constants2D(9.81 * math.sin(math.radians(15)), 0.0, 9.81 * math.cos(math.radians(15)),
                     math.tan(math.radians(28)), math.sin(math.radians(24)))
    net1 = MLP(sc.lower, sc.upper, sc.outputs, 64, 5).to(device)
    x1 = (torch.rand(points_1d, 2, device=device) * torch.tensor([18.0, 4.0], device=device)
          + torch.tensor([-8.0, 0.0], device=device))
    net2 = MLP((-0.4, -0.4, 0.0), (0.8, 0.4, 0.95), ("h", "u", "v"), 64, 5, "softplus").to(device)
    x2 = (torch.rand(points_2d, 3, device=device) * torch.tensor([1.2, 0.8, 0.95], device=device)
          + torch.tensor([-0.4, -0.4, 0.0], device=device))

    def loss_of(dim, net, coords, strategy):
        res = (derivatives.residuals_1d(net, sc, c1, coords, strategy) if dim == 1
               else derivatives.residuals_2d(net, c2, coords, strategy))
        return sum(r.square().mean() for r in res.values())

    return {1: (net1, x1), 2: (net2, x2)}, loss_of


def with_machine(frame: pd.DataFrame, device: torch.device) -> pd.DataFrame:
    """The device (CPU model or GPU) and thread count on every row."""
    info = machine()
    frame["device"] = info.get("gpu", info["cpu"]) if device.type == "cuda" else info["cpu"]
    frame["threads"] = torch.get_num_threads()
    return frame


def run(points_1d: int, points_2d: int, repeats: int, device: torch.device,
        compile_modes: tuple[str, ...] = ("default",)) -> pd.DataFrame:
    rows = []
    cases, loss_of = problems(points_1d, points_2d, device)

    for strategy in derivatives.STRATEGIES:
        for dim, (net, coords) in cases.items():
            def step():
                net.zero_grad(set_to_none=True)
                loss_of(dim, net, coords, strategy).backward()
            seconds = time_steps(step, repeats, device)
            rows.append({"dimension": dim, "strategy": strategy, "points": len(coords), "step_ms": 1000 * seconds})
            print(f"{dim}D {strategy:9s} {len(coords):6d} points: {1000 * seconds:8.2f} ms/step", flush=True)
    # torch.compile of the forward-tangent loss (the reverse paths' double backward does not compile)
    for mode, (dim, (net, coords)) in ((m, case) for m in compile_modes for case in cases.items()):
        torch._dynamo.reset()
        compiled = torch.compile(loss_of, mode=None if mode == "default" else mode)
        label = "forward+compile" if mode == "default" else f"forward+compile[{mode}]"
        def step():
            net.zero_grad(set_to_none=True)
            compiled(dim, net, coords, "forward").backward()
        try:
            started = time.perf_counter()
            step()  # compiles
            compile_s = time.perf_counter() - started
            seconds = time_steps(step, repeats, device)
        except Exception as err:  # noqa: BLE001 - a platform without a working compiler: reported, not fatal
            print(f"{dim}D {label} failed: {type(err).__name__}: {err}"[:200], flush=True)
            continue
        rows.append({"dimension": dim, "strategy": label, "points": len(coords), "step_ms": 1000 * seconds,
                     "compile_s": compile_s})
        print(f"{dim}D {label} {len(coords):6d} points: {1000 * seconds:8.2f} ms/step "
              f"(compiled in {compile_s:.1f} s)", flush=True)
    frame = pd.DataFrame(rows)
    for dim in (1, 2):
        base = frame.loc[(frame.dimension == dim) & (frame.strategy == "per_flux"), "step_ms"].iloc[0]
        frame.loc[frame.dimension == dim, "speedup_vs_per_flux"] = base / frame.loc[frame.dimension == dim, "step_ms"]
    return with_machine(frame, device)


def run_interleaved(points_1d: int, points_2d: int, repeats: int, rounds: int, device: torch.device) -> pd.DataFrame:
    """Every strategy (and forward+compile) timed in alternating rounds within one process: round r times `repeats`
    steps of each in turn, so a slow spell of the machine hits all of them alike. One row per dimension and strategy:
    the median over rounds, and the median / min / max over rounds of the per-round ratio per_flux / strategy (the
    ratio of timings taken seconds apart, which is what a same-run speed-up claim needs)."""
    cases, loss_of = problems(points_1d, points_2d, device)
    steps = {}
    for dim, (net, coords) in cases.items():
        for strategy in (*derivatives.STRATEGIES, "forward+compile"):
            fn = torch.compile(loss_of) if strategy == "forward+compile" else loss_of
            name = "forward" if strategy == "forward+compile" else strategy

            def step(fn=fn, net=net, coords=coords, name=name, dim=dim):
                net.zero_grad(set_to_none=True)
                fn(dim, net, coords, name).backward()
            step()  # compiles where it applies
            steps[(dim, strategy)] = step
    times = {key: [] for key in steps}
    for _ in range(rounds):
        for key, step in steps.items():
            times[key].append(time_steps(step, repeats, device))
    rows = []
    for (dim, strategy), seconds in times.items():
        base = torch.tensor(times[(dim, "per_flux")])
        ratio = base / torch.tensor(seconds)
        rows.append({"dimension": dim, "strategy": strategy, "points": len(cases[dim][1]),
                     "step_ms_median": 1000 * statistics.median(seconds),
                     "speedup_vs_per_flux_median": statistics.median(ratio.tolist()), "speedup_min": float(ratio.min()),
                     "speedup_max": float(ratio.max()), "rounds": rounds, "repeats": repeats})
    frame = pd.DataFrame(rows)
    return with_machine(frame, device)


def run_profile(points_1d: int, repeats: int, device: torch.device) -> pd.DataFrame:
    """Where a 1D training step's time goes (torch.profiler, self time per op, averaged over `repeats` steps) for
    per_flux and forward+compile: matrix products (mm, addmm) against the rest (fused elementwise kernels, copies)."""
    from torch.profiler import ProfilerActivity, profile

    cases, loss_of = problems(points_1d, 1000, device)
    net, coords = cases[1]
    rows = []
    for label in ("per_flux", "forward+compile"):
        fn = torch.compile(loss_of) if label == "forward+compile" else loss_of
        strategy = "forward" if label == "forward+compile" else label

        def step():
            net.zero_grad(set_to_none=True)
            fn(1, net, coords, strategy).backward()
        time_steps(step, 2, device)  # compiles, warms up
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(repeats):
                step()
        events = [e for e in prof.key_averages() if e.self_cpu_time_total > 0]
        total = sum(e.self_cpu_time_total for e in events)
        for e in sorted(events, key=lambda e: -e.self_cpu_time_total)[:12]:
            rows.append({"strategy": label, "op": e.key[:60], "calls_per_step": e.count / repeats,
                         "self_ms_per_step": e.self_cpu_time_total / 1000 / repeats,
                         "share": e.self_cpu_time_total / total, "points": points_1d})
        matmul = sum(e.self_cpu_time_total for e in events if e.key in ("aten::mm", "aten::addmm", "aten::bmm"))
        print(f"1D {label}: {total / 1000 / repeats:.1f} ms/step profiled, matrix products "
              f"{matmul / 1000 / repeats:.1f} ms ({matmul / total:.0%})", flush=True)
    return with_machine(pd.DataFrame(rows), device)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points-1d", type=int, default=20000)
    parser.add_argument("--points-2d", type=int, default=10000)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--gpu", action="store_true")
    parser.add_argument("--compile-modes", nargs="+", default=["default"],
                        help="torch.compile modes to time (e.g. default max-autotune-no-cudagraphs); other than the "
                             "default alone, the table goes to derivatives_compile_modes[_gpu].csv")
    parser.add_argument("--interleave", type=int, default=0, metavar="ROUNDS",
                        help="time the strategies in ROUNDS alternating rounds of --repeats steps each and report "
                             "per-round speed-ups (derivatives_interleaved[_gpu].csv)")
    parser.add_argument("--profile", action="store_true",
                        help="profile the 1D per_flux and forward+compile steps by op (derivatives_profile_1d.csv)")
    args = parser.parse_args()
    device = torch.device("cuda" if args.gpu else "cpu")
    suffix = "_gpu" if args.gpu else ""
    if args.profile:
        frame = run_profile(args.points_1d, args.repeats, device)
        write(frame, f"derivatives_profile_1d{suffix}", frame.drop(columns=["device", "threads"]).round(3))
    elif args.interleave:
        write(run_interleaved(args.points_1d, args.points_2d, args.repeats, args.interleave, device),
              f"derivatives_interleaved{suffix}")
    else:
        stem = "derivatives" if args.compile_modes == ["default"] else "derivatives_compile_modes"
        write(run(args.points_1d, args.points_2d, args.repeats, device, tuple(args.compile_modes)), stem + suffix)


def write(frame: pd.DataFrame, stem: str, shown: pd.DataFrame | None = None) -> None:
    """results/derivatives/<stem>.csv (recorded in its manifest), and the table on stdout."""
    out = study_dir("derivatives") / f"{stem}.csv"
    frame.to_csv(out, index=False)
    info = machine()
    record(out, stem, invocation("benchmarks.derivatives"), f"{info['cpu']}, {info['torch_threads']} torch threads")
    print((frame if shown is None else shown).to_string(index=False))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
