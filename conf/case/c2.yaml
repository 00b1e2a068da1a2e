# @package _global_
# Maeno et al. (2013) cylinder collapse, case C2 (paper Table cases_2d): 1.0 kg released at rest on a 15 deg plane;
# SI units. What the piles share is in case/base/pile2d.yaml.
defaults:
  - base/pile2d
case:
  name: c2
  zeta_deg: 15.0
  mass_kg: 1.0
  H0_m: 0.085
  t_max: 0.7
  profile_times_s: [0.00, 0.18, 0.35, 0.70]
  contour_times_s: [0.20, 0.40, 0.70]
