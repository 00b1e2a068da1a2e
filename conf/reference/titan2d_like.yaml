# TITAN2D-like settings (what TITAN2D's public source does by default), for comparison with the paper's TITAN2D
# numbers only: Savage-Hutter active/passive earth pressure k_act/pass(phi, delta, sgn div U) (0.760 / 2.033 here),
# first-order HLL Godunov, CFL 0.25, a dead-zone sign in the internal-friction terms, and no friction-reversal clamp
# (TITAN2D clamps only with stopping_criteria='DragBased'). Select with `reference=titan2d_like`.
defaults:
  - default
  - _self_
order: 1
cfl: 0.25
earth_pressure: active_passive
stopping: none
sign_dead_zone: 0.01
