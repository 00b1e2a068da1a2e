# @package _global_
# The paper's pseudo-2D strip (Appendix B) on a 30 deg plane (geometry and settings: case/base/strip2d.yaml).
defaults:
  - base/strip2d
case:
  name: pseudo2d_30
  zeta_deg: 30.0
