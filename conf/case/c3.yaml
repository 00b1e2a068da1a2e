# @package _global_
# Maeno et al. (2013) cylinder collapse, case C3 (paper Table cases_2d): 2.5 kg released at rest on a 10 deg plane;
# SI units. What the piles share is in case/base/pile2d.yaml.
defaults:
  - base/pile2d
case:
  name: c3
  zeta_deg: 10.0
  mass_kg: 2.5
  H0_m: 0.215
  t_max: 0.95
  profile_times_s: [0.00, 0.24, 0.48, 0.95]
  contour_times_s: [0.20, 0.40, 0.70]
