"""Every figure type rendered on small hand-made arrays (Agg): axis labels carry units, legends sit outside the axes
and cover no data, the u profile shades the dry region and takes its limits from the wet one, the contour fill
starts at the footprint threshold."""
import re
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.contour import ContourSet  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from avalanche_pinn.evaluation import figures, figures2d  # noqa: E402

UNIT = re.compile(r"\((?:[^()]*[A-Za-z%²³–][^()]*)\)")  # "(m)", "(mm, left)", "(non-dim.)", "(%)", "(m²)"


def shared_label(ax, panels, axis: str) -> str:
    """ax's x or y label, else that of an axes sharing the axis with it (a shared grid labels its outer axes only)."""
    own = getattr(ax, f"get_{axis}label")()
    if own:
        return own
    group = getattr(ax, f"get_shared_{axis}_axes")()
    return next((getattr(a, f"get_{axis}label")() for a in panels
                 if getattr(a, f"get_{axis}label")() and group.joined(a, ax)), "")


def check_labels(fig) -> None:
    """Every visible axes has non-empty x and y labels with a unit in parentheses (shared axes: its row/column)."""
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>" and a.get_visible()]
    for ax in panels:
        for label in (shared_label(ax, panels, "x"), shared_label(ax, panels, "y")):
            assert label.strip(), f"the axes titled {ax.get_title()!r} has no label"
            assert UNIT.search(label), f"no unit in {label!r}"


