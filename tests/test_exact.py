"""The derived similarity solution: ODE for g, mass, PDE residual, initial condition."""
import math

import numpy as np
import pytest

from avalanche_pinn.physics import exact

ZETA, DELTA = math.radians(35), math.radians(30)
EPS = 2.93 / (4 * math.cos(ZETA))


def rk4_half_width(t_end, n=20000):
    """Direct integration of g'' = 2 eps cos(zeta) / g^2, g(0) = 1, g'(0) = 0."""
    K = 2 * EPS * math.cos(ZETA)
    y = np.array([1.0, 0.0])
    dt = t_end / n
    f = lambda y: np.array([y[1], K / y[0] ** 2])
    for _ in range(n):
        k1 = f(y); k2 = f(y + dt / 2 * k1); k3 = f(y + dt / 2 * k2); k4 = f(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@pytest.mark.parametrize("t_end", [0.3, 1.0, 4.0])
def test_half_width_matches_direct_ode_integration(t_end):
    g, g_dot = exact.half_width(np.array([t_end]), ZETA, EPS)
    g_ode, g_dot_ode = rk4_half_width(t_end)
    assert abs(g[0] - g_ode) < 1e-10 * g_ode
    assert abs(g_dot[0] - g_dot_ode) < 1e-9


def test_implicit_relation_solved_to_round_off():
    t = np.linspace(0, 4, 201)
    g, _ = exact.half_width(t, ZETA, EPS)
    lhs = np.sqrt(g * (g - 1)) + np.log(np.sqrt(g) + np.sqrt(g - 1))
    assert np.max(np.abs(lhs - math.sqrt(4 * EPS * math.cos(ZETA)) * t)) < 1e-13


def test_default_scene_matches_paper_fit_at_t4():
    g4, _ = exact.half_width(np.array([4.0]), ZETA, EPS)
    fit4 = np.polyval(exact.PAPER_G_FIT, 4.0)
    assert abs(g4[0] - fit4) / fit4 < 1e-3


def test_initial_condition_is_the_parabolic_pile_at_rest():
    x = np.linspace(-3, 3, 601)
    h, u = exact.similarity_solution(x, np.zeros_like(x), ZETA, DELTA, EPS)
    np.testing.assert_allclose(h, np.maximum(1 - x**2, 0), atol=1e-15)
    np.testing.assert_allclose(u, 0, atol=1e-15)


@pytest.mark.parametrize("t", [0.0, 0.7, 2.0, 4.0])
def test_mass_is_four_thirds(t):
    x = np.linspace(-8, 10, 200001)
    h, _ = exact.similarity_solution(x, np.full_like(x, t), ZETA, DELTA, EPS)
    assert abs(np.trapezoid(h, x) - 4 / 3) < 1e-6


def _fd_residuals(x, tk, step):
    pc = EPS * math.cos(ZETA)
    sol = lambda xx, tt: exact.similarity_solution(xx, np.full_like(xx, tt), ZETA, DELTA, EPS)
    h, u = sol(x, tk)
    hp, up = sol(x, tk + step)
    hm, um = sol(x, tk - step)
    hxp, uxp = sol(x + step, tk)
    hxm, uxm = sol(x - step, tk)
    flux = lambda hh, uu: hh * uu**2 + 0.5 * pc * hh**2
    mass = (hp - hm) / (2 * step) + (hxp * uxp - hxm * uxm) / (2 * step)
    momentum = ((hp * up - hm * um) / (2 * step) + (flux(hxp, uxp) - flux(hxm, uxm)) / (2 * step)
                - h * (math.sin(ZETA) - math.tan(DELTA) * math.cos(ZETA)))
    return np.max(np.abs(mass)), np.max(np.abs(momentum))


@pytest.mark.parametrize("tk", [0.5, 1.5, 3.0])
def test_finite_difference_residuals_vanish_inside_support(tk):
    """Central-difference residuals (downslope friction) are pure truncation error: small and O(step^2)."""
    x_r, x_f = exact.support(np.array(tk), ZETA, DELTA, EPS)
    x = np.linspace(x_r + 0.1 * (x_f - x_r), x_f - 0.1 * (x_f - x_r), 50)
    coarse = _fd_residuals(x, tk, 2e-3)
    fine = _fd_residuals(x, tk, 1e-3)
    for c, f in zip(coarse, fine):
        assert f < 1e-5
        assert f < 0.3 * c or f < 1e-10  # second order: halving the step quarters the error


def test_local_friction_breaks_the_exact_solution_where_the_rear_moves_uphill():
    """With s = sgn(u), the momentum residual is 2 h tan(delta) cos(zeta) where u < 0: not a PDE solution there."""
    t = 2.0
    x_r, x_f = exact.support(np.array(t), ZETA, DELTA, EPS)
    x = np.linspace(x_r, x_f, 2001)[1:-1]
    _, u = exact.similarity_solution(x, t, ZETA, DELTA, EPS)
    assert (u < 0).any() and (u > 0).any()


def test_paper_velocity_print_is_not_our_solution():
    """The printed velocity sqrt(2K/(g(g-1))) eta is infinite at t -> 0; ours is zero there."""
    _, u = exact.similarity_solution(np.array([0.5]), np.array([1e-6]), ZETA, DELTA, EPS)
    assert abs(u[0]) < 1e-5


def test_torch_exact_matches_numpy_and_its_time_derivative():
    torch = pytest.importorskip("torch")
    x = torch.linspace(-1.5, 2.5, 41, dtype=torch.float64)
    t = torch.full_like(x, 1.3).requires_grad_(True)
    h, u = exact.similarity_solution_torch(x, t, ZETA, DELTA, EPS, extend_u=False)
    h_np, u_np = exact.similarity_solution(x.numpy(), 1.3, ZETA, DELTA, EPS)
    np.testing.assert_allclose(h.detach().numpy(), h_np, atol=1e-14)
    np.testing.assert_allclose(u.detach().numpy(), u_np, atol=1e-14)
    h_t = torch.autograd.grad(h.sum(), t)[0].numpy()
    step = 1e-6
    hp, _ = exact.similarity_solution(x.numpy(), 1.3 + step, ZETA, DELTA, EPS)
    hm, _ = exact.similarity_solution(x.numpy(), 1.3 - step, ZETA, DELTA, EPS)
    inside = np.abs(h_np) > 1e-3
    np.testing.assert_allclose(h_t[inside], ((hp - hm) / (2 * step))[inside], atol=1e-7)
