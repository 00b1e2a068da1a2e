"""Point sampling: domain, resampling, seeded sequences, checkpointed state."""
import math

import torch
import pytest

from avalanche_pinn.data.datamodule import PointsDataModule
from avalanche_pinn.scenes.sh1d import SimilarityScene1D
from conftest import compose


def make(seed=0, resample_every=10, **kw):
    scene = SimilarityScene1D.from_config(compose(["case=sh1d_coupled"]).case)
    dm = PointsDataModule(scene, 500, 100, 50, seed=seed, resample_every=resample_every, **kw)
    dm.setup("fit")
    return scene, dm


def test_points_lie_in_the_domain_and_on_ic_and_bc():
    scene, dm = make()
    p = dm.points
    assert p.collocation.shape == (500, 2)
    assert p.collocation[:, 0].min() >= scene.x_min and p.collocation[:, 0].max() <= scene.x_max
    assert p.collocation[:, 1].min() >= 0 and p.collocation[:, 1].max() <= scene.t_max
    assert (p.ic[:, 1] == 0).all()
    torch.testing.assert_close(p.ic_h, (1 - p.ic[:, 0] ** 2).clamp_min(0))
    assert set(p.bc[:, 0].tolist()) == {scene.x_min, scene.x_max}


def test_resampling_changes_points_and_keeps_the_seeds_sequence():
    _, a = make(seed=3)
    _, b = make(seed=3)
    _, c = make(seed=4)
    first = a.points.collocation.clone()
    assert not a.maybe_resample(5)
    assert a.maybe_resample(10) and b.maybe_resample(10)
    assert not torch.equal(first, a.points.collocation)
    torch.testing.assert_close(a.points.collocation, b.points.collocation)
    assert not torch.equal(a.points.collocation, c.points.collocation)


def test_state_dict_round_trip_continues_the_sequence():
    _, a = make(seed=5)
    a.maybe_resample(10)
    state = a.state_dict()
    a.maybe_resample(20)
    expected = a.points.collocation.clone()
    _, b = make(seed=99)
    b.load_state_dict(state)
    b.maybe_resample(20)
    torch.testing.assert_close(b.points.collocation, expected)


def test_holdout_points_depend_on_their_seed_only_and_leave_the_training_sequence_alone():
    _, a = make(seed=5)
    _, b = make(seed=6)
    held_a, held_b = a.sample_holdout(123), b.sample_holdout(123)
    torch.testing.assert_close(held_a.collocation, held_b.collocation)  # whatever the training seed
    assert not torch.equal(held_a.collocation, a.sample_holdout(124).collocation)
    _, untouched = make(seed=5)
    a.maybe_resample(10)
    untouched.maybe_resample(10)
    torch.testing.assert_close(a.points.collocation, untouched.points.collocation)


def test_beta_times_concentrate_early():
    scene, dm = make(time_distribution="beta", beta_a=1.0, beta_b=3.0)
    t = dm.points.collocation[:, 1] / scene.t_max
    assert abs(float(t.mean()) - 0.25) < 0.03  # Beta(1, 3) has mean 1/4


def test_volume_quadrature_times_cover_the_whole_window_one_per_slice():
    from avalanche_pinn.scenes import build_scene
    from conftest import compose

    scene = build_scene(compose(["case=c4"]).case)
    dm = PointsDataModule(scene, 200, 0, 0, seed=3, time_distribution="beta", volume_times=4, volume_grid=(6, 4))
    dm.setup("fit")
    vol = dm.points.volume
    assert vol.shape == (4, 24, 3)
    times = vol[:, 0, 2]
    assert bool((vol[:, :, 2] == times[:, None]).all())  # one time per quadrature grid
    slice_of = torch.floor(times / (scene.t_max / 4))
    assert slice_of.tolist() == [0.0, 1.0, 2.0, 3.0]  # stratified: late times always constrained
    # the midpoint grid's cells tile the domain
    assert dm.volume_cell_area * 24 == pytest.approx((scene.x_max - scene.x_min) * (scene.y_max - scene.y_min))


def test_mixed_times_are_half_uniform_half_beta():
    scene, dm = make(time_distribution="mixed", beta_a=1.0, beta_b=3.0)
    t = dm._times(40000) / scene.t_max
    # mean of U(0,1) is 1/2 and of Beta(1,3) is 1/4: the half-half mixture has 3/8; P(t > 1/2) = (1/2 + 1/8) / 2
    assert float(t.mean()) == pytest.approx(0.375, abs=0.01)
    assert float((t > 0.5).float().mean()) == pytest.approx(0.3125, abs=0.01)
    assert float(t.min()) >= 0.0 and float(t.max()) <= 1.0


def test_log_times_are_uniform_in_log_time():
    scene, dm = make(time_distribution="log", log_time_scale=0.04)
    t = dm._times(40000)
    assert float(t.min()) >= 0.0 and float(t.max()) <= scene.t_max
    s = torch.log1p(t / 0.04) / math.log1p(scene.t_max / 0.04)  # the map to U(0, 1)
    assert float(s.mean()) == pytest.approx(0.5, abs=0.01)
    assert float((s < 0.25).float().mean()) == pytest.approx(0.25, abs=0.01)


def test_log_mixed_times_are_half_uniform_half_log():
    scene, dm = make(time_distribution="log_mixed", log_time_scale=0.04)
    t = dm._times(40000)
    # P(t > t_max / 2): 1/2 for the uniform half, 1 - log(1 + 50) / log(1 + 100) for the log half
    p_log = 1 - math.log1p(0.5 * scene.t_max / 0.04) / math.log1p(scene.t_max / 0.04)
    assert float((t > scene.t_max / 2).float().mean()) == pytest.approx((0.5 + p_log) / 2, abs=0.01)


def test_residual_resampling_concentrates_where_the_residual_is_large():
    """RAD: keep candidates with probability r^k / mean + c. With r = 1 on x > 4 and 0 elsewhere (x over [-8, 10]),
    c = 0 puts every point there; c = 1 adds back a plain half; the draw is seeded and the first set is plain."""
    residual = lambda c: (c[:, 0] > 4.0).float()
    shares = {}
    for c in (0.0, 1.0):
        scene, dm = make(seed=2)
        dm.residual_pool, dm.residual_k, dm.residual_c, dm.residual_fn = 4, 1.0, c, residual
        assert float((dm.points.collocation[:, 0] > 4).float().mean()) < 0.5  # the first set: plain uniform
        dm.resample()
        pts = dm.points.collocation
        assert pts.shape == (500, 2) and pts[:, 1].min() >= 0 and pts[:, 1].max() <= scene.t_max
        shares[c] = float((pts[:, 0] > 4).float().mean())
        _, again = make(seed=2)
        again.residual_pool, again.residual_k, again.residual_c, again.residual_fn = 4, 1.0, c, residual
        again.resample()
        torch.testing.assert_close(again.points.collocation, pts)  # seeded
    assert shares[0.0] == 1.0
    # expected share with c = 1: (1/3 * (3 + 1)) / (1/3 * 3 + 1) = 2/3 of the weight on the right third
    assert abs(shares[1.0] - 2 / 3) < 0.08
    # a non-finite residual falls back to the plain distribution instead of failing
    _, dm = make(seed=2)
    dm.residual_pool, dm.residual_fn = 4, lambda c: torch.full((len(c),), float("nan"))
    dm.resample()
    assert torch.isfinite(dm.points.collocation).all()
