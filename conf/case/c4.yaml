# @package _global_
# Maeno et al. (2013) cylinder collapse, case C4 (paper Table cases_2d): 2.5 kg released at rest on a 15 deg plane;
# SI units. What the piles share is in case/base/pile2d.yaml.
defaults:
  - base/pile2d
case:
  name: c4
  zeta_deg: 15.0
  mass_kg: 2.5
  H0_m: 0.215
  t_max: 0.95
  profile_times_s: [0.00, 0.23, 0.47, 0.95]
  contour_times_s: [0.00, 0.23, 0.47, 0.95]
