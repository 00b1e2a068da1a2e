# @package _global_
# 1D Savage-Hutter similarity-solution verification (decoupled_h), non-dimensional (paper section 4, Table hp_settings).
# The paper's per-scene training settings are set here; any key can be overridden on the command line. Every key of
# `case` and its default: Case1DConfig in src/avalanche_pinn/config.py (composed first as base/sh1d).
defaults:
  - base/sh1d
  - _self_
case:
  name: sh1d_decoupled_h
  kind: sh1d
  nondimensional: true
  coupling: decoupled_h            # coupled | decoupled_h | decoupled_u
  zeta_deg: 35.0
  delta_deg: 30.0
  # aspect ratio: 4*eps*cos(zeta) = 2.93, so the exact g(4) equals the paper's fitted g(4) ~ 5.84
  eps: 0.8942173862677666
  x_min: -8.0
  x_max: 10.0
  t_max: 4.0
  # friction direction s in the momentum source: downslope (s = +1, the similarity solution's assumption)
  # or local (s = sgn(u), smoothed; the exact solution is then not a PDE solution where u < 0)
  friction_direction: downslope
  # half-width g(t) of the exact solution: exact (implicit relation solved to round-off) | paper_fit (quadratic)
  g_model: exact
  # prescribed velocity: extended (the smooth similarity field a t + g' eta everywhere) | support (exact u, 0 outside)
  # at the paper's settings both give rmse_h_mean ~ 3e-2 (2.9e-2 / 3.2e-2, seed 0)
  prescribed_u: extended
model:
  width: 8
  depth: 5
trainer:
  epochs: 5000
data:
  n_collocation: 2000
  n_ic: 1000
  n_bc: 1000
