# @package _global_
# 1D Savage-Hutter similarity-solution verification (decoupled_u), non-dimensional (paper section 4, Table hp_settings).
# The paper's per-scene training settings are set here; any key can be overridden on the command line. Every key of
# `case` and its default: Case1DConfig in src/avalanche_pinn/config.py (composed first as base/sh1d).
defaults:
  - base/sh1d
  - _self_
case:
  name: sh1d_decoupled_u
  kind: sh1d
  nondimensional: true
  coupling: decoupled_u            # coupled | decoupled_h | decoupled_u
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
model:
  width: 32
  depth: 5
trainer:
  epochs: 10000
data:
  n_collocation: 10000
  n_ic: 2000
  n_bc: 0