def check_legends_outside(fig) -> None:
    """Every legend is the figure's, and its box overlaps no axes' box (nor the title): it can hide no data."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert fig.legends, "the figure has no legend"
    for ax in fig.axes:
        assert ax.get_legend() is None, "a legend inside an axes"
    for legend in fig.legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            if ax.get_visible() and ax.get_label() != "<colorbar>":
                assert not box.overlaps(ax.get_window_extent(renderer)), "the legend overlaps an axes"
        if fig._suptitle is not None:
            assert not box.overlaps(fig._suptitle.get_window_extent(renderer)), "the legend overlaps the title"
        assert legend.get_texts() and all(t.get_text() for t in legend.get_texts())


def legend_texts(fig) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


@pytest.fixture
def fields_1d():
    """A parabolic pile h = (1 - x^2)_+ and u = x on its support, 0 outside; the 'PINN' swings to +-2 when dry."""
    x = np.linspace(-3.0, 3.0, 121)
    t = np.linspace(0.0, 1.0, 11)
    h = np.clip(1 - x**2, 0, None)[None, :] * np.ones((len(t), 1))
    wet = h > 0
    u_exact = np.where(wet, x[None, :] * np.ones((len(t), 1)), 0.0)
    u_pinn = np.where(wet, u_exact + 0.01, 2.0 * np.sign(x)[None, :])
    return {"x": x, "t": t, "h": h + 0.01, "h_exact": h, "u": u_pinn, "u_exact": u_exact}


def test_u_profile_shades_the_dry_region_and_takes_its_limits_from_the_wet_one(fields_1d):
    f = fields_1d
    fig = figures.profiles_1d(f, f["x"], f["t"], [0.0, 0.5, 1.0], "u", "pile: u")
    check_labels(fig)
    check_legends_outside(fig)
    assert "dry (exact h = 0): u not scored" in legend_texts(fig)
    ax = fig.axes[0]
    bands = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bands) == 2  # x < -1 and x > 1
    lo, hi = ax.get_ylim()
    assert -1.2 < lo < -1.0 and 1.0 < hi < 1.2  # the wet region's u in [-1, 1] (+0.01); the dry +-2 is off the axes
    assert "not scored" in fig._suptitle.get_text()
    figures.close(fig)


def test_h_profile_is_not_shaded(fields_1d):
    f = fields_1d
    fig = figures.profiles_1d(f, f["x"], f["t"], [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], "h", "pile: h")
    check_labels(fig)
    check_legends_outside(fig)
    assert not fig.axes[0].patches and legend_texts(fig) == ["exact", "PINN"]
    figures.close(fig)


def test_rmse_vs_time_plots_the_wet_region_u_error_not_the_whole_grid_one():
    t = np.linspace(0, 1, 11)
    series = {"rmse_h": np.full(11, 1e-3), "rmse_u": np.full(11, 0.5), "rmse_u_wet": np.full(11, 2e-3)}
    fig = figures.rmse_vs_time(t, series)
    check_labels(fig)
    check_legends_outside(fig)
    plotted = sorted(float(line.get_ydata()[0]) for line in fig.axes[0].get_lines())
    assert plotted == [1e-3, 2e-3]  # the whole-grid 0.5 is left out
    assert any("wet region" in text and "2.00e-03" in text for text in legend_texts(fig))
    figures.close(fig)


def test_loss_history_draws_the_total_on_top_and_marks_the_switch():
    steps = np.arange(0, 200, 10)
    history = pd.DataFrame({"step": steps, "stage": np.where(steps < 120, "adam", "lbfgs"),
                            "loss": 1.0 / (1 + steps), "loss_pde": 0.9 / (1 + steps), "loss_ic": 0.1 / (1 + steps),
                            "lr": 1e-3})
    fig = figures.loss_history(history)
    check_labels(fig)
    check_legends_outside(fig)
    ax = fig.axes[0]
    assert ax.get_xlabel().startswith("optimiser step") and "epoch" not in ax.get_xlabel()
    total = next(line for line in ax.get_lines() if line.get_label() == "total (weighted sum)")
    assert total.get_zorder() > max(line.get_zorder() for line in ax.get_lines() if line is not total)
    assert "Adam -> L-BFGS (step 120)" in legend_texts(fig)
    assert not any("lr" in text for text in legend_texts(fig))
    figures.close(fig)
    adam_only = figures.loss_history(history.assign(stage="adam"))
    assert not any("L-BFGS" in text for text in legend_texts(adam_only))
    figures.close(adam_only)


def test_weight_histogram_labels():
    fig = figures.weight_histogram(np.random.default_rng(0).normal(size=500))
    check_labels(fig)
    figures.close(fig)


# ------------------------------------------------------------------------------------------------------------ 2D
H0 = 0.215


@pytest.fixture
def run_2d():
    """A C4-like pile (H0 = 0.215 m) spreading downslope on a 1.2 m x 0.8 m grid; the 'PINN' a little wider, with a
    1 mm film everywhere (below the footprint threshold 4.3 mm, above the paper's 0.5 mm display cutoff)."""
    x, y, t = np.linspace(-0.4, 0.8, 49), np.linspace(-0.4, 0.4, 33), np.array([0.0, 0.23, 0.47, 0.95])
    xx, yy = np.meshgrid(x, y, indexing="ij")

    def pile(k, widen=1.0):
        r = 0.05 * (1 + 3 * t[k]) * widen
        return H0 / (1 + 3 * t[k]) ** 2 * np.clip(1 - ((xx - 0.3 * t[k]) ** 2 + yy**2) / r**2, 0, None)

    h_ref = np.stack([pile(k) for k in range(len(t))])
    h_pinn = np.stack([pile(k, 1.1) for k in range(len(t))]) + 0.001
    zeros = np.zeros_like(h_ref)
    ref = SimpleNamespace(x=x, y=y, t=t, h=h_ref, u=zeros, v=zeros)
    pred = {"h": h_pinn, "u": zeros, "v": zeros}
    scene = SimpleNamespace(H0=H0, wet_threshold=H0 / 50, x_c=0.0, y_c=0.0, profile_times=list(t),
                            contour_times=list(t))
    n = len(t)
    series = {"t": t, "rmse_h_m": np.linspace(0.0, 0.006, n), "iou": np.linspace(1.0, 0.7, n),
              "volume_ratio": np.linspace(1.0, 0.98, n)}
    for key, values in {"h_max": h_ref.max(axis=(1, 2)), "mean_speed": np.linspace(0, 1, n),
                        "centroid_x": 0.3 * t, "volume": np.full(n, 0.0034), "wetted_area": np.linspace(0.008, 0.05, n)}.items():
        series[key], series[f"{key}_ref"] = values * 1.05, values
    observations = np.array([[0.1, 0.0, 0.95, 0.01], [0.0, 0.05, 0.95, 0.012]])
    return scene, ref, pred, series, observations


@pytest.mark.parametrize("threshold, expected", [(None, H0 / 50), (0.002, 0.002)])
def test_contours_start_at_the_footprint_threshold(run_2d, threshold, expected):
    scene, ref, pred, _, _ = run_2d
    kwargs = {} if threshold is None else {"threshold": threshold}
    fig = figures2d.contours(scene, ref, pred, **kwargs)
    check_labels(fig)
    check_legends_outside(fig)
    filled = [c for ax in fig.axes for c in ax.collections if isinstance(c, ContourSet) and c.filled]
    assert len(filled) == 8  # 2 rows x 4 times
    assert all(c.levels[0] == pytest.approx(expected) for c in filled)
    assert f"{1000 * expected:.1f} mm" in fig._suptitle.get_text()
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert {ax.get_xlabel() for ax in panels[4:]} == {"x (m)"} and {ax.get_ylabel() for ax in panels[::4]} == {"y (m)"}
    # panels big enough: each at least 3 inches wide on the page
    fig.canvas.draw()
    assert min(ax.get_window_extent().width / fig.dpi for ax in panels) > 3.0
    # no colliding ticks: the tick labels along each axis are disjoint boxes
    renderer = fig.canvas.get_renderer()
    for ax in panels:
        boxes = [lab.get_window_extent(renderer) for lab in ax.get_xticklabels() if lab.get_text() and lab.get_visible()]
        assert all(not a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    figures.close(fig)


def test_footprint_threshold_defaults_to_h0_over_50():
    assert figures2d.footprint_threshold(SimpleNamespace(H0=0.215)) == pytest.approx(0.0043)
    assert figures2d.footprint_threshold(SimpleNamespace(H0=0.215, wet_threshold=0.003)) == 0.003
    assert figures2d.footprint_threshold(SimpleNamespace(H0=0.215), 0.001) == 0.001


def test_every_2d_figure_has_units_and_an_outside_legend(run_2d):
    scene, ref, pred, series, observations = run_2d
    history = pd.DataFrame({"step": [0, 10, 20], "stage": ["adam", "adam", "lbfgs"], "loss": [1.0, 0.5, 0.2],
                            "loss_pde": [0.5, 0.3, 0.1], "loss_data": [0.4, 0.1, 0.05]})
    names = []
    for name, fig in figures2d.all_figures(scene, ref, pred, series, observations, history):
        names.append(name)
        check_labels(fig)
        check_legends_outside(fig)
        figures.close(fig)
    assert names == ["profiles", "contours", "footprint", "diagnostics", "error_vs_time", "loss_history"]
    fraction = (ref.h > scene.wet_threshold).astype(float) * 0.6
    fig = figures2d.wet_fraction(scene, ref, fraction, 5)
    check_labels(fig)
    check_legends_outside(fig)
    figures.close(fig)


def test_error_vs_time_legend_names_both_axes(run_2d):
    fig = figures2d.error_vs_time(run_2d[3])
    check_legends_outside(fig)
    texts = legend_texts(fig)
    assert len(texts) == 3 and any("left" in t for t in texts) and any("right" in t for t in texts)
    figures.close(fig)


def test_profiles_mark_the_footprint_threshold(run_2d):
    scene, ref, pred, _, observations = run_2d
    fig = figures2d.profiles(scene, ref, pred, observations)
    assert "footprint threshold H0/50 = 4.3 mm" in legend_texts(fig) and "observations" in legend_texts(fig)
    figures.close(fig)


def test_a_footprint_covering_the_whole_domain_is_still_outlined(run_2d):
    scene, ref, pred, _, _ = run_2d
    everywhere = {**pred, "h": np.full_like(pred["h"], 0.05)}  # an untrained PINN: wet on every cell
    fig = figures2d.footprint(scene, ref, everywhere, (0.96, 0.05))
    check_labels(fig)
    check_legends_outside(fig)
    ax = fig.axes[0]
    outlines = [c for c in ax.collections if isinstance(c, ContourSet)]
    assert len(outlines) == 2 and all(any(len(p.vertices) for p in c.get_paths()) for c in outlines)
    x0, x1 = ax.get_xlim()
    assert x0 < ref.x[0] and x1 > ref.x[-1]  # the outline along the domain's edge is in view
    figures.close(fig)
