"""Metrics on hand-computed cases."""
import numpy as np
import pytest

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


def test_compare_scores_the_final_depth_at_the_scenes_data_points():
    """evaluate2d.compare: the depth error at the scene's observation points (the cells that hold them, last snapshot)
    and both h_max values; a prediction off by 1 cm at one of two points has a point RMSE of 1 cm / sqrt(2)."""
    from types import SimpleNamespace

    from avalanche_pinn.evaluation.evaluate2d import compare

    x = np.arange(-0.2, 0.2, 0.01) + 0.005
    y = np.arange(-0.1, 0.1, 0.01) + 0.005
    t = np.array([0.0, 1.0])
    X, Y = np.meshgrid(x, y, indexing="ij")
    h_ref = np.stack([0.05 * (X**2 + Y**2 < 0.05**2)] * 2)
    zeros = np.zeros_like(h_ref)
    ref = SimpleNamespace(x=x, y=y, t=t, h=h_ref, u=zeros, v=zeros)
    h_pred = h_ref.copy()
    h_pred[-1][np.argmin(np.abs(x - 0.02)), np.argmin(np.abs(y - 0.0))] += 0.01
    scene = SimpleNamespace(wet_threshold=1e-3, volume=float(h_ref[0].sum()) * 1e-4,
                            observation_points=((0.02, 0.0), (-0.01, 0.01)))
    scalars, _ = compare({"h": h_pred, "u": zeros, "v": zeros}, ref, scene)
    assert scalars["rmse_h_at_points_final_m"] == pytest.approx(0.01 / np.sqrt(2))
    assert scalars["h_max_ref_final_m"] == pytest.approx(0.05) and scalars["h_max_final_m"] == pytest.approx(0.06)
    scene.observation_points = ()
    assert "rmse_h_at_points_final_m" not in compare({"h": h_pred, "u": zeros, "v": zeros}, ref, scene)[0]


def test_relative_l1_and_speed_where_at_rest_hand_computed():
    truth = np.array([[1.0, 3.0], [0.0, 0.0]])
    predicted = np.array([[2.0, 3.0], [1.0, 0.0]])
    l1 = metrics.relative_l1(predicted, truth)
    assert l1[0] == pytest.approx(0.25) and np.isnan(l1[1])  # |1| / 4; an empty truth is undefined
    h = np.array([[1.0, 3.0], [2.0, -1.0]])
    speed = np.array([[0.4, 0.0], [5.0, 7.0]])
    rest = np.array([[True, True], [False, True]])
    # (1 * 0.4 + 3 * 0 + 0 * 7) / (1 + 3 + 0): a negative depth carries no mass
    assert metrics.speed_where_at_rest(h, speed, rest) == pytest.approx(0.1)
    assert np.isnan(metrics.speed_where_at_rest(h, speed, np.zeros_like(rest)))


def test_compare_scores_the_depth_field_and_the_creep_where_the_reference_rests():
    """evaluate2d.compare: depth_l1_rel_mean over the snapshots; speed_at_ref_rest_m_s over the reference's wet cells
    at rest in the window's second half only, weighted by the PINN's depth."""
    from types import SimpleNamespace

    from avalanche_pinn.evaluation.evaluate2d import compare

    x = np.arange(-0.2, 0.2, 0.01) + 0.005
    y = np.arange(-0.1, 0.1, 0.01) + 0.005
    t = np.array([0.0, 0.4, 1.0])
    X, Y = np.meshgrid(x, y, indexing="ij")
    disc = 0.05 * (X**2 + Y**2 < 0.05**2)
    h_ref = np.stack([disc] * 3)
    zeros = np.zeros_like(h_ref)
    u_ref = zeros.copy()
    u_ref[1] = 0.5  # moving at t = 0.4 (first half): not counted
    ref = SimpleNamespace(x=x, y=y, t=t, h=h_ref, u=u_ref, v=zeros)
    scene = SimpleNamespace(wet_threshold=1e-3, volume=float(disc.sum()) * 1e-4, observation_points=())
    u_pred = np.full_like(h_ref, 0.2)
    u_pred[-1] = 0.03
    scalars, _ = compare({"h": 1.5 * h_ref, "u": u_pred, "v": zeros}, ref, scene)
    assert scalars["depth_l1_rel_mean"] == pytest.approx(0.5)
    assert scalars["speed_at_ref_rest_m_s"] == pytest.approx(0.03)
    at_rest, _ = compare({"h": h_ref, "u": zeros, "v": zeros}, ref, scene)
    assert at_rest["depth_l1_rel_mean"] == 0 and at_rest["speed_at_ref_rest_m_s"] == 0
