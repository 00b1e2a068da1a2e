# @package _global_
# What the paper's pseudo-2D strips (Appendix B) share: a parabolic ridge uniform in y, no sparse data (w_data = 0),
# otherwise the paper's 2D settings. A strip file states only its slope.
defaults:
  - override /data: paper2d
  - override /optim: paper2d
  - override /trainer: paper
# The paper's pseudo-2D strip (Appendix B): a parabolic ridge uniform in y,
#   h(x, y, 0) = H0 (1 - ((x - x_c) / half_width)^2)_+,   x_c = 0.40 m, H0 = 0.085 m, t_max = 0.55 s.
# The paper gives neither the ridge's half-width nor the domain. Chosen here (see docs/reference.md):
#   * half_width_m = 0.10 m: the ridge's cross-section (4/3 H0 L = 0.0113 m^2) then holds the volume of a 1 kg C1/C2
#     pile spread over ~0.06 m of width, its footprint (0.2 m x 0.8 m) is 1/8 of the domain (vs 0.82 % for the pile,
#     the paper's motivation), and its surface slope stays moderate (2 H0 / L = 1.7 at the edges).
#   * x in [0.0, 1.6] m, y in [-0.4, 0.4] m: the C1-C4 cross-slope width, and a length that keeps the wetted
#     (h > H0/50) front inside the domain to t = 0.55 s at all three slopes (k_ap = 1 reference at 10 mm: front
#     x ~ 0.8 / 0.9 / 1.16 m at 15 / 20 / 30 deg), with open boundaries that see no outflow. The ridge sits at a quarter
#     of the length, uphill of the flow direction as the pile does in C1-C4.
case:
  kind: strip2d           # pile2d | strip2d
  nondimensional: false   # SI units
  delta_deg: 28.0
  phi_deg: 24.0
  g_m_s2: 9.81
  mass_kg: null           # null: rho x the ridge's volume
  rho_kg_m3: 1481.0
  H0_m: 0.085
  half_width_m: 0.10
  x_c_m: 0.40
  x_min: 0.0
  x_max: 1.6
  y_min: -0.4
  y_max: 0.4
  t_max: 0.55
  profile_times_s: [0.00, 0.10, 0.20, 0.30, 0.40, 0.55]
  contour_times_s: [0.00, 0.10, 0.20, 0.30, 0.40, 0.55]
  observations: null      # the strip experiment uses no sparse data
  observation_points_m: []
model:
  width: 64
  depth: 5
  h_transform: softplus
