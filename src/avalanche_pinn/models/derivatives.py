"""PDE residuals of a network, by one of three derivative strategies (config `physics.derivatives`).

- per_flux: the paper's way: reverse-mode autograd of each composite flux (h, h u, h u^2 + ...) separately.
- jacobian: reverse-mode autograd of each field (h, u), flux derivatives by the chain rule.
- forward:  forward-mode tangents through the MLP (derivatives live in the forward graph; one backward in training).
All three give the same residuals to round-off (tested); they differ only in cost.
"""
from __future__ import annotations

import torch

from ..config import STRATEGIES
from ..physics import sh1d, sh2d


def _grad(output: torch.Tensor, coords: torch.Tensor, create_graph: bool = True) -> torch.Tensor:
    return torch.autograd.grad(output, coords, torch.ones_like(output), create_graph=create_graph)[0]


def prescribed_1d(scene, coords: torch.Tensor, name: str, with_derivatives: bool = True):
    """The exact field the decoupled scenes substitute (and its x, t derivatives when asked)."""
    x = coords[:, 0].detach().requires_grad_(with_derivatives)
    t = coords[:, 1].detach().requires_grad_(with_derivatives)
    h, u = scene.exact_torch(x, t)
    value = h if name == "h" else u
    if not with_derivatives:
        return value.detach(), None, None
    d_x, d_t = torch.autograd.grad(value, (x, t), torch.ones_like(value))
    return value.detach(), d_x, d_t


def residuals_1d(net, scene, constants: sh1d.Constants1D, coords: torch.Tensor, strategy: str,
                 prescribed: tuple | None = None) -> dict[str, torch.Tensor]:
    """The residuals the scene uses ('mass', 'momentum') at coords (N, 2) = (x, t).

    `prescribed`: the decoupled scenes' exact field and its derivatives at coords, when the caller caches them
    (they change only when the points do)."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown derivative strategy {strategy!r}: expected one of {', '.join(STRATEGIES)}")
    wanted = scene.residuals
    prescribed_name = scene.prescribed_field
    if strategy == "per_flux":  # the paper's path: the exact field is differentiated through the graph too
        return _residuals_per_flux(net, scene, constants, coords, wanted, prescribed_name)

    fields: dict[str, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}
    if strategy == "forward":
        out, tangents = net.forward_with_tangents(coords)
        for k, name in enumerate(net.outputs):
            fields[name] = (out[:, k], tangents[0, :, k], tangents[1, :, k])
    else:  # jacobian
        coords = coords.detach().requires_grad_(True)
        out = net(coords)
        for k, name in enumerate(net.outputs):
            d = _grad(out[:, k], coords)
            fields[name] = (out[:, k], d[:, 0], d[:, 1])
    if prescribed_name is not None:
        fields[prescribed_name] = prescribed if prescribed is not None else prescribed_1d(scene, coords, prescribed_name)
    h, h_x, h_t = fields["h"]
    u, u_x, u_t = fields["u"]
    q_x, q_t, flux_x = sh1d.flux_derivatives(h, u, h_x, h_t, u_x, u_t, constants)
    result = {}
    if "mass" in wanted:
        result["mass"] = sh1d.mass_residual(h_t, q_x)
    if "momentum" in wanted:
        result["momentum"] = sh1d.momentum_residual(q_t, flux_x, h, u, constants)
    return result


def _residuals_per_flux(net, scene, constants, coords, wanted, prescribed) -> dict[str, torch.Tensor]:
    coords = coords.detach().requires_grad_(True)
    out = net(coords)
    values = {name: out[:, k] for k, name in enumerate(net.outputs)}
    if prescribed is not None:
        h_exact, u_exact = scene.exact_torch(coords[:, 0], coords[:, 1])
        values[prescribed] = h_exact if prescribed == "h" else u_exact
    h, u = values["h"], values["u"]
    discharge = h * u
    dq = _grad(discharge, coords)
    result = {}
    if "mass" in wanted:
        h_t = _grad(h, coords)[:, 1]
        result["mass"] = sh1d.mass_residual(h_t, dq[:, 0])
    if "momentum" in wanted:
        flux_x = _grad(sh1d.momentum_flux(h, u, constants), coords)[:, 0]
        result["momentum"] = sh1d.momentum_residual(dq[:, 1], flux_x, h, u, constants)
    return result


def fields_2d(net, coords: torch.Tensor, strategy: str) -> sh2d.Fields2D:
    """(h, u, v) and their x, y, t derivatives at coords (N, 3), by forward tangents or reverse Jacobian."""
    if strategy == "forward":
        out, tangents = net.forward_with_tangents(coords)
        d = lambda k: (tangents[0, :, k], tangents[1, :, k], tangents[2, :, k])
    else:
        coords = coords.detach().requires_grad_(True)
        out = net(coords)
        grads = [_grad(out[:, k], coords) for k in range(3)]
        d = lambda k: (grads[k][:, 0], grads[k][:, 1], grads[k][:, 2])
    (h_x, h_y, h_t), (u_x, u_y, u_t), (v_x, v_y, v_t) = d(0), d(1), d(2)
    return sh2d.Fields2D(out[:, 0], out[:, 1], out[:, 2], h_x, h_y, h_t, u_x, u_y, u_t, v_x, v_y, v_t)


def residuals_2d(net, constants: sh2d.Constants2D, coords: torch.Tensor, strategy: str) -> dict[str, torch.Tensor]:
    """R_mass, R_x, R_y at coords (N, 3) = (x, y, t); outputs of net are (h, u, v)."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown derivative strategy {strategy!r}: expected one of {', '.join(STRATEGIES)}")
    if strategy != "per_flux":
        return sh2d.residuals(fields_2d(net, coords, strategy), constants)
    # The paper's way: every composite flux differentiated through the graph on its own.
    coords = coords.detach().requires_grad_(True)
    out = net(coords)
    h, u, v = out[:, 0], out[:, 1], out[:, 2]
    g = {name: _grad(q, coords) for name, q in {"h": h, "u": u, "v": v, **sh2d.composite_fluxes(h, u, v, constants)}.items()}
    f = sh2d.Fields2D(h, u, v, g["h"][:, 0], g["h"][:, 1], g["h"][:, 2], g["u"][:, 0], g["u"][:, 1], g["u"][:, 2],
                      g["v"][:, 0], g["v"][:, 1], g["v"][:, 2])
    divergences = {
        "mass_t": g["h"][:, 2], "mass_div": g["hu"][:, 0] + g["hv"][:, 1],
        "x_t": g["hu"][:, 2], "x_div": g["huu_p"][:, 0] + g["huv"][:, 1],
        "y_t": g["hv"][:, 2], "y_div": g["huv"][:, 0] + g["hvv_p"][:, 1],
    }
    return sh2d.residuals(f, constants, divergences)
