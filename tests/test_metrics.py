"""Metrics on hand-computed cases."""
import numpy as np

from avalanche_pinn.evaluation import metrics
from avalanche_pinn.evaluation.evaluate1d import error_metrics


def test_rmse_over_space_hand_computed():
    pred = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    true = np.array([[1.0, 2.0, 5.0], [3.0, 4.0, 0.0]])
    np.testing.assert_allclose(metrics.rmse_over_space(pred, true), [np.sqrt(4 / 3), np.sqrt(25 / 3)])
    mask = np.array([[False, False, True], [True, False, False]])
    np.testing.assert_allclose(metrics.rmse_over_space(pred, true, mask), [2.0, 3.0])
    empty = np.zeros_like(mask)
    assert np.isnan(metrics.rmse_over_space(pred, true, empty)).all()


def test_time_mean_skips_undefined_times():
    assert metrics.time_mean(np.array([1.0, np.nan, 3.0])) == 2.0


def test_iou_of_two_known_discs():
    n = 801
    x = np.linspace(-2, 2, n)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    a = (xx**2 + yy**2) < 1
    b = ((xx - 1) ** 2 + yy**2) < 1
    # lens area of two unit discs at distance 1: 2 acos(1/2) - (1/2) sqrt(3)
    lens = 2 * np.arccos(0.5) - 0.5 * np.sqrt(3)
    expected = lens / (2 * np.pi - lens)
    assert abs(metrics.iou(a[None], b[None])[0] - expected) < 5e-3
    assert metrics.iou(a[None], a[None])[0] == 1.0


def test_wetted_area_and_volume():
    h = np.array([[[0.0, 0.1], [0.3, 0.02]]])
    np.testing.assert_allclose(metrics.wetted_area(h, 0.05, 0.5), [1.0])
    np.testing.assert_allclose(metrics.volume(h, 0.5), [0.21])


def test_error_metrics_wet_and_whole_grid_velocity():
    h_exact = np.array([[0.0, 1.0, 1.0, 0.0]])
    u_exact = np.array([[0.0, 1.0, -1.0, 0.0]])
    fields = {"h": h_exact + 0.1, "h_exact": h_exact, "u": np.array([[2.0, 1.0, -1.0, 2.0]]), "u_exact": u_exact}
    scalars, series = error_metrics(fields, ("h", "u"))
    assert abs(scalars["rmse_h_mean"] - 0.1) < 1e-12
    assert scalars["rmse_u_wet_mean"] == 0.0
    assert abs(scalars["rmse_u_mean"] - np.sqrt(2.0)) < 1e-12
