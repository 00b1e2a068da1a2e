# @package _global_
# The paper's pseudo-2D strip (Appendix B) on a 20 deg plane (geometry and settings: case/base/strip2d.yaml).
defaults:
  - base/strip2d
case:
  name: pseudo2d_20
  zeta_deg: 20.0
