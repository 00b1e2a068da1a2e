"""The benchmark collectors' own arithmetic (benchmarks/ is run from the repository root, as its modules say)."""
import numpy as np
import pytest

from benchmarks.collect_lagrangian import FILM_BEYOND_X_M, film_row
from benchmarks.collect_seeds import sheet_diagnostics


def test_film_row_counts_the_mass_below_the_threshold_and_beyond_x():
    """Two snapshots on a 4 x 2 grid: known shares of the mass below the wet threshold and downslope of x = 0.3 m."""
    x, t, threshold = np.array([0.0, 0.1, 0.35, 0.5]), np.array([0.1, 0.95]), 0.004
    h = np.zeros((2, 4, 2))
    h[0, 0] = [0.010, 0.010]  # all wet at 0.1 s
    h[1, 0] = [0.010, 0.002]  # at t_max: 0.002 of 0.016 below the threshold...
    h[1, 2] = [0.003, 0.001]  # ...and 0.004 more, all of it beyond x = 0.3 m
    row = film_row("synthetic", h, x, t, threshold)
    assert FILM_BEYOND_X_M == 0.3
    assert row["source"] == "synthetic"
    assert row["sheet_mass_share_0.1s"] == pytest.approx(0.0)
    assert row["sheet_mass_share_final"] == pytest.approx(0.006 / 0.016)
    assert row["mass_share_beyond_x_0.3m_final"] == pytest.approx(0.004 / 0.016)
    # the snapshot nearest each asked time: 0.2 s and 0.35 s both fall on the first here
    assert row["sheet_mass_share_0.2s"] == row["sheet_mass_share_0.35s"] == pytest.approx(0.0)


def test_sheet_diagnostics_area_share_counts_cells_over_one_millimetre():
    h = np.array([[[0.002, 0.0005], [0.0, 0.0]]])
    out = sheet_diagnostics(h, np.array([0.1]), 0.001)
    assert out["area_share_over_1mm_final"] == pytest.approx(0.25)
    assert out["sheet_mass_share_final"] == pytest.approx(0.0005 / 0.0025)
